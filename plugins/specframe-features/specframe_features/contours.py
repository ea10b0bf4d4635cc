"""Level sets of a per-vertex field on a triangle mesh: segments, perimeters, points and polylines.

A level set ``{x : f(x) = c}`` of the piecewise-linear interpolation of ``f (n,)`` crosses a face when
its corner values straddle ``c`` (one corner below, ``f < c``, and one at or above); it enters and leaves
through two edges, at the points found by linear interpolation along them: one straight segment per
crossed face. All components of one level set are taken together (the method: "contours with the same
value are considered as a whole").
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def crossing_faces(values_at_corners: np.ndarray, level: float) -> np.ndarray:
    """``(f,)`` bool: the faces whose ``(f, 3)`` corner values straddle ``level``."""
    below = values_at_corners < level
    count = below.sum(axis=1)
    return (count == 1) | (count == 2)


def level_segments(points_at_corners: np.ndarray, values_at_corners: np.ndarray, level: float) -> np.ndarray:
    """``(s, 2, 3)``: the segment of the level set in each crossed face.

    ``points_at_corners (f, 3, 3)`` and ``values_at_corners (f, 3)`` are the corner positions and values of
    the faces to consider (typically those near a region). Each segment's end points lie on two edges of
    its face.
    """
    cross = crossing_faces(values_at_corners, level)
    if not cross.any():
        return np.empty((0, 2, 3))
    return crossed_segments(points_at_corners[cross], values_at_corners[cross], level)


def crossed_segments(P: np.ndarray, f: np.ndarray, level) -> np.ndarray:
    """``(m, 2, 3)`` segments of faces that all cross their level: corners ``P (m, 3, 3)``, values
    ``f (m, 3)``, ``level`` a scalar or one level per face ``(m,)``."""
    level = np.broadcast_to(np.asarray(level, dtype=np.float64), (f.shape[0],))
    order = np.argsort(f, axis=1, kind="stable")
    f = np.take_along_axis(f, order, axis=1)
    P = np.take_along_axis(P, order[:, :, None], axis=1)
    lo, mid, hi = f[:, 0], f[:, 1], f[:, 2]
    # one end on the long edge lo → hi; the other on lo → mid when the level is below mid, else mid → hi
    t = (level - lo) / (hi - lo)
    a = P[:, 0] + t[:, None] * (P[:, 2] - P[:, 0])
    first = level < mid
    start = np.where(first[:, None], P[:, 0], P[:, 1])
    stop = np.where(first[:, None], P[:, 1], P[:, 2])
    f0 = np.where(first, lo, mid)
    f1 = np.where(first, mid, hi)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(f1 > f0, (level - f0) / (f1 - f0), 0.0)
    b = start + u[:, None] * (stop - start)
    return np.stack([a, b], axis=1)


def edge_segments(corners: np.ndarray, face_ids: np.ndarray, f: np.ndarray, level: np.ndarray,
                  with_edges: bool = False):
    """:func:`crossed_segments` for many faces, found by edges: the segment's end points are the level's
    points on the two edges whose end points lie on either side (one ``< level``, one ``≥ level``), by
    linear interpolation along each edge (the same points up to round-off, without sorting corners).
    ``corners (F, 3, 3)`` of a face set, ``face_ids (m,)`` into it, their values ``f (m, 3)`` and
    ``level (m,)``; every face must cross its level. ``with_edges``: also the ``(m, 2)`` edge of its face
    (``k``: corner ``k`` to ``k + 1``) each end point lies on."""
    nxt = np.array([1, 2, 0])                          # edge k runs from corner k to corner k + 1
    below = f < level[:, None]
    r, k = np.nonzero(below != below[:, nxt])          # two edges per face, in face order
    k2 = np.take(nxt, k)
    fa, fb = np.take(f.reshape(-1), r * 3 + k), np.take(f.reshape(-1), r * 3 + k2)
    t = (np.take(level, r) - fa) / (fb - fa)
    flat = corners.reshape(-1, 3)
    base = np.take(face_ids, r) * 3
    start = np.take(flat, base + k, axis=0)
    points = np.take(flat, base + k2, axis=0)
    points -= start
    points *= t[:, None]
    points += start
    return (points.reshape(-1, 2, 3), k.reshape(-1, 2)) if with_edges else points.reshape(-1, 2, 3)


def perimeter(segments: np.ndarray) -> float:
    """Total length of ``segments (s, 2, 3)``."""
    return float(np.linalg.norm(segments[:, 1] - segments[:, 0], axis=1).sum()) if len(segments) else 0.0


def contour_points(segments: np.ndarray) -> np.ndarray:
    """``(2s, 3)`` the segments' end points: the level set's points on the mesh's edges (an interior edge's
    point appears twice, once per face, so every point has the same weight on a closed surface)."""
    return segments.reshape(-1, 3)


def polylines(segments: np.ndarray, decimals: int = 12) -> list[np.ndarray]:
    """The segments chained into polylines ``(k, 3)`` (closed ones repeat their first point at the end).

    End points are matched after rounding to ``decimals`` (the two faces of an edge compute its point
    from the same two corners, so they agree to rounding).
    """
    if not len(segments):
        return []
    ends = np.round(segments.reshape(-1, 3), decimals)
    _, ids = np.unique(ends, axis=0, return_inverse=True)
    ids = ids.reshape(-1, 2)
    points = segments.reshape(-1, 3)
    neighbours: dict[int, list[tuple[int, int]]] = {}
    for s, (i, j) in enumerate(ids.tolist()):
        neighbours.setdefault(i, []).append((s, j))
        neighbours.setdefault(j, []).append((s, i))
    where = {int(i): 2 * s + (0 if ids[s, 0] == i else 1) for s in range(len(ids)) for i in ids[s]}
    used = np.zeros(len(ids), dtype=bool)
    lines: list[np.ndarray] = []
    # open chains start at an end point of degree 1, then the closed loops remain
    starts = [i for i, nb in neighbours.items() if len(nb) == 1] + list(neighbours)
    for start in starts:
        if all(used[s] for s, _ in neighbours[start]):
            continue
        chain, here = [start], start
        while True:
            step = next(((s, j) for s, j in neighbours[here] if not used[s]), None)
            if step is None:
                break
            used[step[0]] = True
            here = step[1]
            chain.append(here)
        lines.append(points[[where[i] for i in chain]])
    return lines


def trimmed_histogram(distances: np.ndarray, bins: int, trim: float) -> np.ndarray:
    """``(bins,)`` fractions of ``distances`` in equal bins over ``[0, max]`` after the lowest and highest
    ``trim`` fraction are removed (eq. 5.4.8: ``num(b_j) / num(c)``); zeros for no distances."""
    d = np.sort(np.asarray(distances, dtype=np.float64))
    if d.size == 0:
        return np.zeros(bins)
    cut = int(np.floor(trim * d.size))
    kept = d[cut:d.size - cut] if d.size - 2 * cut > 0 else d
    top = float(kept[-1])
    if top <= 0:
        out = np.zeros(bins)
        out[0] = 1.0
        return out
    idx = np.minimum((kept / top * bins).astype(np.int64), bins - 1)
    return np.bincount(idx, minlength=bins) / kept.size


def _by_group_and_value(groups: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(groups, values, order)`` with ``order`` sorting by group, then by value within a group (equal
    values are interchangeable: in any order).

    Non-negative finite values sort by one key ``group · S + value`` with ``S`` a power of two above twice
    the largest value: rounding is monotone, so the key never inverts two values of a group, only merges
    values closer than its resolution into ties, which may come out in either order; the result is
    checked, and where a group's values are out of order (such a tie), they are sorted by value, then
    stably by group, as a pair of sorts does in every case."""
    top = float(values.max())
    if top >= 0 and float(values.min()) >= 0 and np.isfinite(top):
        S = 2.0 ** (int(np.frexp(top)[1]) + 1) if top > 0 else 1.0
        order = np.argsort(groups * S + values)
        g, v = np.take(groups, order), np.take(values, order)
        step = g[1:] - g[:-1]
        if not ((step < 0).any() or ((step == 0) & (v[1:] < v[:-1])).any()):
            return g, v, order
    order = np.argsort(values)
    keys = np.take(groups, order)
    if int(groups.max()) <= np.iinfo(np.int16).max:     # a stable sort of small integers is a radix sort
        keys = keys.astype(np.int16)
    order = np.take(order, np.argsort(keys, kind="stable"))
    return np.take(groups, order), np.take(values, order), order


def grouped_trimmed_histograms(groups: np.ndarray, values: np.ndarray, n_groups: int, bins: int,
                               trim: float, counts: np.ndarray | None = None) -> np.ndarray:
    """:func:`trimmed_histogram` of the ``values`` of each group at once: ``(n_groups, bins)``.

    ``groups (m,)`` are ids in ``0 .. n_groups-1``; a group without values gets zeros. ``counts (m,)``
    (positive integers, default 1) make value ``i`` stand for that many equal values: the result is that
    of the repeated values, trimmed by rank.
    """
    out = np.zeros((n_groups, bins))
    if values.size == 0:
        return out
    g, v, order = _by_group_and_value(groups, values)
    w = np.ones(v.size, np.int64) if counts is None else np.take(np.asarray(counts, np.int64), order)
    total = np.bincount(g, weights=w, minlength=n_groups).astype(np.int64)        # N per group
    starts = np.concatenate([[0], np.cumsum(total)[:-1]])
    high = np.cumsum(w) - np.take(starts, g)           # value i covers the ranks [high − w, high) of its group
    low = high - w
    cut = np.floor(trim * total).astype(np.int64)
    cut = np.where(total - 2 * cut > 0, cut, 0)
    cg, ng = np.take(cut, g), np.take(total - cut, g)
    kept = np.minimum(high, ng) - np.maximum(low, cg)   # how many of its copies are kept
    keep = np.flatnonzero(kept > 0)
    gk = np.take(g, keep)
    last = keep[np.append(gk[1:] != gk[:-1], True)]     # the largest kept value of each group
    top = np.zeros(n_groups)
    top[np.take(g, last)] = np.take(v, last)
    vk, tk = np.take(v, keep), np.take(top, gk)
    with np.errstate(invalid="ignore", divide="ignore"):
        idx = np.where(tk > 0, np.minimum((vk / tk * bins).astype(np.int64), bins - 1), 0)
    out = np.bincount(gk * bins + idx, weights=np.take(kept, keep),
                      minlength=n_groups * bins).reshape(n_groups, bins)
    n_kept = total - 2 * cut
    out[n_kept > 0] /= n_kept[n_kept > 0, None]
    return out


def edge_multiplicity(faces: np.ndarray) -> np.ndarray:
    """``(f, 3)`` int64: for edge ``k`` of each face (corner ``k`` to ``k + 1``), the number of faces that
    share the edge where this face is the first of them (lowest index), else 0. Weighting each edge's
    level point by it counts the point once per face, as a closed contour's face segments do."""
    a = faces
    b = faces[:, [1, 2, 0]]
    key = (np.minimum(a, b).astype(np.int64) * (int(faces.max(initial=0)) + 1) + np.maximum(a, b)).reshape(-1)
    _, first, inverse, count = np.unique(key, return_index=True, return_inverse=True, return_counts=True)
    out = np.zeros(key.size, np.int64)
    out[first] = count
    return out.reshape(faces.shape)


def _face_codes(faces: np.ndarray, distances: np.ndarray, step: np.ndarray, L: int) -> list[np.ndarray]:
    """The ``(B, f)`` codes ``min(⌊D / step⌋, L + 1)`` of each face's corners ``0, 1, 2`` (small integers; a
    region with ``step ≤ 0`` gets ``L + 1`` everywhere). ``⌊· / step⌋`` is monotone, so ``D < step · j`` is
    ``code < j`` for every level ``j = 1..L``: it is taken per vertex once and the faces compare integers."""
    kind = np.int8 if L + 1 <= np.iinfo(np.int8).max else np.int16
    with np.errstate(invalid="ignore", divide="ignore"):
        q = distances / step[:, None]
    q[~(step > 0)] = L + 1
    np.floor(q, out=q)
    np.minimum(q, L + 1, out=q)
    codes = q.astype(kind)
    return [np.take(codes, faces[:, k], axis=1) for k in range(3)]


def _counts(a: np.ndarray, b: np.ndarray, c: np.ndarray, L: int) -> tuple[np.ndarray, np.ndarray]:
    """``(first, count)``, both ``(B, f)`` from the corner codes of :func:`_face_codes`: per region and face,
    the code of its smallest corner value ``lo`` and the number of levels ``step · j`` (``j = 1..L``) with
    ``lo < step · j ≤ hi`` (``hi`` its largest); a region with ``step ≤ 0`` crosses nothing."""
    lo = np.minimum(np.minimum(a, b), c)
    hi = np.maximum(np.maximum(a, b), c)
    np.minimum(hi, L, out=hi)
    hi -= lo
    np.maximum(hi, 0, out=hi)
    return lo, hi


#: ``_ROTATIONS[o]``: a face's corners starting at corner ``o`` (the odd corner of a crossing, below).
_ROTATIONS = np.array([[0, 1, 2], [1, 2, 0], [2, 0, 1]], dtype=np.int64)


def band_contour_statistics(corners: np.ndarray, faces: np.ndarray, distances: np.ndarray, scopes: np.ndarray,
                            n_levels: int, bins: int, trim: float,
                            edge_weights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """For ``B`` regions at once: the perimeters ``(B, L)`` and the trimmed distance distributions
    ``(B, L, bins)`` of the contours at levels ``scope · j / L``, ``j = 1..L``.

    ``corners (f, 3, 3)`` the faces' corner positions, ``faces (f, 3)``, ``distances (B, n)`` the field
    from each region's centre, ``scopes (B,)``. A face crosses level ``c`` when ``lo < c ≤ hi`` (its
    smallest and largest corner values); the contour's points are its segments' end points, their
    distances taken to the contour's barycentre (all components of a level together). ``edge_weights``:
    :func:`edge_multiplicity` of ``faces`` (or of the whole mesh, restricted to ``faces``: the same where
    ``faces`` holds every face around a region's vertices), computed when not given.

    Each (region, face, level) crossing is handled once, from its face's **odd corner** ``o``: the one
    corner on its side of the level (below it while the other two are not, or the reverse), found from
    the integer codes of :func:`_face_codes` (no sorting of corners, no search for the crossed edges). The
    segment joins the level's points on the two edges at ``o``, ``P_o + t_k (P_k − P_o)`` with
    ``t_k = (c − D_o) / (D_k − D_o)``, ``k = o+1, o+2`` (the interpolation of :func:`edge_segments` up to
    round-off). The barycentre takes both ends of every segment (each point once per face); the
    distribution takes each point once, at the first face of its edge, weighted by ``edge_weights`` (the
    same repeated values, half as many to sort). Coordinates are processed one axis at a time (long,
    contiguous passes).
    """
    B, L = distances.shape[0], int(n_levels)
    nf = faces.shape[0]
    G = B * L
    if B == 0 or nf == 0:
        return np.zeros((B, L)), np.zeros((B, L, bins))
    u = distances.shape[1]
    step = scopes / L
    codes = _face_codes(faces, distances, step, L)
    first, count = _counts(*codes, L)
    flat = np.flatnonzero(count != 0)                   # (region, face) pairs; a bool array's is the fast one
    bi = flat // nf
    fi = flat - bi * nf
    reps = np.take(count.reshape(-1), flat)
    level = np.take(first.reshape(-1), flat).astype(np.int64) + 1               # the lowest level crossed, 1..L
    if reps.size and int(reps.max()) > 1:                                       # faces crossing several levels
        reps = reps.astype(np.int64)
        owner = np.repeat(np.arange(flat.size), reps)
        level = np.take(level, owner) + np.arange(owner.size) - np.repeat(np.cumsum(reps) - reps, reps)
        bi, fi, flat = np.take(bi, owner), np.take(fi, owner), np.take(flat, owner)
    # the odd corner: with s corners below the level (1 or 2), the corner whose side differs from s − 1
    below = [np.take(code.reshape(-1), flat) < level for code in codes]
    pair = (below[0].view(np.int8) + below[1] + below[2]) == 2
    odd = (below[1] != pair).view(np.int8) + 2 * (below[2] != pair).view(np.int8)
    base = fi * 3
    at = [base + np.take(_ROTATIONS[:, j], odd) for j in range(3)]             # face-flat corners o, o+1, o+2
    shift = bi * u
    vertex_values = distances.reshape(-1)
    values = [np.take(vertex_values, np.take(faces.reshape(-1), a) + shift) for a in at]
    c = level * np.take(step, bi)
    t1 = (c - values[0]) / (values[1] - values[0])
    t2 = (c - values[0]) / (values[2] - values[0])
    group = bi * L + (level - 1)
    xyz = corners.reshape(-1, 3)
    chord_sq = np.zeros(t1.size)
    ends = []                                                                   # per axis: the two level points
    for k in range(3):
        x = xyz[:, k]
        x0 = np.take(x, at[0])
        p1 = np.take(x, at[1])
        p1 -= x0
        p1 *= t1
        p1 += x0
        p2 = np.take(x, at[2])
        p2 -= x0
        p2 *= t2
        p2 += x0
        d = p1 - p2
        d *= d
        chord_sq += d
        ends.append((p1, p2))
    perimeters = np.bincount(group, weights=np.sqrt(chord_sq), minlength=G).reshape(B, L)
    # the barycentre of a contour's points, each once per face (both ends of every segment); a point on an
    # edge shared by faces is the same in each of them up to round-off
    n_points = 2 * np.maximum(np.bincount(group, minlength=G), 1)
    r1, r2 = np.zeros(t1.size), np.zeros(t1.size)
    for p1, p2 in ends:
        at_group = np.take(np.bincount(group, weights=p1 + p2, minlength=G) / n_points, group)
        p1 -= at_group
        p2 -= at_group
        p1 *= p1
        p2 *= p2
        r1 += p1
        r2 += p2
    # the distribution: each point once, weighted by the faces sharing its edge (half as many values to sort)
    multiplicity = (edge_multiplicity(faces) if edge_weights is None else edge_weights).reshape(-1)
    w1, w2 = np.take(multiplicity, at[0]), np.take(multiplicity, at[2])         # edges o and o − 1
    one, two = np.flatnonzero(w1 > 0), np.flatnonzero(w2 > 0)
    radii = np.sqrt(np.concatenate([np.take(r1, one), np.take(r2, two)]))
    spreads = grouped_trimmed_histograms(np.concatenate([np.take(group, one), np.take(group, two)]), radii, G, bins,
                                         trim, np.concatenate([np.take(w1, one), np.take(w2, two)]))
    return perimeters, spreads.reshape(B, L, bins)


def band_sums(distances: np.ndarray, scopes: np.ndarray, n_bands: int, weights: np.ndarray) -> np.ndarray:
    """``(B, R, L)``: for each region, ``Σ_{i ∈ b_j} weights[r, i]`` over the bands
    ``b_j = {i : scope (j−1)/L < D(i) ≤ scope j/L}`` (the centre, at 0, in ``b_1``)."""
    B, L = distances.shape[0], int(n_bands)
    u = distances.shape[1]
    step = scopes / L
    where = np.flatnonzero(distances <= scopes[:, None])
    bi, vi = np.divmod(where, u)
    sb = np.take(step, bi)
    with np.errstate(invalid="ignore", divide="ignore"):
        band = np.where(sb > 0, np.ceil(np.take(distances.reshape(-1), where) / sb) - 1, 0)
    group = bi * L + np.clip(band, 0, L - 1).astype(np.int64)
    R = weights.shape[0]
    if R == 1:
        sums = np.bincount(group, weights=np.take(weights[0], vi), minlength=B * L)[:, None]
    else:       # one sparse (B·L, u) membership product for every row of weights: R passes of bincount cost R gathers
        member = sp.csr_matrix((np.ones(group.size), (group, vi)), shape=(B * L, u))
        sums = member @ np.ascontiguousarray(weights.T)                                          # (B·L, R)
    return np.asarray(sums).reshape(B, L, R).transpose(0, 2, 1)
