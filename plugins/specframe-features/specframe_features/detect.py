"""Feature detection (section 5.5, Algorithm 3): rank the candidate regions of one shape or a collection
by their descriptor distance to a query region.

1. The query: a point and a scope (:class:`~specframe_features.regions.Scope`) on the query shape give
   the fraction ``r = S_s / max D(s, ·)``; the descriptor is configured with ``radius = r`` (and, for
   descriptors with bands, ``n_bands = round(S_s / 0.025)``).
2. Every mesh of the collection: candidate centres (:func:`~specframe_features.sampling.candidate_centres`),
   one descriptor row per candidate region (the region of fraction ``r`` of the candidate's own largest
   distance), and the region's vertex set (kept as a bit set: ``n/8`` bytes per candidate). Meshes run on
   local processes (``jobs``); a mesh that fails (unreadable, broken, too small) is reported and skipped,
   the rest are still searched (when every mesh fails, :class:`~specframe.errors.SpecframeError` lists why).
3. Scores: ``descriptor.distance(query_row, all rows)`` (lower is more similar; the automatic weights of
   ``sgw_region`` see the query and every candidate). Candidates are taken in score order; one whose
   region shares more than ``overlap`` (default 50%) of its vertices with a higher-ranked detection on
   the same mesh is rejected; the first ``top`` kept are the detections.
4. Refinement (``refine`` steps, default 3; 0 keeps the candidates): the first ``2·top`` kept candidates
   descend to the best-scoring vertex of their neighbourhood (:mod:`~specframe_features.refine`), so a
   detection's centre is not bound to the sampling.
5. Localization (``localize``, default 0.1; 0: off): each refined centre moves to the vertex within
   ``localize · √area`` whose heat kernel signature is nearest the query point's
   (:mod:`~specframe_features.localize`); then step 3 again on the detections.

Vertex ids are those of each mesh as read (0-based, in the file's order).
"""

from __future__ import annotations

import inspect
import os
import time
from dataclasses import dataclass, field as dataclass_field

import numpy as np

from specframe.errors import ParameterError, SpecframeError

from .field import BiharmonicField
from .localize import DEFAULT_RADIUS, PointSignature, check_radius
from .refine import DEFAULT_STEPS, Found, check_steps, refine as refine_found
from .regions import Region, RegionDescriptor, Scope, band_count, region_of, regions
from .sampling import DEFAULT_SAMPLING, candidate_centres, check_sampling

DEFAULT_DESCRIPTOR = "sgw_region"
DEFAULT_TOP = 10
DEFAULT_OVERLAP = 0.5


@dataclass(frozen=True)
class Query:
    """The query region: ``mesh`` (as given), ``point``, the user's ``scope``, and what it resolves to on
    the unit-box shape: ``level`` (``S_s``), ``max_distance``, ``fraction`` (``S_s / max D``), ``n_bands``
    and the region itself."""

    mesh: str
    point: int
    scope: Scope
    level: float
    max_distance: float
    fraction: float
    n_bands: int
    region: Region

    def to_dict(self) -> dict:
        return {"mesh": self.mesh, "point": self.point,
                "scope": {**self.scope.to_dict(), "level": self.level, "fraction": self.fraction,
                          "max_distance": self.max_distance, "n_bands": self.n_bands}}


@dataclass(frozen=True)
class Detection:
    """One detected region: its ``rank`` (1 = most similar), ``mesh`` (as given), ``centre`` (vertex id),
    ``score`` (descriptor distance to the query, lower = more similar) and ``vertices`` (sorted ids)."""

    rank: int
    mesh: str
    centre: int
    score: float
    vertices: np.ndarray

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.size)

    def to_dict(self) -> dict:
        return {"rank": self.rank, "mesh": self.mesh, "centre": self.centre, "score": self.score,
                "n_vertices": self.n_vertices}


@dataclass
class DetectionResult:
    """The query, the detections (best first), the meshes that failed (``(mesh, message)``), the number
    of candidates searched and the wall time in seconds, by stage."""

    query: Query
    detections: list[Detection]
    failures: list[tuple[str, str]] = dataclass_field(default_factory=list)
    n_candidates: int = 0
    seconds: float = 0.0
    timings: dict[str, float] = dataclass_field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"query": self.query.to_dict(), "detections": [d.to_dict() for d in self.detections],
                "failures": [{"mesh": m, "error": e} for m, e in self.failures],
                "n_candidates": self.n_candidates, "seconds": self.seconds, "timings": self.timings}


def make_descriptor(name, params: dict | None, *, fraction: float, n_bands: int, signal=None):
    """The descriptor ``name`` with ``params``, its ``radius`` set to the query's fraction and, where it
    has them, ``n_bands`` and ``signal`` (``signal`` refused for a descriptor that takes none)."""
    from specframe.plugin.registry import get

    cls = get("descriptor", name) if isinstance(name, str) else type(name)
    accepted = set(inspect.signature(cls.__init__).parameters)
    given = dict(params or {})
    if signal is not None:
        if "signal" not in accepted:
            raise ParameterError(f"--signal applies to descriptors that describe a signal (sgw_region); "
                                 f"{cls.name!r} takes none: leave --signal out")
        given["signal"] = signal
    if "radius" in accepted:
        given["radius"] = fraction
    if "n_bands" in accepted and "n_bands" not in (params or {}):
        given["n_bands"] = n_bands
    return cls(**given)


def make_query(shape, mesh_name: str, point, scope: Scope, *, n_eigenvectors: int = 300) -> Query:
    """The :class:`Query` of ``point`` and ``scope`` on ``shape``."""
    field = BiharmonicField.of(shape, n_eigenvectors)
    region = region_of(field, point, scope)
    return Query(mesh_name, region.centre, scope, region.scope, region.max_distance, region.fraction,
                 band_count(region.scope), region)


def mesh_name(item, index: int) -> str:
    """How a collection item is named in results: the path as given, or a Mesh's source."""
    from specframe.mesh import Mesh

    if isinstance(item, Mesh):
        return item.source or f"mesh {index}"
    return os.fspath(item)


def load_shape(item):
    """The Shape of a collection item (a path, a ``gen:`` spec or a Mesh)."""
    from specframe.mesh import Mesh
    from specframe.plugin.hooks import load_mesh
    from specframe.spectral.shape import Shape

    return Shape(item if isinstance(item, Mesh) else load_mesh(item))


def _search_mesh(item, descriptor, sampling: float, reuse: bool = True) -> dict:
    """Candidates of one mesh (a path, a ``gen:`` spec or a Mesh): ``centres (p,)``, ``rows (p, d)``,
    ``masks (p, ⌈n/8⌉) uint8``, or ``error``. ``reuse``: rows kept in the cache by an earlier query with
    the same descriptor settings are read back (see ``RegionDescriptor.describe_with_masks``)."""
    try:
        shape = load_shape(item)
        field = descriptor.field(shape) if hasattr(descriptor, "field") else BiharmonicField.of(shape)
        centres = candidate_centres(field, sampling)
        if isinstance(descriptor, RegionDescriptor):          # one pass over the distances for both
            rows, masks = descriptor.describe_with_masks(shape, centres, reuse=reuse)
        else:                                                 # a third party's descriptor: the framework's regions
            rows = descriptor.describe(shape, centres)
            fraction = float(getattr(descriptor, "radius", DEFAULT_FRACTION))
            masks = np.stack([np.packbits(r.distances <= r.scope) for r in regions(field, centres, fraction)])
        rows = np.asarray(rows, dtype=np.float64)
    except (SpecframeError, OSError, ValueError) as exc:
        return {"error": str(exc) or type(exc).__name__}
    return {"centres": centres, "rows": rows, "masks": masks}


#: The region fraction used for the vertex sets of a descriptor without a ``radius`` parameter.
DEFAULT_FRACTION = 0.25


def _overlaps(mask: np.ndarray, kept: list[np.ndarray], limit: float) -> bool:
    size = int(np.unpackbits(mask).sum())
    if size == 0:
        return False
    return any(int(np.unpackbits(mask & other).sum()) > limit * size for other in kept)


def _select(items, *, top: int, overlap: float) -> list[int]:
    """Positions of ``items`` (``(mesh, centre, mask)`` in score order) kept by step 3 of the module doc:
    a region sharing more than ``overlap`` of its vertices with a kept one on its mesh, or the same centre
    again, is rejected; at most ``top``."""
    kept: list[int] = []
    by_mesh: dict[int, list[np.ndarray]] = {}
    taken: set[tuple[int, int]] = set()
    for pos, (m, centre, mask) in enumerate(items):
        if (m, centre) in taken or _overlaps(mask, by_mesh.get(m, []), overlap):
            continue
        kept.append(pos)
        taken.add((m, centre))
        by_mesh.setdefault(m, []).append(mask)
        if len(kept) >= top:
            break
    return kept


def rank(scores: np.ndarray, mesh_of: np.ndarray, masks: list[np.ndarray], *, top: int,
         overlap: float = DEFAULT_OVERLAP) -> list[int]:
    """Indices of the kept candidates, best first (see the module doc, step 3)."""
    order = np.argsort(scores, kind="stable")
    items = ((int(mesh_of[i]), int(i), masks[int(mesh_of[i])][i - _offset(mesh_of, int(mesh_of[i]))])
             for i in order)
    return [int(order[p]) for p in _select(items, top=top, overlap=overlap)]


def _offset(mesh_of: np.ndarray, m: int) -> int:
    return int(np.searchsorted(mesh_of, m))


def refined_ranking(scores: np.ndarray, mesh_of: np.ndarray, centres: np.ndarray, masks: list[np.ndarray],
                    descriptor, query_row: np.ndarray, rows: np.ndarray, load, *, top: int,
                    overlap: float = DEFAULT_OVERLAP, steps: int = DEFAULT_STEPS, anchor=None,
                    localize: float = 0.0) -> list[Found]:
    """The detections (best first, at most ``top``) of steps 3–5 of the module doc; ``Found.mesh`` is the
    index into ``masks`` (``load(index) -> Shape`` for refinement); ``anchor`` the query point's
    :class:`~specframe_features.localize.PointSignature` (localization within ``localize · √area``)."""
    moves = steps or (anchor is not None and localize > 0)
    kept = rank(scores, mesh_of, masks, top=2 * top if moves else top, overlap=overlap)
    found = [Found(int(mesh_of[i]), int(centres[i]), float(scores[i]),
                   masks[int(mesh_of[i])][i - _offset(mesh_of, int(mesh_of[i]))]) for i in kept]
    if not moves or not found:
        return found[:top]
    if not isinstance(descriptor, RegionDescriptor):         # a third party's descriptor: no regions to refine
        return found[:top]
    found = refine_found(found, descriptor, descriptor.scorer(query_row, rows), load, steps=steps,
                         anchor=anchor if localize > 0 else None, radius=localize)
    found.sort(key=lambda f: f.score)
    return [found[p] for p in _select(((f.mesh, f.centre, f.mask) for f in found), top=top, overlap=overlap)]


def check_top(top) -> int:
    if isinstance(top, bool) or not isinstance(top, (int, np.integer)) or top < 1:
        raise ParameterError(f"--top must be a positive number of detections, got {top!r}")
    return int(top)


def detect(query_shape, query_name: str, point, scope: Scope, collection: list[str], *,
           descriptor=DEFAULT_DESCRIPTOR, descriptor_params: dict | None = None, signal=None,
           sampling: float = DEFAULT_SAMPLING, top: int = DEFAULT_TOP, overlap: float = DEFAULT_OVERLAP,
           jobs: int = 1, progress: bool = False, refine: int = DEFAULT_STEPS,
           localize: float = DEFAULT_RADIUS) -> DetectionResult:
    """Detect the regions of ``collection`` (mesh paths, ``gen:`` specs or Mesh objects) most similar to
    the query region (``point``, ``scope``) on ``query_shape``; see the module doc."""
    from specframe._util.pool import map_local
    from specframe._util.threads import limited_blas

    if not collection:
        raise ParameterError("the collection is empty: give the meshes to search with --in MESH [MESH ...]")
    rate = check_sampling(sampling)
    top = check_top(top)
    steps = check_steps(refine)
    radius = check_radius(localize)
    start = time.perf_counter()
    # the query's eigenbasis and row under the BLAS policy the collection's meshes run under (map_local):
    # on busy shared cores extra BLAS threads made the query's eigenbasis several times slower, erratically
    with limited_blas():
        query = make_query(query_shape, query_name, point, scope)
        desc = make_descriptor(descriptor, descriptor_params, fraction=query.fraction, n_bands=query.n_bands,
                               signal=signal)
        query_row = np.asarray(desc.describe_regions(query_shape, [query.region])
                               if hasattr(desc, "describe_regions")
                               else desc.describe(query_shape, np.array([query.point])), dtype=np.float64)
        anchor = (PointSignature(query_shape, query.point, n_eigenvectors=getattr(desc, "n_eigenvectors", 300))
                  if radius > 0 and isinstance(desc, RegionDescriptor) else None)
    t_query = time.perf_counter() - start
    items = [item if not isinstance(item, (str, os.PathLike)) else os.fspath(item) for item in collection]
    found = map_local(_search_mesh, [(item, desc, rate) for item in items], jobs=jobs,
                      progress=progress, desc="meshes", unit="mesh")
    t_search = time.perf_counter() - start - t_query
    names = [mesh_name(item, i) for i, item in enumerate(items)]
    failures = [(name, r["error"]) for name, r in zip(names, found) if "error" in r]
    good = [(name, r, item) for name, r, item in zip(names, found, items) if "error" not in r and len(r["centres"])]
    if not good and failures:
        raise SpecframeError("no mesh of the collection could be searched: "
                             + "; ".join(f"{m}: {e}" for m, e in failures))
    result = DetectionResult(query, [], failures)
    if good:
        rows = np.vstack([r["rows"] for _, r, _ in good])
        mesh_of = np.concatenate([np.full(len(r["centres"]), i) for i, (_, r, _) in enumerate(good)])
        scores = np.asarray(desc.distance(query_row, rows), dtype=np.float64)[0]
        centres = np.concatenate([r["centres"] for _, r, _ in good])
        with limited_blas():
            kept = refined_ranking(scores, mesh_of, centres, [r["masks"] for _, r, _ in good], desc, query_row,
                                   rows, lambda m: load_shape(good[m][2]), top=top, overlap=overlap, steps=steps,
                                   anchor=anchor, localize=radius)
        for place, f in enumerate(kept, 1):
            verts = np.flatnonzero(np.unpackbits(f.mask))
            result.detections.append(Detection(place, good[f.mesh][0], f.centre, f.score, verts))
        result.n_candidates = int(rows.shape[0])
    result.seconds = time.perf_counter() - start
    result.timings = {"query": t_query, "search": t_search, "rank": result.seconds - t_query - t_search}
    return result
