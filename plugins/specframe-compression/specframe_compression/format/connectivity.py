"""Lossless connectivity coding (:func:`encode_faces`, :func:`decode_faces`): the exact face array
(same faces, same order, same vertex order within each face) in a few bits per vertex. Decoding
corrupt data raises :class:`~specframe.errors.CodecError`.

Connectivity coding (:func:`encode_faces`)
------------------------------------------
``u8 format (1) | uvarint n_vertices | uvarint n_faces | u8 gate mode (0 newest, 1 oldest) |
u8 prediction modes (bits 0-1: new vertex after a gate, bit 2: new vertex in an escape, bit 3:
label-rank rotations) | 15 × (uvarint length | encode_ints stream)``. The faces are visited in their order while coder and
decoder keep the same *frontier*: the half-edges whose twin has not been seen yet, ordered by
creation (stamp ``3 * face + slot``). Each face is coded as

* a **gate** ``g ≥ 1``: the rank of an open half-edge ``b -> a`` whose twin ``a -> b`` the face
  holds, counted from the newest open half-edge (strips, fans, traversals) or from the oldest (faces
  sorted along a sweep) — the gate mode, chosen per file; then the **rotation** of the face (3
  streams by context g = 1, 2, ≥ 3), either plainly (which corner is ``a``) or as the label rank of
  the face's first vertex among its three (files that start faces with their smallest or largest
  index), chosen per file. The third vertex ``c`` has a **kind** (5 streams, by the previous
  kind): 0 new (its first use: a delta to the last new vertex + 1, to the parallelogram guess
  ``a + b - d`` with ``d`` opposite the gate, or to ``max(a, b) + 1``, chosen per file), 1/2 the end
  of the newest open half-edge out of ``a`` / into ``b`` (a fan closes: free), 3 another frontier
  vertex (2 × the rank of its newest open half-edge + which end), 4 any other vertex (delta to ``a``);
* or, when no half-edge is shared with the frontier, ``g = 0`` (an **escape**) and the 3 vertices
  each as new (delta to the last new vertex + 1 or to the previous vertex, chosen per file),
  frontier vertex, or delta to the previous vertex.

Every stream goes through :func:`encode_ints`; each per-file choice is made by the encoded size
(the gate mode by an estimate when one mode is clearly cheaper).
The bits per vertex it reaches on the reference meshes are in ``docs/benchmarks.md``.
"""

from __future__ import annotations

import operator

import numpy as np

from specframe.errors import CodecError
from specframe_compression.format.entropy import decode_ints, encode_ints, estimate_bits, ints_count
from specframe_compression.format.errors import CodecParameterError
from specframe_compression.format.frontier import Frontier, apply_face, frontier_symbol
from specframe_compression.format.varint import ByteReader, put_uvarint

_FACES_FORMAT = 1
_MAX_VERTICES = 1 << 62
_N_STREAMS = 15
(_G, _R0, _R1, _R2, _K0, _K1, _K2, _K3, _K4, _NEWG, _NEWX, _OLDR, _OLDXR, _OLDD, _XK) = range(_N_STREAMS)


def _as_faces(F, n_vertices) -> tuple[list, int]:
    try:
        nv = operator.index(n_vertices)
    except TypeError:
        raise CodecParameterError(f"n_vertices must be an integer, got {type(n_vertices).__name__}") from None
    if not 0 <= nv <= _MAX_VERTICES:
        raise CodecParameterError(f"n_vertices must be in 0..2**62, got {nv}")
    A = np.asarray(F)
    if A.size == 0 and A.ndim in (1, 2):
        A = A.reshape(0, 3)
    if A.ndim != 2 or A.shape[1] != 3:
        raise CodecParameterError(f"faces must be an (f, 3) array, got shape {A.shape}")
    if A.size and A.dtype.kind not in "iu":
        raise CodecParameterError(f"faces must be integers, got dtype {A.dtype}")
    if A.size and (A.min() < 0 or A.max() >= nv):
        raise CodecParameterError(f"face indices must be in 0..{nv - 1} (n_vertices={nv}), found "
                                  f"{int(A.min())}..{int(A.max())}")
    return A.astype(np.int64).tolist(), nv


def _label_rank(a: int, b: int, c: int, role: int) -> int:
    """Rank of ``(a, b, c)[role]`` when the roles are sorted by (label, role)."""
    if role == 0:
        return (b < a) + (c < a)
    if role == 1:
        return (a <= b) + (c < b)
    return (a <= c) + (b <= c)


def _role_of_rank(a: int, b: int, c: int, rank: int) -> int:
    """Inverse of :func:`_label_rank`: the role whose rank is ``rank``."""
    if (b < a) + (c < a) == rank:
        return 0
    if (a <= b) + (c < b) == rank:
        return 1
    return 2


# the role of a face's first vertex for rotation r (f[r] = a): r=0 -> a, r=1 -> c, r=2 -> b
_FIRST_ROLE = (0, 2, 1)
_ROT_OF_ROLE = (0, 2, 1)


def _face_streams(faces: list, nv: int) -> dict:
    """All candidate symbol streams of the faces (both gate modes, all predictions).

    Returns ``{"paths": [P0, P1], "NEWX": [...], "NEWX_REF": [...], "OLDXR": [...], "XK": [...]}``
    where path 0 ranks gates from the newest open half-edge and path 1 from the oldest; each path
    has ``G``, ``R`` and ``RL`` (3 rotation streams, plain and label-rank), ``K`` (5 kind streams),
    ``NEW`` (3 new-vertex streams: last new + 1, parallelogram, max(a, b) + 1), ``OLDR``, ``OLDD``.
    """
    open_he: dict = {}
    srt = Frontier(3 * len(faces))
    out: dict = {}
    inn: dict = {}
    seen: set = set()
    last_new = -1
    ref = 0
    paths = [{"G": [], "R": ([], [], []), "RL": ([], [], []), "K": ([], [], [], [], []),
              "NEW": ([], [], []), "OLDR": [], "OLDD": [], "prev": 0, "complete": True} for _ in range(2)]
    P0, P1 = paths
    # after a first part of the faces, stop following a gate mode that is clearly the worse one
    checkpoint = max(2048, len(faces) // 8)
    use0 = use1 = True
    XK: list = []
    NEWX: list = []
    NEWX_REF: list = []
    OLDXR: list = []

    def classify(st, r, f):
        a, b, c = f[r], f[r - 2], f[r - 1]
        rl = _label_rank(a, b, c, _FIRST_ROLE[r])
        if c not in seen:
            s_, j_ = divmod(st, 3)
            return rl, 0, (c - last_new - 1, c - (a + b - faces[s_][j_ - 1]), c - max(a, b) - 1)
        oa = out.get(a)
        if oa and oa[-1] == c:
            return rl, 1, None
        ib = inn.get(b)
        if ib and ib[-1] == c:
            return rl, 2, None
        sym = frontier_symbol(c, nv, open_he, srt, out, inn)
        return (rl, 4, c - a) if sym is None else (rl, 3, sym)

    def record(P, g, r, res):
        P["G"].append(g)
        ctx = (g if g < 3 else 3) - 1
        P["R"][ctx].append(r)
        rl, kind, val = res
        P["RL"][ctx].append(rl)
        P["K"][P["prev"]].append(kind)
        P["prev"] = kind
        if kind == 0:
            for q in range(3):
                P["NEW"][q].append(val[q])
        elif kind == 3:
            P["OLDR"].append(val)
        elif kind == 4:
            P["OLDD"].append(val)

    for i, f in enumerate(faces):
        if i == checkpoint:
            e0, e1 = estimate_bits(P0["G"]), estimate_bits(P1["G"])
            if e0 > 1.15 * e1:
                use0 = P0["complete"] = False
            elif e1 > 1.15 * e0:
                use1 = P1["complete"] = False
        f0, f1, f2 = f
        s0 = open_he.get(f1 * nv + f0)
        s1 = open_he.get(f2 * nv + f1)
        s2 = open_he.get(f0 * nv + f2)
        rn = ro = -1
        stn = sto = 0
        if s0 is not None:
            stn = sto = s0
            rn = ro = 0
        if s1 is not None:
            if rn < 0 or s1 > stn:
                stn, rn = s1, 1
            if ro < 0 or s1 < sto:
                sto, ro = s1, 1
        if s2 is not None:
            if rn < 0 or s2 > stn:
                stn, rn = s2, 2
            if ro < 0 or s2 < sto:
                sto, ro = s2, 2
        if rn < 0:  # escape: no half-edge shared with the frontier
            P0["G"].append(0)
            P1["G"].append(0)
            for v in f:
                if v not in seen:
                    seen.add(v)
                    XK.append(0)
                    NEWX.append(v - last_new - 1)
                    NEWX_REF.append(v - ref)
                    last_new = v
                else:
                    sym = frontier_symbol(v, nv, open_he, srt, out, inn)
                    if sym is None:
                        XK.append(2)
                        P0["OLDD"].append(v - ref)
                        P1["OLDD"].append(v - ref)
                    else:
                        XK.append(1)
                        OLDXR.append(sym)
                ref = v
        else:
            if use0:
                res = classify(stn, rn, f)
                record(P0, srt.above(stn) + 1, rn, res)
            if use1:
                if ro != rn or not use0:
                    res = classify(sto, ro, f)
                record(P1, srt.below(sto) + 1, ro, res)
            c = f[rn - 1]
            if c not in seen:
                seen.add(c)
                last_new = c
            ref = f2
        apply_face(i, f, nv, open_he, srt, out, inn)
    return {"paths": paths, "NEWX": NEWX, "NEWX_REF": NEWX_REF, "OLDXR": OLDXR, "XK": XK}


class _Sizes:
    """encode_ints with memory: each candidate stream is encoded once."""

    def __init__(self):
        self.cache: dict[int, bytes] = {}

    def __call__(self, values: list) -> bytes:
        key = id(values)
        if key not in self.cache:
            self.cache[key] = encode_ints(np.asarray(values, dtype=np.int64))
        return self.cache[key]


def _select_streams(cand: dict) -> tuple[int, int, list]:
    """The gate mode, the prediction modes and the 15 encoded streams, smallest of the candidates."""
    enc = _Sizes()

    def cheapest(options: list) -> int:
        return min(range(len(options)), key=lambda q: sum(len(enc(v)) for v in options[q]))

    newx_ref = cheapest([[cand["NEWX"]], [cand["NEWX_REF"]]])
    P0, P1 = cand["paths"]
    # the gate mode: by the estimate when clear, else by the encoded size of what depends on it
    if not (P0["complete"] and P1["complete"]):
        modes_to_try = [0 if P0["complete"] else 1]
    else:
        est = [estimate_bits(P["G"]) for P in (P0, P1)]
        modes_to_try = [int(est[1] < est[0])] if min(est) < 0.8 * max(est) else [0, 1]
    best = None
    for mode in modes_to_try:
        P = cand["paths"][mode]
        new_q = cheapest([[v] for v in P["NEW"]])
        rot_l = cheapest([list(P["R"]), list(P["RL"])])
        streams = [P["G"], *(P["RL"] if rot_l else P["R"]), *P["K"], P["NEW"][new_q],
                   cand["NEWX_REF"] if newx_ref else cand["NEWX"], P["OLDR"], cand["OLDXR"], P["OLDD"],
                   cand["XK"]]
        size = sum(len(enc(v)) for v in streams)
        if best is None or size < best[0]:
            best = (size, mode, new_q | (newx_ref << 2) | (rot_l << 3), [enc(v) for v in streams])
    return best[1], best[2], best[3]


def encode_faces(F, n_vertices: int) -> bytes:
    """Losslessly encode a face array: the same faces, in the same order, same vertex order.

    ``F``: (f, 3) integer array of vertex indices in ``0..n_vertices-1`` (degenerate, duplicate,
    non-manifold and inconsistently oriented faces are all fine). Returns bytes for
    :func:`decode_faces`; see the module docstring for the scheme.
    """
    faces, nv = _as_faces(F, n_vertices)
    mode, modes, streams = _select_streams(_face_streams(faces, nv))
    buf = bytearray([_FACES_FORMAT])
    put_uvarint(buf, nv)
    put_uvarint(buf, len(faces))
    buf.append(mode)
    buf.append(modes)
    for enc in streams:
        put_uvarint(buf, len(enc))
        buf += enc
    return bytes(buf)


def _faces_head(data: bytes, where: str) -> tuple[ByteReader, int, int, int, int]:
    rd = ByteReader.of(data, where)
    fmt = rd.u8("the connectivity format")
    if fmt != _FACES_FORMAT:
        raise CodecError(f"{where}: unknown connectivity format {fmt} (this specframe reads {_FACES_FORMAT}): "
                         f"the data is corrupt or from a newer specframe")
    nv = rd.uvarint("the vertex count", _MAX_VERTICES)
    nf = rd.uvarint("the face count")
    mode = rd.u8("the gate mode")
    modes = rd.u8("the prediction modes")
    if mode > 1 or modes > 15 or modes & 3 == 3:
        raise CodecError(f"{where}: unknown coding modes {mode}/{modes}: the data is corrupt or from a newer specframe")
    return rd, nv, nf, mode, modes


def faces_counts(data: bytes, *, where: str = "<faces>") -> tuple[int, int]:
    """``(n_vertices, n_faces)`` of an :func:`encode_faces` payload, read without decoding the faces.

    The face count is checked against its gate stream (one gate per face), whose own count is
    checked against what its bytes can hold: a count the payload cannot hold is refused here.
    """
    rd, nv, nf, _, _ = _faces_head(data, where)
    length = rd.uvarint("a stream length", len(rd.data))
    gates = ints_count(rd.take(length, "stream 0"), where=f"{where} stream 0")
    if gates != nf:
        raise CodecError(f"{where}: {gates} gates for {nf} faces: the data is corrupt")
    return nv, nf


def decode_faces(data: bytes, *, where: str = "<faces>") -> tuple[np.ndarray, int]:
    """Inverse of :func:`encode_faces`: ``(F, n_vertices)``, F an (f, 3) int64 array.

    Every index is checked to lie in ``0..n_vertices-1``; corrupt data raises CodecError.
    """
    rd, nv, nf, mode, modes = _faces_head(data, where)
    streams = []
    for k in range(_N_STREAMS):
        length = rd.uvarint("a stream length", len(rd.data))
        streams.append(decode_ints(rd.take(length, f"stream {k}"), where=f"{where} stream {k}").tolist())
    if rd.pos != len(rd.data):
        raise CodecError(f"{where}: {len(rd.data) - rd.pos} trailing bytes after the streams")
    if len(streams[_G]) != nf:
        raise CodecError(f"{where}: {len(streams[_G])} gates for {nf} faces: the data is corrupt")
    try:
        faces = _decode_faces_loop(streams, nv, nf, mode, modes, where)
    except (IndexError, KeyError, ValueError) as e:
        if isinstance(e, CodecError):
            raise
        raise CodecError(f"{where}: the connectivity streams are inconsistent ({type(e).__name__}): "
                         f"the data is corrupt") from None
    F = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    return F, nv


def _decode_faces_loop(streams, nv, nf, mode, modes, where):
    it = [0] * _N_STREAMS

    def nxt(k):
        v = streams[k][it[k]]
        it[k] += 1
        return v

    open_he: dict = {}
    srt = Frontier(3 * nf)
    out: dict = {}
    inn: dict = {}
    seen: set = set()
    last_new = -1
    ref = 0
    prev_kind = 0
    faces: list = []
    new_q = modes & 3
    newx_ref = modes & 4
    rot_label = modes & 8

    def bad(msg):
        return CodecError(f"{where}: face {len(faces)}: {msg}: the data is corrupt")

    def check_new(v):
        if not 0 <= v < nv:
            raise bad(f"vertex {v} out of range 0..{nv - 1}")
        if v in seen:
            raise bad(f"vertex {v} coded as new but already used")
        seen.add(v)

    def frontier(sym):
        rank, side = divmod(sym, 2)
        if not 0 <= rank < srt.n:
            raise bad(f"frontier rank {rank} out of range (frontier of {srt.n})")
        s, j = divmod(srt.newest(rank), 3)
        return faces[s][j] if side == 0 else faces[s][j - 2]

    G = streams[_G]
    for i in range(nf):
        g = G[i]
        it[_G] += 1
        if g == 0:
            f = []
            for _ in range(3):
                kx = nxt(_XK)
                if kx == 0:
                    v = nxt(_NEWX) + (ref if newx_ref else last_new + 1)
                    check_new(v)
                    last_new = v
                elif kx == 1:
                    v = frontier(nxt(_OLDXR))
                elif kx == 2:
                    v = ref + nxt(_OLDD)
                    if v not in seen:
                        raise bad(f"old vertex {v} is not a used vertex")
                else:
                    raise bad(f"unknown vertex kind {kx}")
                f.append(v)
                ref = v
        else:
            if not 1 <= g <= srt.n:
                raise bad(f"gate {g} out of range (frontier of {srt.n})")
            st = srt.newest(g - 1) if mode == 0 else srt.oldest(g - 1)
            s, j = divmod(st, 3)
            fs = faces[s]
            a, b = fs[j - 2], fs[j]   # the open half-edge is fs[j] -> fs[j+1]; the face holds its twin
            r = nxt(_R0 + min(g, 3) - 1)
            kind = nxt(_K0 + prev_kind)
            prev_kind = kind
            if kind == 0:
                d = nxt(_NEWG)
                if new_q == 0:
                    c = d + last_new + 1
                elif new_q == 1:
                    c = d + a + b - fs[j - 1]
                else:
                    c = d + max(a, b) + 1
                check_new(c)
                last_new = c
            elif kind == 1:
                oa = out.get(a)
                if not oa:
                    raise bad("fan closing at a vertex without open half-edges")
                c = oa[-1]
            elif kind == 2:
                ib = inn.get(b)
                if not ib:
                    raise bad("fan closing at a vertex without open half-edges")
                c = ib[-1]
            elif kind == 3:
                c = frontier(nxt(_OLDR))
            elif kind == 4:
                c = a + nxt(_OLDD)
                if c not in seen:
                    raise bad(f"old vertex {c} is not a used vertex")
            else:
                raise bad(f"unknown vertex kind {kind}")
            if not 0 <= r <= 2:
                raise bad(f"rotation {r} is not 0, 1 or 2")
            if rot_label:
                r = _ROT_OF_ROLE[_role_of_rank(a, b, c, r)]
            if r == 0:
                f = [a, b, c]
            elif r == 1:
                f = [c, a, b]
            else:
                f = [b, c, a]
            ref = f[2]
        faces.append(f)
        apply_face(i, f, nv, open_he, srt, out, inn)
    for k in range(_N_STREAMS):
        if it[k] != len(streams[k]):
            raise CodecError(f"{where}: stream {k} holds {len(streams[k])} values, {it[k]} were used: "
                             f"the data is corrupt")
    return faces
