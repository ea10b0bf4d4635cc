"""Connectivity coding in traversal order (:func:`encode_traversal`, :func:`decode_traversal`):
Edgebreaker (Rossignac 1999, and its corner-table form, Rossignac 2001), with the vertices
relabelled in the order the traversal meets them, so the geometry can follow that order.

What is kept. The decoded faces, mapped through ``TraversalCode.vertex_order``, are the input
faces with their orientation (each face as a cyclic rotation of itself), as a multiset; the face
order, the rotations and the vertex labels are the traversal's. Vertices no face uses keep a label,
after all the others. Every face array is accepted:

* boundaries: each loop of free edges is closed by a dummy vertex and a fan of dummy faces (see
  :mod:`~specframe_compression.format.corner_table`); the decoder drops the faces on dummy vertices,
  whose labels are listed;
* several components: one traversal each; handles (genus > 0): the gluings the CLERS string cannot
  tell are stored as explicit pairs (:mod:`~specframe_compression.format.clers`);
* non-manifold edges and vertices, inconsistent orientation, duplicate faces: the mesh is cut into a
  manifold (the edges cut, the vertices split into fans), coded as above, with the list of split
  vertices that are one input vertex (*identifications*); degenerate faces (a repeated vertex) are
  coded apart with :func:`~specframe_compression.format.connectivity.encode_faces`. Such a mesh is
  also coded by ``encode_faces`` in the input order, and the smaller of the two is kept (method
  ``faces``: ``vertex_order`` is then the identity and ``faces`` the input).

Format (``uvarint`` = LEB128; streams are :func:`~specframe_compression.format.entropy.encode_ints`
payloads, each preceded by its uvarint length)::

    u8 version (1) | u8 16 · method (0 edgebreaker, 1 faces) + sections
    method 1 (sections 0): an encode_faces payload
    method 0: sections: bit 0 explicit pairs, 1 dummies, 2 identifications, 3 degenerate faces |
              uvarint n_vertices | uvarint n_components | CLERS symbols (clers.encode_symbols, to the end if no section) |
              the sections present, in that order: explicit pairs (2 streams: first position gaps,
              second - first), dummy labels (gaps), identifications (2 streams: split-label gaps of
              the copies, copy - original), the degenerate faces (an encode_faces payload, to the end)
    method 2: as method 0 with, before the symbols, the handle edges: 2 streams, the gaps of the
              first edges ``2 · symbol + side`` and the differences of ``second - first``; the
              backward valence contexts leave them out and glue them (clers_context), and the
              gluing takes them as explicit pairs besides those of the section. Tried when a mesh
              needs explicit pairs (handles, cuts); the smaller of methods 0 and 2 is kept.

Labels. *A-labels* number the vertices of the closed table (dummies included) in the order of first
appearance over the decoded faces' corners; dropping the dummies gives *split labels*; dropping the
copies of identified vertices gives the final labels. Degenerate faces' new vertices come next, in
order of first appearance, and unused vertices last.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from specframe.errors import CodecError
from specframe_compression.format import clers
from specframe_compression.format.connectivity import _as_faces, decode_faces, encode_faces
from specframe_compression.format.corner_table import (
    closed_corner_table, component_labels, degenerate_faces, next_corner,
)
from specframe_compression.format.entropy import decode_ints, encode_ints
from specframe_compression.format.varint import ByteReader, put_uvarint

_VERSION = 1
_M_EDGEBREAKER, _M_FACES, _M_HANDLES = 0, 1, 2
_METHODS = {_M_EDGEBREAKER: "edgebreaker", _M_FACES: "faces", _M_HANDLES: "edgebreaker"}
_MAX_VERTICES = 1 << 62
_MAX_STARTS = 8          # traversal starts tried on a small mesh
_START_BUDGET = 100_000  # faces traversed in all, over the starts tried


@dataclass(frozen=True)
class TraversalCode:
    """The result of :func:`encode_traversal`.

    ``data``: the self-describing, versioned connectivity bytes; ``vertex_order`` (n,) int64: new
    vertex ``i`` is input vertex ``vertex_order[i]`` (a permutation of ``range(n)``); ``faces``
    (m, 3) int64 in new labels, exactly what ``decode_traversal(data)`` returns; ``method``:
    ``"edgebreaker"`` or ``"faces"`` (the order-preserving fallback).
    """

    data: bytes
    vertex_order: np.ndarray
    faces: np.ndarray
    method: str


def _traverse(V: np.ndarray, O: np.ndarray, n_classes: int, start: int = 0,
              rotation: int = 0) -> tuple[list, list, int]:
    """Edgebreaker on a closed corner table: ``(symbols, tips, n_components)``; ``tips[k]`` is the
    corner by which the k-th face is entered (the first corner of a component's first face).

    Components start at their first face in the order ``start, start + 1, …, start - 1`` (mod the
    face count), at its corner ``rotation``."""
    Vl, Ol = V.tolist(), O.tolist()
    nf = len(Vl) // 3
    U = bytearray(nf)
    M = bytearray(n_classes)
    symbols: list = []
    tips: list = []
    n_comp = 0
    for t0 in [*range(start, nf), *range(start)]:
        if U[t0]:
            continue
        n_comp += 1
        c0 = 3 * t0 + rotation
        U[t0] = 1
        M[Vl[3 * t0]] = M[Vl[3 * t0 + 1]] = M[Vl[3 * t0 + 2]] = 1
        tips.append(c0)
        stack: list = []
        c = Ol[c0]
        while True:
            U[c // 3] = 1
            tips.append(c)
            m3 = c % 3
            r = Ol[c + 1 if m3 < 2 else c - 2]
            l = Ol[c - 1 if m3 else c + 2]
            v = Vl[c]
            if not M[v]:
                M[v] = 1
                symbols.append(clers.C)
                c = r
                continue
            if U[r // 3]:
                if not U[l // 3]:
                    symbols.append(clers.R)
                    c = l
                    continue
                symbols.append(clers.E)
                while stack:
                    l, at = stack.pop()
                    if not U[l // 3]:
                        c = l
                        break
                    symbols[at] = clers.L  # a handle: the left side was reached from the right
                else:
                    break
            elif U[l // 3]:
                symbols.append(clers.L)
                c = r
            else:
                stack.append((l, len(symbols)))
                symbols.append(clers.S)
                c = r
    return symbols, tips, n_comp


def _labels(cls: np.ndarray) -> np.ndarray:
    """A-label of each corner: its class numbered by order of first appearance."""
    _, first, inv = np.unique(cls, return_index=True, return_inverse=True)
    rank = np.empty(first.size, dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(first.size)
    return rank[inv.reshape(-1)]


def _final_faces(a_lab: np.ndarray, dummies: np.ndarray, copies: np.ndarray, originals: np.ndarray,
                 where: str) -> tuple[np.ndarray, int]:
    """Faces in final labels from the corners' A-labels (3T,), and the number of final labels."""
    n_a = int(a_lab.max()) + 1 if a_lab.size else 0
    if dummies.size and (dummies[0] < 0 or dummies[-1] >= n_a or np.any(np.diff(dummies) <= 0)):
        raise CodecError(f"{where}: the dummy vertex labels are not increasing in 0..{n_a - 1}: the data is corrupt")
    is_dummy = np.zeros(n_a, dtype=bool)
    is_dummy[dummies] = True
    split_of_a = np.cumsum(~is_dummy) - 1
    n_split = n_a - dummies.size
    if copies.size and (copies[0] < 0 or copies[-1] >= n_split or np.any(np.diff(copies) <= 0)
                        or np.any(originals < 0) or np.any(originals >= copies)):
        raise CodecError(f"{where}: the vertex identifications are out of range: the data is corrupt")
    is_copy = np.zeros(n_split, dtype=bool)
    is_copy[copies] = True
    if np.any(is_copy[originals]):
        raise CodecError(f"{where}: a vertex is identified with a copy: the data is corrupt")
    final_of_split = np.cumsum(~is_copy) - 1
    final_of_split[copies] = final_of_split[originals]
    tri = a_lab.reshape(-1, 3)
    keep = ~is_dummy[tri].any(axis=1)
    return final_of_split[split_of_a[tri[keep]]], n_split - copies.size


def _put_stream(buf: bytearray, values) -> None:
    enc = encode_ints(np.asarray(values, dtype=np.int64))
    put_uvarint(buf, len(enc))
    buf += enc


def _gaps(sorted_values: np.ndarray) -> np.ndarray:
    return np.diff(sorted_values, prepend=0) if sorted_values.size else sorted_values


def _handle_pairs(opens, starts, partner, tour_a, sym_face, n_sym, T):
    """``(explicit pairs, tracker pairs)`` of method 2, or None: the crossing cuts' edges between
    two non-first faces, by face and side (``2 · symbol + side``), and the tour-position pairs the
    gluing still needs besides them."""
    sym_of_face = np.full(T, -1, dtype=np.int64)
    sym_of_face[np.asarray(sym_face, dtype=np.int64)] = np.arange(n_sym)
    cross = np.asarray(clers.crossing_pairs(opens, partner), dtype=np.int64).reshape(-1, 2)
    corner = tour_a[cross]
    sym = sym_of_face[corner // 3]
    keep = (sym >= 0).all(axis=1)
    if not keep.any():
        return None
    ids = np.sort(2 * sym[keep] + corner[keep] % 3 - 1, axis=1)
    ids = ids[np.argsort(ids[:, 0], kind="stable")]
    initial = [tuple(p) for p in cross[keep].tolist()]
    extra = sorted(set(clers.explicit_pairs(opens, starts, partner, initial)) - set(initial))
    return np.asarray(extra, dtype=np.int64).reshape(-1, 2), ids


def _serialize(nv, n_comp, symbols, pairs, handles, streams) -> bytes:
    """The method 0 (``handles`` None) or 2 payload; ``streams``: dummies, copies, originals and the
    degenerate faces' payload."""
    dummies, copies, originals, extra = streams
    flags = (pairs.size > 0) | (dummies.size > 0) << 1 | (copies.size > 0) << 2 | (len(extra) > 0) << 3
    method = _M_EDGEBREAKER if handles is None else _M_HANDLES
    buf = bytearray([_VERSION, method << 4 | flags])
    put_uvarint(buf, nv)
    put_uvarint(buf, n_comp)
    tracker = None
    if handles is not None:
        _put_stream(buf, _gaps(handles[:, 0]))
        _put_stream(buf, _gaps(handles[:, 1] - handles[:, 0]))  # the cuts run side by side: lengths vary slowly
        tracker = {**dict(handles.tolist()), **dict(handles[:, ::-1].tolist())}
    buf += clers.encode_symbols(symbols, last=not flags, pairs=tracker)
    if pairs.size:
        _put_stream(buf, _gaps(pairs[:, 0]))
        _put_stream(buf, pairs[:, 1] - pairs[:, 0])
    if dummies.size:
        _put_stream(buf, _gaps(dummies))
    if copies.size:
        _put_stream(buf, _gaps(copies))
        _put_stream(buf, copies - originals)
    buf += extra
    return bytes(buf)


def _encode_edgebreaker(F: np.ndarray, nv: int) -> tuple[bytes, np.ndarray, np.ndarray, int]:
    """``(data, vertex_order, faces, n_identifications + n_degenerate)``."""
    tab = closed_corner_table(F)
    T = tab.n_faces
    # the traversal's start changes the string: try a few (as many as the face budget allows), keep the cheapest
    trials = max(1, min(_MAX_STARTS, _START_BUDGET // max(T, 1)))
    best = None
    for j in range(trials):
        run = _traverse(tab.V, tab.O, tab.n_fans + tab.n_loops, (j * T) // trials, j % 3)
        bits = clers.estimate_bits(run[0]) if trials > 1 else 0.0
        if best is None or bits < best[0]:
            best = (bits, run)
    symbols, tips, n_comp = best[1]
    tip = np.asarray(tips, dtype=np.int64).reshape(-1, 1)
    enc_of_dec = (tip - tip % 3 + (tip % 3 + np.arange(3)) % 3).reshape(-1)
    dec_of_enc = np.empty(3 * T, dtype=np.int64)
    dec_of_enc[enc_of_dec] = np.arange(3 * T)
    _, tour, opens, starts, sym_face = clers.spanning_tree(symbols, n_comp, "<faces>")
    tour_a = np.asarray(tour, dtype=np.int64)
    pos_of_dec = np.full(3 * T, -1, dtype=np.int64)
    pos_of_dec[tour_a] = np.arange(tour_a.size)
    partner = pos_of_dec[dec_of_enc[tab.O[enc_of_dec[tour_a]]]].tolist()
    pairs = np.asarray(clers.explicit_pairs(opens, starts, partner), dtype=np.int64).reshape(-1, 2)
    cls = tab.V[enc_of_dec]
    a_lab = _labels(cls)
    n_a = int(a_lab.max()) + 1 if T else 0
    class_of_a = np.empty(n_a, dtype=np.int64)
    class_of_a[a_lab] = cls
    dummies = np.flatnonzero(class_of_a >= tab.n_fans)
    split_vertex = tab.fan_vertex[class_of_a[class_of_a < tab.n_fans]]
    _, first = np.unique(split_vertex, return_index=True)
    is_orig = np.zeros(split_vertex.size, dtype=bool)
    is_orig[first] = True
    copies = np.flatnonzero(~is_orig)
    orig_of_vertex = np.full(nv, -1, dtype=np.int64)
    orig_of_vertex[split_vertex[first]] = first
    originals = orig_of_vertex[split_vertex[copies]]
    faces, n_used = _final_faces(a_lab, dummies, copies, originals, "<faces>")
    order = split_vertex[is_orig]
    # degenerate faces: their new vertices next, then the unused ones
    deg = F[degenerate_faces(F)]
    new_of_old = np.full(nv, -1, dtype=np.int64)
    new_of_old[order] = np.arange(n_used)
    extra = b""
    if deg.size:
        flat = deg.reshape(-1)
        fresh = flat[new_of_old[flat] < 0]
        _, idx = np.unique(fresh, return_index=True)
        fresh = fresh[np.sort(idx)]
        new_of_old[fresh] = n_used + np.arange(fresh.size)
        order = np.concatenate([order, fresh])
        deg_new = new_of_old[deg]
        extra = encode_faces(deg_new, nv)
        faces = np.concatenate([faces, deg_new])
    unused = np.flatnonzero(new_of_old < 0)
    order = np.concatenate([order, unused]).astype(np.int64)
    streams = (dummies, copies, originals, extra)
    data = _serialize(nv, n_comp, symbols, pairs, None, streams)
    if pairs.size:  # handles or cuts: also try listing the crossing cuts for the valence contexts
        handles = _handle_pairs(opens, starts, partner, tour_a, sym_face, len(symbols), T)
        if handles is not None:
            alt = _serialize(nv, n_comp, symbols, handles[0], handles[1], streams)
            if len(alt) < len(data):
                data = alt
    return data, order, faces.astype(np.int64).reshape(-1, 3), copies.size + deg.shape[0]


def encode_traversal(F, n_vertices: int) -> TraversalCode:
    """Code the faces ``F`` (m, 3) integer array in ``0..n_vertices-1`` in Edgebreaker order.

    Any face array is accepted (see the module docstring for boundaries, components, handles and
    non-manifold meshes). Returns a :class:`TraversalCode`; ``decode_traversal(code.data)`` gives
    ``(code.faces, n_vertices)``, and ``code.vertex_order[code.faces]`` is ``F`` up to the face
    order and a cyclic rotation of each face.
    """
    faces_list, nv = _as_faces(F, n_vertices)
    A = np.asarray(faces_list, dtype=np.int64).reshape(-1, 3)
    data, order, faces, n_cut = _encode_edgebreaker(A, nv)
    method = _M_EDGEBREAKER
    if n_cut:  # a cut mesh: the order-preserving coder may be smaller
        alt = bytes([_VERSION, _M_FACES << 4]) + encode_faces(A, nv)
        if len(alt) < len(data):
            data, order, faces, method = alt, np.arange(nv, dtype=np.int64), A, _M_FACES
    return TraversalCode(data, order, faces, _METHODS[method])


def _read_stream(rd: ByteReader, what: str, where: str) -> np.ndarray:
    length = rd.uvarint(f"the length of the {what}", len(rd.data))
    return decode_ints(rd.take(length, what), where=f"{where} {what}")


def _cumsum_nonneg(gaps: np.ndarray, what: str, where: str) -> np.ndarray:
    if gaps.size and (gaps.min() < 0 or gaps.max() > _MAX_VERTICES):
        raise CodecError(f"{where}: the {what} are not increasing: the data is corrupt")
    return np.cumsum(gaps)


def decode_traversal(data: bytes, *, where: str = "<faces>") -> tuple[np.ndarray, int]:
    """Inverse of :func:`encode_traversal`: ``(faces (m, 3) int64, n_vertices)`` in the traversal's
    labels. Corrupt or truncated data raises :class:`~specframe.errors.CodecError`."""
    rd = ByteReader.of(data, where)
    version = rd.u8("the connectivity version")
    if version != _VERSION:
        raise CodecError(f"{where}: unknown traversal connectivity version {version} (this specframe reads "
                         f"{_VERSION}): the data is corrupt or from a newer specframe")
    method, flags = divmod(rd.u8("the connectivity method"), 16)
    if method == _M_FACES and not flags:
        return decode_faces(rd.rest(), where=where)
    if method not in (_M_EDGEBREAKER, _M_HANDLES):
        raise CodecError(f"{where}: unknown connectivity method {method}/{flags} (this specframe knows 0-2): "
                         f"the data is corrupt or from a newer specframe")
    nv = rd.uvarint("the vertex count", _MAX_VERTICES)
    n_comp = rd.uvarint("the component count", len(rd.data) * 8192 + 65536)
    tracker = handles = None
    if method == _M_HANDLES:
        h0 = _cumsum_nonneg(_read_stream(rd, "handle edges", where), "handle edges", where)
        h1 = _read_stream(rd, "handle partners", where)
        if h1.size and np.abs(h1).max() > _MAX_VERTICES:
            raise CodecError(f"{where}: the handle edge streams are inconsistent: the data is corrupt")
        h1 = np.cumsum(h1)
        if h0.size != h1.size or not h0.size or h1.min() <= 0 or h1.max() > _MAX_VERTICES:
            raise CodecError(f"{where}: the handle edge streams are inconsistent: the data is corrupt")
        handles = np.stack([h0, h0 + h1], axis=1)
        if np.unique(handles).size != handles.size:
            raise CodecError(f"{where}: a handle edge is listed twice: the data is corrupt")
        tracker = {**dict(handles.tolist()), **dict(handles[:, ::-1].tolist())}
    symbols = clers.decode_symbols(rd, where, last=not flags, pairs=tracker)
    if n_comp > len(symbols) or (symbols and not n_comp):
        raise CodecError(f"{where}: {n_comp} components for {len(symbols)} traversal symbols: the data is corrupt")
    none = np.zeros(0, dtype=np.int64)
    gap_p = _read_stream(rd, "explicit pair positions", where) if flags & 1 else none
    len_p = _read_stream(rd, "explicit pair lengths", where) if flags & 1 else none
    dummies = _cumsum_nonneg(_read_stream(rd, "dummy labels", where), "dummy labels", where) if flags & 2 else none
    copies = _cumsum_nonneg(_read_stream(rd, "identified copies", where), "identified copies", where) \
        if flags & 4 else none
    back = _read_stream(rd, "identified originals", where) if flags & 4 else none
    extra = rd.rest() if flags & 8 else b""
    if rd.pos != len(rd.data):
        raise CodecError(f"{where}: {len(rd.data) - rd.pos} trailing bytes after the connectivity")
    if gap_p.size != len_p.size or copies.size != back.size:
        raise CodecError(f"{where}: the explicit pair or identification streams differ in length: the data is corrupt")
    O, tour, opens, starts, sym_face = clers.spanning_tree(symbols, n_comp, where)
    first = _cumsum_nonneg(gap_p, "explicit pair positions", where)
    if len_p.size and (len_p.min() <= 0 or len_p.max() > len(tour)):
        raise CodecError(f"{where}: an explicit pair length is out of range: the data is corrupt")
    pairs = list(zip(first.tolist(), (first + len_p).tolist()))
    if handles is not None:
        pairs = sorted(pairs + _handle_positions(handles, sym_face, tour, len(O), where))
    clers.glue_free_edges(O, tour, opens, starts, pairs, where)
    a_lab = _corner_labels(O)
    faces, n_used = _final_faces(a_lab, dummies, copies, copies - back, where)
    if n_used > nv:
        raise CodecError(f"{where}: the traversal has {n_used} vertices, the header says {nv}: the data is corrupt")
    if flags & 8:
        deg, nv2 = decode_faces(extra, where=f"{where} degenerate faces")
        if nv2 != nv:
            raise CodecError(f"{where}: the degenerate faces are for {nv2} vertices, not {nv}: the data is corrupt")
        faces = np.concatenate([faces, deg])
    return faces.astype(np.int64).reshape(-1, 3), nv


def _handle_positions(handles: np.ndarray, sym_face: list, tour: list, n_corners: int, where: str) -> list:
    """The tour positions ``(p, q)``, ``p < q``, of the handle edges (``2 · symbol + side``)."""
    if handles.max() >= 2 * len(sym_face):
        raise CodecError(f"{where}: a handle edge is out of range: the data is corrupt")
    pos = np.full(n_corners, -1, dtype=np.int64)
    pos[np.asarray(tour, dtype=np.int64)] = np.arange(len(tour))
    corner = 3 * np.asarray(sym_face, dtype=np.int64)[handles >> 1] + 1 + (handles & 1)
    p = pos[corner]
    if p.size and p.min() < 0:
        raise CodecError(f"{where}: a handle edge is not a free edge of the traversal: the data is corrupt")
    return [(min(a, b), max(a, b)) for a, b in p.tolist()]


def _corner_labels(O: list) -> np.ndarray:
    """A-labels of the corners of a closed decoded table: vertices are the fans of the corners."""
    n = len(O)
    Oa = np.asarray(O, dtype=np.int64)
    c = np.arange(n, dtype=np.int64)
    fan = component_labels(n, c, next_corner(Oa[next_corner(c)]))
    return _labels(fan)
