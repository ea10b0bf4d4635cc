"""Valence contexts for the CLERS string, read backwards (:func:`reverse_contexts`, :class:`ReverseTracker`).

Read from its end, a CLERS string builds the traversal tree bottom-up, as Spirale Reversi
(Isenburg & Snoeyink 2000) and Draco decode it: the suffix after symbol ``i`` is a stack of complete
subtrees (*pieces*), the newest on top, whose root is face ``i + 1``. Symbol ``i`` then says how
face ``i`` joins them: C and L take the top piece as its right subtree, R as its left one, S the top
two (right, then left), E starts a piece alone. Inside a piece the gluing of free edges is already
decided (the stack rule of :mod:`~specframe_compression.format.clers` is local: an opening edge
glues to the nearest unmatched closing edge before it in the tour), so the tracker knows which
corners of the piece share a vertex and how many faces of the piece each such vertex has.

The context of symbol ``i`` is that count, capped (:data:`VARIANTS`), for the two vertices of the gate of face
``i + 1`` (the edge by which it hangs from face ``i`` unless ``i`` is E), and the two symbols after
``i``. Nearly-complete fans make R, L and E likely, fresh ones C: the same information valence
coders use. Only the string is used, so the encoder (which runs the tracker on its final string)
and the decoder (which runs it while decoding backwards) see the same contexts; the tracker may
miss gluings decided outside a piece, which costs bits, never correctness. Components' first faces
are ignored. On a surface with handles the cuts of the handles cross, and the local rule would glue
them wrongly, and everything after; so a file may list them (``pairs``: their free edges by face
and side), and the tracker leaves them out of the words and glues them itself.
"""

from __future__ import annotations

from collections import deque

CAP = 9  # counts 0..CAP-1 and "CAP or more"
N_CONTEXTS = CAP * CAP * 25
#: the context variants a coder may pick (by the size it expects): ``(cap, with the second symbol)``;
#: small meshes prefer fewer contexts
VARIANTS = ((CAP - 1, True), (CAP - 1, False), (5, True), (5, False))


def variant_table(variant: int) -> list:
    """``lut[ctx]``: the context of :data:`VARIANTS` ``[variant]`` for each full context."""
    cap, second = VARIANTS[variant]
    lut = []
    for ctx in range(N_CONTEXTS):
        s2, s1, b, a = ctx % 5, ctx // 5 % 5, ctx // 25 % CAP, ctx // (25 * CAP)
        lut.append(((min(a, cap) * CAP + min(b, cap)) * 5 + s1) * 5 + (s2 if second else 0))
    return lut


class ReverseTracker:
    """The pieces of a CLERS suffix (see the module docstring): :meth:`context` gives the context
    of the next symbol, :meth:`push` adds face ``i`` with its symbol (read backwards)."""

    def __init__(self, n_symbols: int, pairs: dict | None = None):
        """``pairs``: free edges glued explicitly (``2 · i + side``, side 0 the right edge of face
        ``i``, 1 the left) mapped to their partners; they stay out of the pieces' words, and are
        glued when both exist (the handles' cuts, see the module docstring)."""
        pairs = pairs or {}
        created: set = set()
        parent = list(range(3 * n_symbols))
        size = [1] * (3 * n_symbols)
        pieces: list = []  # (root face, opening edges, closing edges): corners, in tour order
        hist = [0, 0]  # the last two symbols pushed

        def find(x: int) -> int:
            while parent[x] != x:
                parent[x] = parent[parent[x]]
                x = parent[x]
            return x

        def union(a: int, b: int) -> None:
            a, b = find(a), find(b)
            if a != b:
                if size[a] < size[b]:
                    a, b = b, a
                parent[b] = a
                size[a] += size[b]

        def glue(a: int, b: int) -> None:
            """Corners ``a`` and ``b`` face one edge: their faces' other corners pair up."""
            ra, rb = a % 3, b % 3
            union(a + 1 if ra < 2 else a - 2, b - 1 if rb else b + 2)
            union(a - 1 if ra else a + 2, b + 1 if rb < 2 else b - 2)

        def context() -> int:
            if pieces:
                u = 3 * pieces[-1][0]
                a = size[find(u + 1)]
                b = size[find(u + 2)]
                ctx = (a if a < CAP else CAP - 1) * CAP + (b if b < CAP else CAP - 1)
            else:
                ctx = 0
            return (ctx * 5 + hist[0]) * 5 + hist[1]

        def kept(x: int) -> bool:
            """Whether the free edge facing corner ``x`` joins a word (else it is glued explicitly)."""
            e = 2 * (x // 3) + x % 3 - 1
            q = pairs.get(e)
            if q is None:
                return True
            if q in created:
                glue(x, 3 * (q >> 1) + 1 + (q & 1))
            created.add(e)
            return False

        def push(i: int, s: int) -> None:
            c = 3 * i
            if s == 3 or not pieces or (s == 4 and len(pieces) < 2):  # E (or a string no tree spells)
                pieces.append((i, deque(), deque(x for x in (c + 1, c + 2) if kept(x))))
            elif s == 2:  # R: right edge closing, then the top piece as the left subtree
                root, lo, lc = pieces.pop()
                glue(c + 2, 3 * root)
                if not kept(c + 1):
                    pass
                elif lo:
                    glue(lo.popleft(), c + 1)
                else:
                    lc.appendleft(c + 1)
                pieces.append((i, lo, lc))
            elif s == 4:  # S: the top piece as the right subtree, the next as the left one
                root, lo, lc = pieces.pop()
                root2, ro, rc = pieces.pop()
                glue(c + 1, 3 * root)
                glue(c + 2, 3 * root2)
                while lc and ro:
                    glue(ro.popleft(), lc.pop())
                if len(lo) >= len(ro):
                    lo.extend(ro)
                else:
                    ro.extendleft(reversed(lo))
                    lo = ro
                if len(rc) >= len(lc):
                    rc.extendleft(reversed(lc))
                    lc = rc
                else:
                    lc.extend(rc)
                pieces.append((i, lo, lc))
            else:  # C (left edge opens a cut) or L (closes one), after the top piece
                root, lo, lc = pieces.pop()
                glue(c + 1, 3 * root)
                if not kept(c + 2):
                    pass
                elif s == 1:
                    lc.append(c + 2)
                elif lc:
                    glue(c + 2, lc.pop())
                else:
                    lo.append(c + 2)
                pieces.append((i, lo, lc))
            hist[0], hist[1] = s, hist[0]

        self.context = context
        self.push = push


def reverse_contexts(symbols: list, pairs: dict | None = None) -> list:
    """The context (0..N_CONTEXTS-1) of each symbol, as the backward reader sees it."""
    n = len(symbols)
    tr = ReverseTracker(n, pairs)
    context, push = tr.context, tr.push
    out = [0] * n
    for i in range(n - 1, -1, -1):
        out[i] = context()
        push(i, symbols[i])
    return out
