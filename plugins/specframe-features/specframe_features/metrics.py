"""Distances between descriptor rows: L1, L2, χ² and a covariance (Mahalanobis) distance.

Every distance takes ``a (p, d)`` and ``b (q, d)`` and returns ``(p, q)``, symmetric, 0 on equal rows.
``chi2`` is ``Σ (a − b)² / (|a| + |b|)`` (terms with both 0 count 0), for non-negative histogram-like rows.
``covariance`` is the Mahalanobis distance under the Ledoit–Wolf shrunk covariance of the rows of ``a``
and ``b`` together (the method's "covariance distance": descriptor dimensions that vary together count
once), so it depends on the set compared, symmetrically.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.distance import cdist

METRICS = ("l1", "l2", "chi2", "covariance")


def chi2_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.empty((a.shape[0], b.shape[0]))
    for i, row in enumerate(a):
        num = np.square(row[None, :] - b)
        den = np.abs(row)[None, :] + np.abs(b)
        with np.errstate(invalid="ignore", divide="ignore"):
            out[i] = np.where(den > 0, num / den, 0.0).sum(axis=1)
    return out


def covariance_precision(rows: np.ndarray) -> np.ndarray | None:
    """``(d, d)``: the pseudo-inverse of the Ledoit–Wolf shrunk covariance of ``rows (p, d)`` (None: p < 2)."""
    from sklearn.covariance import LedoitWolf

    if rows.shape[0] < 2:
        return None
    cov = LedoitWolf().fit(rows).covariance_
    scale = float(np.trace(cov)) / cov.shape[0] or 1.0
    return np.linalg.pinv(cov + 1e-9 * scale * np.eye(cov.shape[0]), hermitian=True)


def mahalanobis(a: np.ndarray, b: np.ndarray, precision: np.ndarray | None) -> np.ndarray:
    """``(p, q)`` Mahalanobis distances under ``precision`` (Euclidean when None)."""
    if precision is None:
        return cdist(a, b)
    return np.nan_to_num(cdist(a, b, "mahalanobis", VI=precision), nan=0.0)


def covariance_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return mahalanobis(a, b, covariance_precision(np.vstack([a, b])))


def distance(metric: str, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(p, q)`` distances between the rows of ``a`` and ``b`` under ``metric`` (one of :data:`METRICS`)."""
    a = np.atleast_2d(np.asarray(a, dtype=np.float64))
    b = np.atleast_2d(np.asarray(b, dtype=np.float64))
    if metric == "l1":
        return cdist(a, b, "cityblock")
    if metric == "l2":
        return cdist(a, b)
    if metric == "chi2":
        return chi2_distance(a, b)
    return covariance_distance(a, b)
