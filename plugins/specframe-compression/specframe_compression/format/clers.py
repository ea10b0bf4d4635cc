"""The CLERS string of an Edgebreaker traversal: the tree of faces it spells, the gluing of the
tree's free edges (:func:`spanning_tree`, :func:`glue_free_edges`, :func:`explicit_pairs`) and its
entropy coding by context (:func:`encode_symbols`, :func:`decode_symbols`).

The tree. Symbols ``C L R E S`` (0..4), one per face after the first of each component, in the
order of a traversal that enters every face through its *gate* edge. A face ``u`` of the tree owns
corners ``3u`` (the tip, facing the gate), ``3u+1`` and ``3u+2``; its *right* edge faces ``3u+1``,
its *left* edge ``3u+2``. C and L go on to the right, R to the left, S to the right and later to
the left, E ends a branch. A component's first face has corners ``3u..3u+2`` and its child behind
the edge facing ``3u``. Every other edge is *free*: the left edge of C and L, the right edge of R,
both of E, the first face's two others. Walking round the tree (a disk per component) passes the
free edges in a fixed order, the **tour**: a face's right side (edge or subtree), then its left
side, the first face's edges facing ``3u+1`` then ``3u+2`` last.

The gluing. Each free edge is glued to another one. Edgebreaker's rule (Rossignac's Wrap&Zip):
the left edge of C and the first face's edges *open* a cut edge, the L, R and E edges *close* one;
on a surface of genus 0 every closing edge is glued to the nearest unmatched opening edge after it
in the tour, which a stack finds in one backward pass. Where that rule would be wrong (handles,
and a few cut meshes), both edges are listed as an **explicit pair** of tour positions, and the
stack skips them: :func:`explicit_pairs` finds the fewest such pairs by running the same stack
against the true gluing, so the decoder's gluing equals the encoder's by construction.
"""

from __future__ import annotations

import numpy as np

from specframe.errors import CodecError
from specframe_compression.format.entropy import decode_ints, encode_ints
from specframe_compression.format.varint import ByteReader, put_uvarint

C, L, R, E, S = range(5)
N_SYMBOLS = 5
MAX_ORDER = 2


def spanning_tree(symbols: list, n_components: int, where: str) -> tuple[list, list, list]:
    """The tree of faces spelled by ``symbols``: ``(O, tour, opens)``.

    ``O`` (3T,) list: the opposite corner across each tree edge, -1 on free edges; ``tour``: the
    free corners (a corner stands for the edge it faces) in tour order; ``opens``: 1 where that
    edge opens a cut edge. ``T = len(symbols) + n_components``. Symbols that do not spell exactly
    ``n_components`` trees raise CodecError.
    """
    n_faces = len(symbols) + n_components
    O = [-1] * (3 * n_faces)
    tour: list = []
    opens: list = []
    t = i = 0
    ns = len(symbols)
    for _ in range(n_components):
        root = 3 * t
        t += 1
        parent = root
        stack: list = []  # 4 * corner + 0: pending closing edge, 1: pending opening edge, 2: left child
        while True:
            if i >= ns:
                raise CodecError(f"{where}: the traversal string ends inside component {_ + 1} of "
                                 f"{n_components}: the data is corrupt")
            s = symbols[i]
            i += 1
            cu = 3 * t
            t += 1
            O[cu] = parent
            O[parent] = cu
            if s == C:
                stack.append(4 * cu + 9)  # 4 * (cu + 2) + 1
                parent = cu + 1
            elif s == L:
                stack.append(4 * cu + 8)
                parent = cu + 1
            elif s == R:
                tour.append(cu + 1)
                opens.append(0)
                parent = cu + 2
            elif s == S:
                stack.append(4 * cu + 10)
                parent = cu + 1
            elif s == E:
                tour.append(cu + 1)
                tour.append(cu + 2)
                opens.append(0)
                opens.append(0)
                while stack:
                    x = stack.pop()
                    kind = x & 3
                    if kind == 2:
                        parent = x >> 2
                        break
                    tour.append(x >> 2)
                    opens.append(kind)
                else:
                    tour.append(root + 1)
                    tour.append(root + 2)
                    opens.append(1)
                    opens.append(1)
                    break
            else:
                raise CodecError(f"{where}: traversal symbol {s} at position {i - 1} (0-4 expected): "
                                 f"the data is corrupt")
    if i != ns:
        raise CodecError(f"{where}: {ns - i} traversal symbols after the last of {n_components} components: "
                         f"the data is corrupt")
    return O, tour, opens


def explicit_pairs(opens: list, partner: list) -> list:
    """The pairs ``(p, q)``, ``p < q``, of tour positions the stack rule of :func:`glue_free_edges`
    would glue wrongly, given the true gluing ``partner`` (an involution of tour positions)."""
    n = len(opens)
    dead = bytearray(n)
    stack: list = []
    pairs: list = []
    for pos in range(n - 1, -1, -1):
        if dead[pos]:
            continue
        if opens[pos]:
            stack.append(pos)
            continue
        while stack and dead[stack[-1]]:
            stack.pop()
        q = partner[pos]
        if stack and stack[-1] == q:
            stack.pop()
        else:
            dead[pos] = dead[q] = 1
            pairs.append((pos, q) if pos < q else (q, pos))
    for pos in stack:
        if not dead[pos]:
            q = partner[pos]
            dead[pos] = dead[q] = 1
            pairs.append((pos, q) if pos < q else (q, pos))
    pairs.sort()
    return pairs


def glue_free_edges(O: list, tour: list, opens: list, pairs: list, where: str) -> None:
    """Complete ``O`` in place: the explicit ``pairs`` (of tour positions, sorted, disjoint), then the
    stack rule for the other free edges. A gluing that does not pair every free edge raises CodecError."""
    n = len(tour)
    skip = bytearray(n)
    for p, q in pairs:
        if not 0 <= p < q < n or skip[p] or skip[q]:
            raise CodecError(f"{where}: explicit edge pair ({p}, {q}) is out of range 0..{n - 1} or repeated: "
                             f"the data is corrupt")
        skip[p] = skip[q] = 1
        a, b = tour[p], tour[q]
        O[a], O[b] = b, a
    stack: list = []
    for pos in range(n - 1, -1, -1):
        if skip[pos]:
            continue
        if opens[pos]:
            stack.append(pos)
        elif stack:
            a, b = tour[pos], tour[stack.pop()]
            O[a], O[b] = b, a
        else:
            raise CodecError(f"{where}: free edge {pos} of the traversal has no edge to be glued to: the data is corrupt")
    if stack:
        raise CodecError(f"{where}: {len(stack)} free edges of the traversal are left unglued: the data is corrupt")


def _contexts(sym: np.ndarray, order: int) -> np.ndarray:
    ctx = np.zeros(sym.size, dtype=np.int64)
    for k in range(1, order + 1):
        prev = np.zeros(sym.size, dtype=np.int64)
        if k < sym.size:
            prev[k:] = sym[:-k]
        ctx = ctx * N_SYMBOLS + prev
    return ctx


def encode_symbols(symbols: list) -> bytes:
    """``u8 order k | 5**k × (uvarint length | encode_ints stream)``: the symbols split by the
    ``k`` previous symbols (C before the first), the order ``k ≤ 2`` that gives the fewest bytes."""
    sym = np.asarray(symbols, dtype=np.int64)
    best = None
    for order in range(MAX_ORDER + 1):
        ctx = _contexts(sym, order)
        buf = bytearray([order])
        for k in range(N_SYMBOLS ** order):
            enc = encode_ints(sym[ctx == k])
            put_uvarint(buf, len(enc))
            buf += enc
        if best is None or len(buf) < len(best):
            best = bytes(buf)
    return best


def decode_symbols(rd: ByteReader, where: str) -> list:
    """Inverse of :func:`encode_symbols`, reading from ``rd``; corrupt data raises CodecError."""
    order = rd.u8("the context order")
    if order > MAX_ORDER:
        raise CodecError(f"{where}: traversal context order {order} (at most {MAX_ORDER} known): the data is "
                         f"corrupt or from a newer specframe")
    streams = []
    for k in range(N_SYMBOLS ** order):
        length = rd.uvarint("a symbol stream length", len(rd.data))
        streams.append(decode_ints(rd.take(length, f"symbol stream {k}"), where=f"{where} symbol stream {k}").tolist())
    total = sum(len(s) for s in streams)
    pos = [0] * len(streams)
    out = [0] * total
    p1 = p2 = 0
    for i in range(total):
        ctx = p1 * N_SYMBOLS + p2 if order == 2 else p1 if order == 1 else 0
        st = streams[ctx]
        j = pos[ctx]
        if j >= len(st):
            raise CodecError(f"{where}: symbol stream {ctx} runs out at symbol {i} of {total}: the data is corrupt")
        s = st[j]
        pos[ctx] = j + 1
        if not 0 <= s < N_SYMBOLS:
            raise CodecError(f"{where}: traversal symbol {s} at position {i} (0-4 expected): the data is corrupt")
        out[i] = s
        p2, p1 = p1, s
    return out
