"""One pair of shapes matched and measured: what ``specframe match`` and the ``correspondence`` task run."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from specframe.errors import ParameterError

from .evaluation import FLIP_BELOW

#: The default pipeline of ``specframe match``: the best measured one (docs/benchmarks.md#matching), functional
#: maps + ZoomOut guided by the hkt feature pairs, zoomed out to all 200 eigenfunctions hkt computes anyway
#: (``DEFAULT_PARAMS``: 30 → 200 by steps of 5, which keeps a 15k-vertex pair within its time target; plain
#: ``zoomout`` stops at 100), with the flip guard (``unflip``: a map that reverses the orientation is redone
#: without the guide and with the orientation term, and the better-oriented map kept).
DEFAULT_METHOD = "zoomout"
DEFAULT_PARAMS = {"guide": "hkt", "n_eigenvectors": 200, "iterations": 34, "step": 5, "unflip": True}


def pipeline(method: str | None, params: dict | None) -> tuple[str, dict]:
    """``(matcher name, parameters)``: ``method=None`` is the default pipeline (its parameters under
    ``params``); a named matcher gets ``params`` alone (``"zoomout"`` alone is plain ZoomOut, the peer)."""
    if method is None:
        return DEFAULT_METHOD, {**DEFAULT_PARAMS, **dict(params or {})}
    return method, dict(params or {})


@dataclass
class MatchResult:
    """A matcher's :class:`~specframe.plugin.interfaces.Correspondence`, the dense map written to files
    (``-1`` where the matcher maps nothing), the seconds, and quality figures (orientation always;
    geodesic errors with a truth map)."""

    method: str
    correspondence: object
    dense: np.ndarray
    seconds: float
    orientation: float
    quality: object | None = None
    info: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        out = {"method": self.method, "params": {k: v for k, v in self.info.get("params", {}).items()
                                                  if isinstance(v, (str, int, float, bool, type(None)))},
               "n_pairs": self.correspondence.n_pairs,
               "n_mapped": int((self.dense >= 0).sum()), "n_vertices": int(self.dense.size),
               "dense": self.correspondence.dense is not None, "seconds": self.seconds,
               "orientation": self.orientation, "symmetry_flip": bool(self.orientation < FLIP_BELOW)}
        if self.quality is not None:
            out.update(self.quality.to_dict())
        return out


def check_compatible(shape_a, shape_b) -> None:
    """Refuse two meshes whose numbers of components differ: an intrinsic map cannot pair them up."""
    ca, cb = shape_a.mesh.n_components, shape_b.mesh.n_components
    if ca != cb:
        raise ParameterError(f"the meshes have {ca} and {cb} connected components: a map between them cannot be "
                             "intrinsic; match one component against one (or merge duplicated vertices first with "
                             "--merge-vertices)")


def run_match(shape_a, shape_b, method: str | None = None, params: dict | None = None, *,
              landmarks: np.ndarray | None = None, truth: np.ndarray | None = None) -> MatchResult:
    """Match ``shape_a`` to ``shape_b`` with the registered matcher ``method`` (``params``, plus
    ``landmarks`` where the matcher takes them; ``None``: the default pipeline) and measure the result."""
    from specframe.plugin.registry import get

    from .evaluation import map_quality, orientation

    check_compatible(shape_a, shape_b)
    method, params = pipeline(method, params)
    cls = get("matcher", method)
    given = dict(params or {})
    if landmarks is not None:
        if "landmarks" not in cls.param_names():
            raise ParameterError(f"--landmarks: the matcher {method!r} takes no landmarks; use hierarchical or zoomout")
        given["landmarks"] = landmarks
    matcher = cls(**given)
    start = time.perf_counter()
    corr = matcher.match(shape_a, shape_b)
    seconds = time.perf_counter() - start
    if corr.dense is not None:
        dense = np.asarray(corr.dense, dtype=np.int64)
    else:
        dense = np.full(shape_a.n_vertices, -1, dtype=np.int64)
        dense[np.asarray(corr.source, dtype=np.int64)] = np.asarray(corr.target, dtype=np.int64)
    result = MatchResult(method, corr, dense, seconds, orientation(shape_a.mesh, shape_b.mesh, dense),
                         info={"params": {k: v for k, v in given.items() if k != "landmarks"}})
    if truth is not None:
        result.quality = map_quality(shape_b.mesh, dense, truth)
    return result
