"""Localizing detections on the query point: each detection's centre moves to the vertex near it whose
point signature is nearest the query point's.

A region descriptor changes slowly as its centre slides (the region of a 0.2 fraction of the largest
biharmonic distance shares most of its vertices with the region one ring over), so the minimum of its
score is flat and noise decides where in the basin a detection ends: on the camel-gallop poses 12 of the
41 best detections lay 5–10 % of √area from the counterpart of the query point. The signature of the
centre vertex alone is sharper there. After the descent of :mod:`specframe_features.refine`, every
detection's centre moves to the vertex within ``radius · √area`` (geodesic, on the mesh as given) whose
signature is nearest (Euclidean) to the query point's, and its region (vertex set) is recomputed there.
The detection keeps the score of its descent's best region: localization corrects the position within
the basin the region descriptor found, and the basin's evidence is its best region (re-scoring the regions
at the moved centres let a neighbouring basin — on the camel, often the other foot — overtake the right
one). ``detect`` then runs the overlap test again.

The signature (:class:`PointSignature`): the heat kernel signature (Sun, Ovsjanikov & Guibas 2009) of the
unit-box shape, normalized by the heat trace (``A · HKS(x, t) / Z(t)``: dimensionless, area-weighted mean
1 at every time), in logarithm, at ``n_times`` times log-spaced over the query shape's
``[4 ln 10 / λ_m, 4 ln 10 / λ_1]`` (``m = n_eigenvectors``). Times have units of area, so on another shape
they are scaled by its area over the query's: the same surface, moved, scaled or bent isometrically,
gives the same signature.
"""

from __future__ import annotations

import math

import numpy as np

from specframe.errors import ParameterError

from .field import BiharmonicField

#: ``radius`` of detect's localization, in units of √area (0: off).
DEFAULT_RADIUS = 0.1
DEFAULT_TIMES = 16


def check_radius(radius) -> float:
    if isinstance(radius, bool) or not isinstance(radius, (int, float, np.integer, np.floating)) \
            or not 0.0 <= float(radius) <= 1.0:
        raise ParameterError(f"--localize must be a radius in units of √area in [0, 1] (0: off), got {radius!r}")
    return float(radius)


class PointSignature:
    """The log heat-trace-normalized HKS of the module doc; ``value (T,)`` that of ``point`` on ``shape``."""

    def __init__(self, shape, point: int, *, n_times: int = DEFAULT_TIMES, n_eigenvectors: int = 300):
        from specframe_signals import spectral_data

        self.n_eigenvectors = int(n_eigenvectors)
        unit = BiharmonicField.of(shape, self.n_eigenvectors).shape
        data = spectral_data(unit, self.n_eigenvectors, "cotangent", True, who="the point signature")
        low, high = data.hks_time_range()
        self.times_per_area = np.geomspace(low, high, int(n_times)) / unit.mesh.area
        self.value = self.of(shape)[int(point)]

    def of(self, shape) -> np.ndarray:
        """``(n, T)``: the signature of every vertex of ``shape``."""
        from specframe.plugin.registry import create

        unit = BiharmonicField.of(shape, self.n_eigenvectors).shape
        hks = create("signal", "hks", times=self.times_per_area * unit.mesh.area, normalize="heat_trace",
                     n_eigenvectors=self.n_eigenvectors)
        return np.log(np.maximum(np.asarray(hks.compute(unit), dtype=np.float64), np.finfo(float).tiny))


def localize_mesh(shape, descriptor, found: list, anchor: PointSignature, radius: float) -> list:
    """``found`` (:class:`~specframe_features.refine.Found` on ``shape``) with each centre moved as the
    module doc says (``descriptor``: the region descriptor, whose field and fraction give the regions)."""
    from .geodesics import Geodesics
    from .refine import Found
    from .regions import regions

    if radius <= 0 or not found:
        return found
    signature = np.linalg.norm(anchor.of(shape) - anchor.value[None, :], axis=1)
    geodesics = Geodesics(shape.mesh)
    reach = radius * math.sqrt(shape.mesh.area)
    targets = []
    for f in found:
        near = np.flatnonzero(geodesics.from_sources([f.centre]) <= reach)
        targets.append(int(near[np.argmin(signature[near])]) if near.size else f.centre)
    moved = [i for i, (f, t) in enumerate(zip(found, targets)) if t != f.centre]
    if not moved:
        return found
    centres = np.array([targets[i] for i in moved], dtype=np.int64)
    out = list(found)
    for i, region in zip(moved, regions(descriptor.field(shape), centres, descriptor.radius)):
        out[i] = Found(found[i].mesh, targets[i], found[i].score, np.packbits(region.distances <= region.scope))
    return out
