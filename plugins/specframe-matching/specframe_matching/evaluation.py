"""The quality of a vertex map against ground truth: geodesic errors over √area (Kim et al. 2011).

For every vertex ``i`` of A with a true image ``truth[i]`` on B, the error is the geodesic distance on B
between the map's image ``dense[i]`` and ``truth[i]``, divided by ``√area(B)``. Geodesics are
potpourri3d's heat method on an intrinsic Delaunay triangulation, one solve per distinct true image
(``sample`` of the vertices when that is too many: the errors of a random subset, seeded). The curve is
the fraction of vertices with error ``≤ r`` for ``r`` in ``[0, 0.25]``.

**Orientation** (the intrinsic-symmetry test): a correct map keeps the orientation of the surface, a
left-right symmetric flip reverses it. For each face of A whose three corners are mapped to three
distinct vertices, the image triangle's normal is compared with B's vertex normals there; the
``orientation`` is the area-weighted fraction of faces whose image keeps the orientation (1 for a
faithful map, about 0 for a mirror-flipped one, between for a map that flips some parts).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: A map keeping orientation on less than this area fraction is reported as a (partial) symmetric flip.
FLIP_BELOW = 0.5
#: Error thresholds reported beside the mean (fractions of √area).
THRESHOLDS = (0.05, 0.10)
#: The error curve's abscissae.
CURVE = np.linspace(0.0, 0.25, 26)


@dataclass
class MapQuality:
    """Errors of a map: ``mean`` (over √area), ``within`` (fraction ≤ each of :data:`THRESHOLDS`),
    ``curve`` (fraction ≤ each :data:`CURVE` value), ``n_evaluated`` vertices, ``errors`` themselves."""

    mean: float
    within: dict[float, float]
    curve: np.ndarray
    n_evaluated: int
    errors: np.ndarray

    def to_dict(self) -> dict:
        return {"mean_geodesic_error": self.mean,
                **{f"within_{t:.2f}": v for t, v in self.within.items()},
                "n_evaluated": self.n_evaluated}


def geodesic_errors(mesh_b, dense: np.ndarray, truth: np.ndarray, *, sample: int | None = 2000,
                    seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices (k,), errors (k,))`` over √area(B) for vertices mapped by both (see the module doc)."""
    import potpourri3d as pp3d

    ok = np.flatnonzero((dense >= 0) & (truth >= 0))
    if sample is not None and ok.size > sample:
        ok = np.sort(np.random.default_rng(seed).choice(ok, size=sample, replace=False))
    solver = pp3d.MeshHeatMethodDistanceSolver(np.asarray(mesh_b.vertices), np.asarray(mesh_b.faces), use_robust=True)
    errors = np.empty(ok.size)
    targets = truth[ok]
    for t in np.unique(targets):
        rows = np.flatnonzero(targets == t)
        errors[rows] = np.asarray(solver.compute_distance(int(t)))[dense[ok[rows]]]
    return ok, errors / np.sqrt(mesh_b.area)


def map_quality(mesh_b, dense: np.ndarray, truth: np.ndarray, *, sample: int | None = 2000, seed: int = 0) -> MapQuality:
    """The :class:`MapQuality` of ``dense`` against ``truth`` (both ``(n_A,)``, -1 for none)."""
    _, errors = geodesic_errors(mesh_b, np.asarray(dense), np.asarray(truth), sample=sample, seed=seed)
    if errors.size == 0:
        return MapQuality(float("nan"), {t: float("nan") for t in THRESHOLDS}, np.full(CURVE.size, np.nan), 0, errors)
    return MapQuality(float(errors.mean()), {t: float((errors <= t).mean()) for t in THRESHOLDS},
                      (errors[None, :] <= CURVE[:, None]).mean(axis=1), int(errors.size), errors)


def orientation(mesh_a, mesh_b, dense: np.ndarray) -> float:
    """The area-weighted fraction of A's faces whose image keeps the orientation (module doc); NaN when no
    face maps to a proper triangle."""
    F = np.asarray(mesh_a.faces)
    img = np.asarray(dense)[F]
    ok = (img >= 0).all(axis=1) & (img[:, 0] != img[:, 1]) & (img[:, 1] != img[:, 2]) & (img[:, 0] != img[:, 2])
    if not ok.any():
        return float("nan")
    img = img[ok]
    P = np.asarray(mesh_b.vertices)[img]
    normal = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    reference = np.asarray(mesh_b.vertex_normals)[img].sum(axis=1)
    keeps = np.einsum("ij,ij->i", normal, reference) > 0
    weights = np.asarray(mesh_a.face_areas)[ok]
    return float((weights * keeps).sum() / weights.sum())
