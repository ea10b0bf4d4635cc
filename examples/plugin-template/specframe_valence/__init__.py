"""The vertex valence signal: how many edges meet at each vertex.

A real, simple method the built-ins do not ship, and a template for third-party plugins. On a
regular triangulation of a closed surface the valence is 6 almost everywhere; the irregular
vertices (valence ≠ 6) carry the curvature of the triangulation (Σ (6 − valence) = 6χ on a closed
triangle mesh), which makes the signal useful to inspect remeshing quality.
"""

from __future__ import annotations

import numpy as np

from specframe.errors import ParameterError
from specframe.interfaces import Signal

__version__ = "0.1.0"


class Valence(Signal):
    """Vertex valence (number of incident edges), ``(n,)`` float64.

    Parameters
    ----------
    deficit : bool
        Return ``6 − valence`` (the combinatorial curvature) instead of the valence.
    scale : float
        Multiply the result by this positive factor.
    """

    name = "valence"
    summary = "vertex valence (number of incident edges), or its deficit from 6"
    tags = {"isometry_invariant": True}

    def __init__(self, deficit: bool = False, scale: float = 1.0):
        if not isinstance(deficit, bool):
            raise ParameterError(f"deficit must be True or False, got {deficit!r}")
        if not (isinstance(scale, (int, float)) and np.isfinite(scale) and scale > 0):
            raise ParameterError(f"scale must be a positive number, got {scale!r}")
        self.deficit = deficit
        self.scale = scale

    def compute(self, shape) -> np.ndarray:
        mesh = shape.mesh
        valence = np.bincount(mesh.edges.reshape(-1), minlength=mesh.n_vertices).astype(np.float64)
        out = 6.0 - valence if self.deficit else valence
        return self.scale * out
