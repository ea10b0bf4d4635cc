"""The study task ``detection`` (``specframe compare``; chapter 5): precision at k against a ground-truth file.

Ground truth is a CSV file with the header ``query,point,mesh,vertex``: each row says that the feature
at vertex ``point`` of the mesh ``query`` is found at vertex ``vertex`` of ``mesh``. Paths are relative to
the CSV file's folder (or absolute, or ``gen:`` specs). A study's meshes are the **query** meshes; for
each, the task runs every query point the file lists for it, searches the collection (every mesh the
file names, plus the ``collection`` parameter's distractors) and scores the detections with
:mod:`specframe_features.evaluation` (a hit: the centre within ``tolerance · √area`` of a target).
Metrics are means over the query points.

Without a ground-truth file (``ground_truth = ""``, the default) the task measures invariance on the
study's own meshes: it queries each mesh at its biharmonic end points (up to ``max_queries``) and
searches the mesh with two transformed copies (a rigid motion and a scaling by 2.5), the targets being
the query vertex on each of the three.

Example study::

    [study]
    name = "detection"
    task = "detection"
    [meshes]
    paths = ["collection/cow.ply"]
    [params]
    ground_truth = "collection/truth.csv"
    radius = 0.2
    [[pipelines]]
    name = "sgw_region"
    params = { descriptor = "sgw_region" }
    [[pipelines]]
    name = "d2"
    params = { descriptor = "d2" }
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from specframe.errors import ParameterError
from specframe.plugin.interfaces import Task, TaskResult
from specframe.plugin.params import check_float, check_int

from .evaluation import DEFAULT_TOLERANCE, Target, hits
from .regions import Scope
from .localize import DEFAULT_RADIUS, check_radius
from .refine import DEFAULT_STEPS, check_steps
from .sampling import DEFAULT_SAMPLING, check_sampling

TRUTH_COLUMNS = ("query", "point", "mesh", "vertex")
DETECTION_METRICS = ("precision_at_k", "precision_at_1", "hits", "n_targets", "n_queries", "n_candidates")


def _resolve(text: str, folder: Path) -> str:
    from specframe.mesh import generators

    if generators.is_spec(text) or os.path.isabs(text):
        return text
    return str(folder / text)


def _same(a: str, b: str | None) -> bool:
    if b is None:
        return False
    return a == b or os.path.realpath(a) == os.path.realpath(b)


def read_ground_truth(path) -> list[tuple[str, int, Target]]:
    """The rows ``(query mesh, point, Target)`` of a ground-truth CSV (see the module doc)."""
    from specframe._util.files import read_csv_table

    folder, table = read_csv_table(path, TRUTH_COLUMNS, what="ground-truth file", error=ParameterError)
    rows = []
    for line, row in table:
        try:
            point, vertex = int(row["point"]), int(row["vertex"])
        except (TypeError, ValueError):
            raise ParameterError(f"{path}, line {line}: point and vertex must be vertex ids (integers), got "
                                 f"{row['point']!r} and {row['vertex']!r}") from None
        rows.append((_resolve(row["query"], folder), point,
                     Target(_resolve(row["mesh"], folder), vertex)))
    return rows


class DetectionTask(Task):
    """Detect a ground-truth file's query features and score them (see the module doc).

    Parameters
    ----------
    ground_truth : str, default ""
        The CSV file (absolute, or relative to the working directory); empty: the transformed copies
        of the module doc.
    descriptor : str, default "sgw_region"
    radius : float in (0, 1), default 0.2
        The query scope as a fraction of the point's largest biharmonic distance.
    sampling : float in (0, 1], default 0.2
    collection : list of str, default []
        More meshes to search (distractors), relative to the ground-truth file's folder.
    tolerance : float, default 0.05
        A hit: the centre within ``tolerance · √area`` of a target.
    top : int or None, default None
        Detections kept per query; ``None``: the number of targets (precision at k = R-precision).
    max_queries : int, default 3
        Query points per mesh without a ground-truth file.
    refine : int, default 3
        detect's refinement steps (0: the sampled candidates; see :mod:`specframe_features.refine`).
    localize : float, default 0.1
        detect's localization radius in units of √area (0: off; see :mod:`specframe_features.localize`).
    """

    name = "detection"
    summary = "detect ground-truth features in a collection; precision at k"
    metrics = DETECTION_METRICS
    default_metrics = ("precision_at_k", "precision_at_1")
    lower_is_better = ()

    def __init__(self, ground_truth: str = "", descriptor: str = "sgw_region", radius: float = 0.2,
                 sampling: float = DEFAULT_SAMPLING, collection: list | None = None,
                 tolerance: float = DEFAULT_TOLERANCE, top: int | None = None, max_queries: int = 3,
                 refine: int = DEFAULT_STEPS, localize: float = DEFAULT_RADIUS):
        if not isinstance(ground_truth, str):
            raise ParameterError("detection: ground_truth must be the path of a CSV file with the header "
                                 f"{','.join(TRUTH_COLUMNS)} (or empty), got {ground_truth!r}")
        if not isinstance(descriptor, str) or not descriptor:
            raise ParameterError(f"detection: descriptor must be a registered descriptor's name, got {descriptor!r}")
        check_float("radius", radius, low=0.0, high=1.0, low_open=True, high_open=True, owner=self.name)
        check_sampling(sampling)
        if collection is not None and (not isinstance(collection, list)
                                       or not all(isinstance(c, str) for c in collection)):
            raise ParameterError(f"detection: collection must be a list of mesh paths, got {collection!r}")
        check_float("tolerance", tolerance, low=0.0, low_open=True, owner=self.name)
        check_int("top", top, low=1, allow_none=True, owner=self.name)
        check_int("max_queries", max_queries, low=1, owner=self.name)
        self.refine = check_steps(refine)
        self.localize = check_radius(localize)
        self.max_queries = max_queries
        self.ground_truth, self.descriptor, self.radius = ground_truth, descriptor, radius
        self.sampling, self.collection, self.tolerance, self.top = sampling, collection, tolerance, top

    def run(self, mesh, *, dictionary=None, solver=None, dictionary_params=None, solver_params=None,
            seed: int = 0) -> TaskResult:
        from specframe.mesh import Mesh
        from specframe.plugin.hooks import load_mesh
        from specframe.spectral.shape import Shape

        from .detect import detect, mesh_name

        queries, collection = (self._from_file(mesh) if self.ground_truth else self._transformed(mesh))
        shape = Shape(mesh)
        meshes = {mesh_name(item, i): item if isinstance(item, Mesh) else load_mesh(item)
                  for i, item in enumerate(collection)}
        precisions, firsts, total_hits, targets_n, candidates = [], [], 0, 0, []
        seconds = 0.0
        for point, targets in queries.items():
            result = detect(shape, mesh.source or "query", point, Scope(radius=self.radius), collection,
                            descriptor=self.descriptor, sampling=self.sampling, top=self.top or len(targets),
                            refine=self.refine, localize=self.localize)
            got = hits(result.detections, targets, meshes, self.tolerance)
            k = len(targets)
            precisions.append(sum(got[:k]) / k)
            firsts.append(float(bool(got[:1]) and got[0]))
            total_hits += sum(got)
            targets_n += k
            candidates.append(result.n_candidates)
            seconds += result.seconds
        metrics = {"precision_at_k": float(np.mean(precisions)), "precision_at_1": float(np.mean(firsts)),
                   "hits": float(total_hits), "n_targets": float(targets_n), "n_queries": float(len(precisions)),
                   "n_candidates": float(np.mean(candidates))}
        return TaskResult(metrics, {"seconds": seconds}, {"descriptor": self.descriptor})

    def _from_file(self, mesh) -> tuple[dict[int, list[Target]], list[str]]:
        """The file's query points on ``mesh`` with their targets, and the collection to search."""
        rows = read_ground_truth(self.ground_truth)
        mine = [(p, t) for q, p, t in rows if _same(q, mesh.source)]
        if not mine:
            raise ParameterError(f"detection: {self.ground_truth} lists no query on {mesh.source} (its 'query' "
                                 "column must name this mesh, relative to the file's folder)")
        folder = Path(self.ground_truth).resolve().parent
        extra = [_resolve(c, folder) for c in self.collection or []]
        collection = list(dict.fromkeys([t.mesh for _, _, t in rows] + extra))
        queries: dict[int, list[Target]] = {}
        for p, t in mine:
            queries.setdefault(p, []).append(t)
        return queries, collection

    def _transformed(self, mesh):
        """End-point queries on ``mesh`` and its rigidly moved and scaled copies (the module doc)."""
        from specframe.mesh import Mesh
        from specframe.spectral.shape import Shape
        from specframe.testing.meshes import rigidly_moved

        from .field import BiharmonicField
        from .sampling import end_points

        name = mesh.source or "mesh"
        copies = [Mesh(mesh.vertices, mesh.faces, source=name),
                  Mesh(rigidly_moved(mesh, seed=1).vertices, mesh.faces, source=f"{name} (moved)"),
                  Mesh(mesh.vertices * 2.5, mesh.faces, source=f"{name} (scaled)")]
        points = end_points(BiharmonicField.of(Shape(mesh)))[: self.max_queries]
        queries = {int(p): [Target(c.source, int(p)) for c in copies] for p in points}
        return queries, copies
