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
in the tour (cyclically, per component), which a stack finds in one backward pass. Where that rule
would be wrong (handles, and some cut meshes), **explicit pairs** of tour positions are glued
first — each splits a boundary cycle in two or joins two — and the rule glues the rest of each
cycle (:func:`_cycle_matching`). :func:`explicit_pairs` picks few such pairs greedily by running
the decoder's gluing against the true one, so the decoder's gluing equals the encoder's by
construction; a handle costs about two.
"""

from __future__ import annotations

import numpy as np

from specframe.errors import CodecError
from specframe_compression.format.clers_context import VARIANTS, ReverseTracker, reverse_contexts, variant_table
from specframe_compression.format.entropy import decode_ints, encode_ints
from specframe_compression.format.rangecoder import INIT, MAX_PER_BYTE, STEP, AdaptiveModel, RangeDecoder, RangeEncoder
from specframe_compression.format.varint import ByteReader, put_uvarint

C, L, R, E, S = range(5)
N_SYMBOLS = 5
MAX_STATIC_ORDER = 2
MAX_ORDER = 4


def spanning_tree(symbols: list, n_components: int, where: str) -> tuple[list, list, list, list, list]:
    """The tree of faces spelled by ``symbols``: ``(O, tour, opens, starts, faces)``.

    ``O`` (3T,) list: the opposite corner across each tree edge, -1 on free edges; ``tour``: the
    free corners (a corner stands for the edge it faces) in tour order; ``opens``: 1 where that
    edge opens a cut edge; ``starts``: where each component's free edges begin in the tour;
    ``faces``: the face of each symbol (the components' first faces have none). ``T = len(symbols) + n_components``. Symbols that do not spell exactly
    ``n_components`` trees raise CodecError.
    """
    n_faces = len(symbols) + n_components
    O = [-1] * (3 * n_faces)
    tour: list = []
    opens: list = []
    starts: list = []
    faces: list = []
    t = i = 0
    ns = len(symbols)
    for _ in range(n_components):
        root = 3 * t
        t += 1
        starts.append(len(tour))
        parent = root
        stack: list = []  # 4 * corner + 0: pending closing edge, 1: pending opening edge, 2: left child
        while True:
            if i >= ns:
                raise CodecError(f"{where}: the traversal string ends inside component {_ + 1} of "
                                 f"{n_components}: the data is corrupt")
            s = symbols[i]
            i += 1
            cu = 3 * t
            faces.append(t)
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
    return O, tour, opens, starts, faces


def _cycle_matching(opens: list, starts: list, pairs: list) -> tuple[list, int]:
    """The gluing the decoder makes: ``(match, n_bad)``, ``match[pos]`` the tour position glued to
    ``pos`` (-1: none) and ``n_bad`` the free edges the stack rule leaves unglued.

    The free edges of component ``k`` (tour positions ``starts[k]`` to ``starts[k+1] - 1``) form a
    cycle, the boundary of its tree. Gluing an explicit pair ``(p, q)`` splits a cycle in two or
    joins two (``a p b … c q d`` becomes ``c -> b`` and ``a -> d``); then on each remaining cycle a
    closing edge is glued to the nearest unmatched opening edge after it (cyclically).
    """
    n = len(opens)
    nxt = list(range(1, n + 1))
    prv = list(range(-1, n - 1))
    for k, s in enumerate(starts):
        e = starts[k + 1] if k + 1 < len(starts) else n
        if e > s:
            nxt[e - 1], prv[s] = s, e - 1
    match = [-1] * n
    for p, q in pairs:
        match[p], match[q] = q, p
        a, b, c, d = prv[p], nxt[p], prv[q], nxt[q]
        if b == q and d == p:
            continue
        if b == q:
            nxt[a], prv[d] = d, a
        elif d == p:
            nxt[c], prv[b] = b, c
        else:
            nxt[a], prv[d] = d, a
            nxt[c], prv[b] = b, c
    seen = bytearray(n)
    n_bad = 0
    for s in range(n):
        if seen[s] or match[s] >= 0:
            continue
        word = []
        x = s
        while not seen[x]:
            seen[x] = 1
            word.append(x)
            x = nxt[x]
        stack: list = []
        pending: list = []
        for x in reversed(word):
            if opens[x]:
                stack.append(x)
            elif stack:
                y = stack.pop()
                match[x], match[y] = y, x
            else:
                pending.append(x)
        # closing edges with no opening edge after them in the word: the match wraps round the cycle
        for x, y in zip(pending, reversed(stack)):
            match[x], match[y] = y, x
        n_bad += abs(len(pending) - len(stack))
    return match, n_bad


def _crossing_edges(opens: list, partner: list) -> set:
    """The tour positions whose true gluing a single backward stack pass over the whole tour gets
    wrong: the edges of the cuts that cross (handles), where explicit pairs are worth placing."""
    dead = bytearray(len(opens))
    stack: list = []
    for pos in range(len(opens) - 1, -1, -1):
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
    for pos in stack:
        dead[pos] = dead[partner[pos]] = 1
    return {p for p in range(len(opens)) if dead[p]}


def _greedy_pairs(opens: list, starts: list, partner: list, crossing: set, look: int, initial: list) -> list:
    """One greedy run of :func:`explicit_pairs`; ``look > 0`` also tries ``look`` evenly spaced
    candidates each round and keeps the one that leaves the fewest wrong edges."""

    def wrong_after(pairs):
        match, _ = _cycle_matching(opens, starts, sorted(pairs))
        return [p for p, m in enumerate(match) if m != partner[p]]

    pairs: list = list(initial)
    wrong = wrong_after(pairs)
    for rounds in range(len(opens) + 1):
        if not wrong:
            return sorted(pairs)
        if rounds >= 16:  # many handles or cuts: take every wrong edge at once
            taken: set = set()
            for p in wrong:
                q = partner[p]
                if p not in taken and q not in taken:
                    taken.update((p, q))
                    pairs.append((min(p, q), max(p, q)))
            wrong = wrong_after(pairs)
            continue
        cand = [p for p in wrong if p in crossing] or wrong
        picks = {cand[len(cand) // 2]}
        if look:
            picks |= {cand[(j * len(cand)) // look + len(cand) // (2 * look)] for j in range(look)}
        best = None
        for p in sorted(picks):
            trial = pairs + [(min(p, partner[p]), max(p, partner[p]))]
            w = wrong_after(trial) if len(picks) > 1 else None
            if best is None or (w is not None and len(w) < len(best[1])):
                best = (trial, w)
        pairs = best[0]
        wrong = best[1] if best[1] is not None else wrong_after(pairs)
    raise AssertionError("explicit_pairs did not converge")  # each round adds a pair: unreachable


def crossing_pairs(opens: list, partner: list) -> list:
    """The pairs ``(p, q)``, ``p < q``, of the edges :func:`_crossing_edges` finds (sorted)."""
    return sorted({(min(p, partner[p]), max(p, partner[p])) for p in _crossing_edges(opens, partner)})


def explicit_pairs(opens: list, starts: list, partner: list, initial: list = ()) -> list:
    """The explicit pairs ``(p, q)``, ``p < q``, of tour positions (sorted) with which the gluing of
    :func:`glue_free_edges` equals the true gluing ``partner`` (an involution of tour positions).

    Greedy: while the decoder's gluing differs from the truth, one wrong edge (the middle one of
    those on crossing cuts) and its true partner become a pair; once one edge of a handle's cut is
    glued, the rest of the cut zips by the stack rule, so a handle costs about two pairs. When that
    needs more than 4 pairs, a second run also tries 5 more candidates per round and keeps the
    one leaving the fewest wrong edges; the shorter list wins. After 16 rounds all wrong edges are
    taken at once (meshes with many handles or cuts). ``initial``: pairs taken from the start (and
    returned too).
    """
    crossing = _crossing_edges(opens, partner)
    pairs = _greedy_pairs(opens, starts, partner, crossing, 0, initial)
    if len(pairs) > 4 + len(initial):
        other = _greedy_pairs(opens, starts, partner, crossing, 5, initial)
        if len(other) < len(pairs):
            pairs = other
    return pairs


def glue_free_edges(O: list, tour: list, opens: list, starts: list, pairs: list, where: str) -> None:
    """Complete ``O`` in place with the gluing of the free edges: the explicit ``pairs`` (of tour
    positions, disjoint) and the stack rule for the others (see :func:`_cycle_matching`). A
    gluing that leaves a free edge unglued raises CodecError."""
    n = len(tour)
    used = bytearray(n)
    for p, q in pairs:
        if not 0 <= p < q < n or used[p] or used[q]:
            raise CodecError(f"{where}: explicit edge pair ({p}, {q}) is out of range 0..{n - 1} or repeated: "
                             f"the data is corrupt")
        used[p] = used[q] = 1
    match, n_bad = _cycle_matching(opens, starts, pairs)
    if n_bad:
        raise CodecError(f"{where}: {n_bad} free edges of the traversal are left unglued: the data is corrupt")
    for p, q in enumerate(match):
        O[tour[p]] = tour[q]


def _contexts(sym: np.ndarray, order: int) -> np.ndarray:
    """The context of each symbol: its ``order`` predecessors as a base-5 number, the nearest
    most significant (C before the first symbol)."""
    ctx = np.zeros(sym.size, dtype=np.int64)
    for k in range(1, order + 1):
        prev = np.zeros(sym.size, dtype=np.int64)
        if k < sym.size:
            prev[k:] = sym[:-k]
        ctx = ctx * N_SYMBOLS + prev
    return ctx


def _encode_static(sym: np.ndarray, order: int) -> bytes:
    ctx = _contexts(sym, order)
    buf = bytearray()
    for k in range(N_SYMBOLS ** order):
        enc = encode_ints(sym[ctx == k])
        put_uvarint(buf, len(enc))
        buf += enc
    return bytes(buf)


def _encode_adaptive(symbols: list, order: int) -> bytes:
    enc = RangeEncoder()
    models = [AdaptiveModel(N_SYMBOLS) for _ in range(N_SYMBOLS ** order)]
    mod = N_SYMBOLS ** order
    ctx = 0
    for s in symbols:
        enc.encode(models[ctx], s)
        ctx = (ctx // N_SYMBOLS + s * (mod // N_SYMBOLS)) if order else 0
    return enc.finish()


def _kt_bits(ctx: np.ndarray, sym: np.ndarray) -> float:
    """Ideal code length of ``sym`` under the adaptive models of :mod:`~specframe_compression.format.rangecoder`
    (Dirichlet estimators of parameter ``a = INIT / STEP``), one per context ``ctx``."""
    from scipy.special import gammaln

    a = INIT / STEP
    _, cnt = np.unique(ctx * N_SYMBOLS + sym, return_counts=True)
    _, tot = np.unique(ctx, return_counts=True)
    nats = (gammaln(tot + N_SYMBOLS * a).sum() - tot.size * gammaln(N_SYMBOLS * a)
            - gammaln(cnt + a).sum() + cnt.size * gammaln(a))
    return float(nats / np.log(2))


def _encode_backwards(symbols: list, contexts: list, variant: int) -> bytes:
    enc = RangeEncoder()
    models: dict = {}
    lut = variant_table(variant)
    for i in range(len(symbols) - 1, -1, -1):
        ctx = lut[contexts[i]]
        m = models.get(ctx)
        if m is None:
            m = models[ctx] = AdaptiveModel(N_SYMBOLS)
        enc.encode(m, symbols[i])
    return enc.finish()


def _decode_backwards(dec: RangeDecoder, n: int, variant: int, pairs: dict | None) -> list:
    tr = ReverseTracker(n, pairs)
    context, push = tr.context, tr.push
    lut = variant_table(variant)
    models: dict = {}
    out = [0] * n
    for i in range(n - 1, -1, -1):
        ctx = lut[context()]
        m = models.get(ctx)
        if m is None:
            m = models[ctx] = AdaptiveModel(N_SYMBOLS)
        s = dec.decode(m)
        out[i] = s
        push(i, s)
    return out


def _options(symbols: list, sym: np.ndarray, pairs: dict | None = None) -> tuple[list, list]:
    """The adaptive coders' ``(ideal bits, coder, parameter)`` and the valence contexts."""
    contexts = reverse_contexts(symbols, pairs)
    full = np.asarray(contexts, dtype=np.int64)
    options = [(_kt_bits(_contexts(sym, k), sym), 1, k) for k in range(1, MAX_ORDER + 1)]
    options += [(_kt_bits(np.asarray(variant_table(v), dtype=np.int64)[full], sym), 2, v)
                for v in range(len(VARIANTS))]
    return options, contexts


def estimate_bits(symbols: list) -> float:
    """The ideal code length, in bits, of the best adaptive coder of :func:`encode_symbols`."""
    if not symbols:
        return 0.0
    return min(_options(symbols, np.asarray(symbols, dtype=np.int64))[0])[0]


def encode_symbols(symbols: list, *, last: bool = False, coder: int | None = None,
                   pairs: dict | None = None) -> bytes:
    """``u8 16 · coder + parameter | payload``, the coder and its parameter chosen for the fewest
    bytes (``coder`` forces one, for tests); with ``last`` (nothing follows in the payload) the
    range-coded bytes run to the end and their length is not stored:

    * coder 0, parameter ``k ≤ 2``: ``5**k × (uvarint length | encode_ints stream)``, the symbols
      split by their ``k`` predecessors (C before the first);
    * coder 1, parameter ``k ≤ 4``: ``uvarint count | uvarint length (unless last) | range-coded bytes``
      (:mod:`~specframe_compression.format.rangecoder`), one adaptive model per context of ``k``
      predecessors;
    * coder 2, parameter = a context variant: as coder 1, but the symbols coded from the last to the
      first with the valence contexts of :mod:`~specframe_compression.format.clers_context`
      (given the explicitly glued edges ``pairs``, which the decoder must be given too).

    Coder 0 (order 0) is always tried (lzma may win on very regular strings); of the adaptive
    coders and parameters only the one with the smallest ideal code length is run.
    """
    sym = np.asarray(symbols, dtype=np.int64)
    # split streams pay a table per context: only order 0
    best = bytes([0]) + _encode_static(sym, 0)
    if sym.size and coder != 0:
        options, contexts = _options(symbols, sym, pairs)
        _, chosen, param = min(o for o in options if coder is None or o[1] == coder)
        payload = _encode_adaptive(symbols, param) if chosen == 1 else _encode_backwards(symbols, contexts, param)
        head = bytearray([16 * chosen + param])
        put_uvarint(head, sym.size)
        if not last:
            put_uvarint(head, len(payload))
        cand = bytes(head) + payload
        if sym.size <= MAX_PER_BYTE * len(payload) and (coder is not None or len(cand) < len(best)):
            best = cand
    return best


def decode_symbols(rd: ByteReader, where: str, *, last: bool = False, pairs: dict | None = None) -> list:
    """Inverse of :func:`encode_symbols`, reading from ``rd`` (to its end when ``last``); corrupt
    data raises CodecError."""
    coder, order = divmod(rd.u8("the symbol coder"), 16)
    if coder > 2 or order > (MAX_STATIC_ORDER, MAX_ORDER, len(VARIANTS) - 1)[coder]:
        raise CodecError(f"{where}: traversal symbol coder {coder} of order {order} is unknown: the data is "
                         f"corrupt or from a newer specframe")
    if coder:
        return _decode_adaptive(rd, order, where, backwards=coder == 2, last=last, pairs=pairs)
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


def _decode_adaptive(rd: ByteReader, order: int, where: str, backwards: bool, last: bool,
                     pairs: dict | None = None) -> list:
    n = rd.uvarint("the symbol count")
    length = len(rd.data) - rd.pos if last else rd.uvarint("the range-coded length", len(rd.data))
    if n > MAX_PER_BYTE * length:  # the encoder never writes more (see rangecoder.MAX_PER_BYTE)
        raise CodecError(f"{where}: {n} symbols cannot fit in {length} range-coded bytes: the data is corrupt")
    dec = RangeDecoder(rd.take(length, "the range-coded symbols"), f"{where} symbols")
    if backwards:
        out = _decode_backwards(dec, n, order, pairs)
        dec.check_end()
        return out
    mod = N_SYMBOLS ** order
    models = [AdaptiveModel(N_SYMBOLS) for _ in range(mod)]
    out = [0] * n
    ctx = 0
    step = mod // N_SYMBOLS
    for i in range(n):
        s = dec.decode(models[ctx])
        out[i] = s
        ctx = (ctx // N_SYMBOLS + s * step) if order else 0
    dec.check_end()
    return out
