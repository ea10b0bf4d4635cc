"""Neighbour prediction of quantized per-vertex values in vertex order (section RESI of the ``.sfc`` file).

A patch's integer field ``Q (n_p, 3)`` (quantized coordinates, or the quantized residual of a
spectral reconstruction) is coded as ``C = Q − P(Q)``, where the prediction ``P_i`` of vertex ``i``
uses only vertices ``< i`` (the decoder has them already), and only the patch's own faces and
vertices (so patches decode independently):

* **parallelogram** (as Draco's, averaged over every choice, "multi-parallelogram"): for every
  face ``(i, j, k)`` with ``j, k < i`` whose edge ``jk`` has, across it, a face ``(k, j, l)`` with
  ``l < i``, the prediction ``Q_j + Q_k − Q_l``; ``P_i`` is the floor of the mean of these
  (integer arithmetic, identical in encoder and decoder);
* else **delta**: ``P_i = Q_j`` for the largest edge neighbour ``j < i``;
* else the previous vertex ``P_i = Q_{i−1}``, and ``P_0 = 0``.

``PREDICTORS``: ``none`` (``P = 0``) and ``parallelogram`` (the rules above). In traversal order
(the default vertex order of the file) most vertices get a parallelogram; in any order the rules
are the same. Encoding is vectorized (the encoder knows all of ``Q``); decoding is one pass in
vertex order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Predictor codes stored per patch (section MODE).
PREDICTORS = {"none": 0, "parallelogram": 1}


@dataclass(frozen=True)
class PredictionPlan:
    """Who predicts whom in a patch, from its connectivity alone.

    ``ptr (n_p + 1,)`` and ``triples (t, 3)``: vertex ``i``'s parallelograms are
    ``triples[ptr[i]:ptr[i+1]]`` = ``(j, k, l)`` (prediction ``Q_j + Q_k − Q_l``);
    ``parent (n_p,)``: the delta predictor where ``i`` has no parallelogram (−1: none, ``P_i = 0``).
    """

    ptr: np.ndarray
    triples: np.ndarray
    parent: np.ndarray

    @classmethod
    def of(cls, faces: np.ndarray, n: int) -> "PredictionPlan":
        F = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        parent = np.arange(n, dtype=np.int64) - 1
        if F.shape[0] == 0:
            return cls(np.zeros(n + 1, dtype=np.int64), np.zeros((0, 3), dtype=np.int64), parent)
        # half-edge (u, v) of a face -> its opposite corner
        u = np.concatenate([F[:, 0], F[:, 1], F[:, 2]])
        v = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
        w = np.concatenate([F[:, 2], F[:, 0], F[:, 1]])
        keys = u * n + v
        order = np.argsort(keys, kind="stable")
        skeys = keys[order]
        # corner i = w with edge (u, v) = (j, k); the face across has half-edge (v, u)
        i, j, k = w, u, v
        look = v * n + u
        pos = np.searchsorted(skeys, look)
        pos_c = np.minimum(pos, skeys.size - 1)
        found = skeys[pos_c] == look
        l = np.where(found, w[order[pos_c]], -1)
        ok = found & (j < i) & (k < i) & (l < i) & (l >= 0) & (l != i)
        i, trip = i[ok], np.stack([j[ok], k[ok], l[ok]], axis=1)
        srt = np.lexsort((trip[:, 2], trip[:, 1], trip[:, 0], i))
        i, trip = i[srt], trip[srt]
        if i.size:  # drop repeated triples (a non-manifold edge may list one twice)
            keep = np.ones(i.size, dtype=bool)
            keep[1:] = (np.diff(i) != 0) | np.any(np.diff(trip, axis=0) != 0, axis=1)
            i, trip = i[keep], trip[keep]
        ptr = np.zeros(n + 1, dtype=np.int64)
        np.add.at(ptr, i + 1, 1)
        ptr = np.cumsum(ptr)
        # delta: the largest edge neighbour below i
        lo, hi = np.minimum(u, v), np.maximum(u, v)
        best = np.full(n, -1, dtype=np.int64)
        np.maximum.at(best, hi, lo)
        has = best >= 0
        parent[has] = best[has]
        return cls(ptr, trip, parent)

    def predict(self, Q: np.ndarray) -> np.ndarray:
        """The parallelogram prediction ``P (n_p, c)`` of a known field ``Q (n_p, c)`` (int64)."""
        Q = np.asarray(Q, dtype=np.int64)
        n = Q.shape[0]
        P = np.zeros_like(Q)
        has_parent = self.parent >= 0
        P[has_parent] = Q[self.parent[has_parent]]
        counts = np.diff(self.ptr)
        if self.triples.shape[0]:
            t = self.triples
            values = Q[t[:, 0]] + Q[t[:, 1]] - Q[t[:, 2]]
            owner = np.repeat(np.arange(n), counts)
            sums = np.zeros_like(Q)
            np.add.at(sums, owner, values)
            multi = counts > 0
            P[multi] = np.floor_divide(sums[multi], counts[multi, None])
        return P


def encode_field(Q: np.ndarray, plan: PredictionPlan, predictor: int) -> np.ndarray:
    """The symbols ``C = Q − P(Q)`` of a field ``Q (n_p, 3)`` (``predictor`` a :data:`PREDICTORS` code)."""
    Q = np.asarray(Q, dtype=np.int64)
    return Q if predictor == PREDICTORS["none"] else Q - plan.predict(Q)


def decode_field(C: np.ndarray, plan: PredictionPlan, predictor: int) -> np.ndarray:
    """The field ``Q (n_p, 3)`` from its symbols, one vertex at a time in order (the inverse of
    :func:`encode_field`)."""
    C = np.asarray(C, dtype=np.int64)
    if predictor == PREDICTORS["none"] or C.shape[0] == 0:
        return C.copy()
    n = C.shape[0]
    ptr = plan.ptr.tolist()
    trip = plan.triples.tolist()
    parent = plan.parent.tolist()
    c = C.tolist()
    q: list = [None] * n
    for i in range(n):
        a, b = ptr[i], ptr[i + 1]
        ci = c[i]
        if b > a:
            sx = sy = sz = 0
            for t in range(a, b):
                j, k, l = trip[t]
                qj, qk, ql = q[j], q[k], q[l]
                sx += qj[0] + qk[0] - ql[0]
                sy += qj[1] + qk[1] - ql[1]
                sz += qj[2] + qk[2] - ql[2]
            m = b - a
            q[i] = [ci[0] + sx // m, ci[1] + sy // m, ci[2] + sz // m]
        elif parent[i] >= 0:
            p = q[parent[i]]
            q[i] = [ci[0] + p[0], ci[1] + p[1], ci[2] + p[2]]
        else:
            q[i] = list(ci)
    return np.asarray(q, dtype=np.int64).reshape(n, 3)
