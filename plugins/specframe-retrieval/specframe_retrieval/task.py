"""The study task ``retrieval`` (``specframe compare``; section 6.3): PSB measures on a labelled collection.

A study's cell gets **one** mesh; here that mesh is a **query** of the collection. Through the study
runner (``specframe compare``), the collection's rows are first computed by the runner's **prepare
stage**, in parallel on the study's workers, into an HDF5 index (:mod:`.collection_index`: resumable,
``<output>/prepared/retrieval-*.h5`` or the ``index`` parameter), and every cell reads them from it.
A task run on its own (no ``index``) does it in its first call instead. The cell

1. finds the collection and its labels (below) and their descriptor rows: each mesh's row is cached in
   the core's HDF5 cache (:func:`specframe.spectral.cache.shared_cache`) under a key of its vertex and
   face arrays (``Mesh.digest``) and the descriptor's name, parameters, vocabulary digest and plugin
   version; the collection's ``(N, d)`` rows are cached once more under a key of every file's path,
   size and modification time. The first cell computes them (starting from its own mesh, so that
   parallel first cells share the work through the cache); every other cell reads one file;
2. describes its own mesh (the same cache entry when it is one of the collection's files), ranks the
   collection by the descriptor's distance, **its own file excluded**, and returns the PSB measures of
   this one query (:mod:`.measures`): ``nn``, ``ft``, ``st``, ``e_measure``, ``dcg``, ``ap``.

The mean of a metric over a study's meshes is then the collection's NN, FT, ST, E, DCG and mAP
(:func:`collection_means` computes it from the records). The collection and labels:

* ``labels = "folders"`` (the default): the meshes (``.obj .off .ply .stl``) anywhere under
  ``collection`` (default: the folder holding the query's own class folder), each labelled by the name of
  the folder that holds it, e.g. ``shapes/cat/cat1.ply`` is a ``cat``;
* ``labels = "path.csv"``: a CSV with the header ``mesh,label``; the collection is the meshes it lists
  (paths relative to the CSV's folder, or absolute).

A query outside the collection (e.g. a transformed copy, as in section 6.3) is labelled the same way
and ranked against every collection mesh. A query that is not a file (a generated or in-memory mesh),
with no collection named, is ranked against a synthetic collection: its own rigidly moved, relabelled
and scaled copies (relevant) and four generated distractors — a check of invariance on any mesh. Example study::

    [study]
    name = "retrieval"
    task = "retrieval"
    [meshes]
    root = "shapes"                  # shapes/<class>/<mesh>.ply
    paths = ["*/*.ply"]
    [params]
    labels = "folders"               # or "labels.csv"
    [[pipelines]]
    name = "BoFG"
    params = { descriptor = "bofg", descriptor_params = { vocabulary = "vocab.h5" } }
    [[pipelines]]
    name = "ShapeDNA"
    params = { descriptor = "shapedna" }
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from specframe.errors import ParameterError
from specframe.plugin.interfaces import Task, TaskResult

from .collection_index import describe_unit, default_index, indexed_rows, plan_index
from .collection_index import row_of as _row_of
from .collection_index import token_of as _token
from .index import DescriptorSpec, check_row, describe_mesh
from .measures import QUERY_MEASURES, query_measures, ranked_relevance

LABEL_COLUMNS = ("mesh", "label")
RETRIEVAL_METRICS = QUERY_MEASURES + ("n_relevant", "n_collection")
_MEMO: dict[str, np.ndarray] = {}  # collection rows already read by this process, by cache key


def read_labels_csv(path) -> dict[str, str]:
    """``{real path: label}`` of a ``mesh,label`` CSV (paths relative to its folder, or absolute)."""
    from specframe._util.files import read_csv_table

    folder, table = read_csv_table(path, LABEL_COLUMNS, what="labels file", error=ParameterError)
    out = {}
    for line, row in table:
        if not (row.get("mesh") or "").strip() or not (row.get("label") or "").strip():
            raise ParameterError(f"{path}, line {line}: every row needs a mesh and a label")
        out[os.path.realpath(folder / row["mesh"].strip())] = row["label"].strip()
    return out


def labels_of(paths, labels: str = "folders") -> list[str]:
    """The class of each mesh path: its folder's name (``"folders"``), or its row in the CSV ``labels``."""
    if labels == "folders":
        return [Path(os.path.realpath(p)).parent.name for p in paths]
    table = read_labels_csv(labels)
    missing = [p for p in paths if os.path.realpath(p) not in table]
    if missing:
        raise ParameterError(f"{labels}: no label for {missing[0]}" + (f" and {len(missing) - 1} more" if missing[1:]
                             else "") + ": add a row 'mesh,label' for every mesh")
    return [table[os.path.realpath(p)] for p in paths]


def find_collection(labels: str, collection: str, query: str | None) -> list[str]:
    """The collection's mesh files, sorted (module doc)."""
    if labels != "folders":
        listed = sorted(read_labels_csv(labels))
        missing = [p for p in listed if not os.path.isfile(p)]
        if missing:
            raise ParameterError(f"{labels} lists {missing[0]}, which is not a file" + (f" (and {len(missing) - 1} "
                                 "more)" if missing[1:] else "") + ": fix its 'mesh' column (relative to the CSV)")
        return listed
    if not collection and not query:
        raise ParameterError("retrieval: a generated query mesh needs collection = FOLDER (its class folders)")
    root = Path(collection) if collection else Path(os.path.realpath(query)).parent.parent
    if not root.is_dir():
        raise ParameterError(f"retrieval: the collection {root} is not a folder of class folders")
    from specframe.mesh.io import READ_FORMATS

    found = sorted(str(p) for p in root.rglob("*") if p.suffix.lower() in READ_FORMATS and p.is_file()
                   and not any(part.startswith(".") for part in p.relative_to(root).parts))
    loose = [p for p in found if Path(p).parent == root]
    if loose or not found:
        raise ParameterError(f"retrieval: the collection {root} " + (f"holds {loose[0]} outside any class folder"
                             if loose else "holds no mesh file") + ": put each mesh in a folder named by its class")
    return found


def collection_rows(paths, spec: DescriptorSpec, *, start: int = 0) -> np.ndarray:
    """The ``(N, d)`` rows of the mesh files ``paths``, through the cache (module doc); ``start``: the
    first mesh to compute on a miss."""
    from specframe.plugin.hooks import load_mesh
    from specframe.spectral.cache import cache_key, shared_cache

    token = _token(spec)
    stats = [(os.path.realpath(p), os.stat(p).st_size, os.stat(p).st_mtime_ns) for p in paths]
    key = cache_key("specframe-retrieval collection", token, [list(s) for s in stats])
    if key not in _MEMO:
        entry = shared_cache().load(key)
        if entry is not None and entry.arrays.get("rows", np.zeros(0)).shape[:1] == (len(paths),):
            _MEMO[key] = entry["rows"]
        else:
            descriptor, rows = spec.create(), [None] * len(paths)
            for i in np.roll(np.arange(len(paths)), -start):
                rows[i] = _row_of(load_mesh(paths[i]), spec, descriptor, token)
            d = rows[0].shape[0]
            _MEMO[key] = np.stack([check_row(r, spec.name, p, d) for r, p in zip(rows, paths)])
            shared_cache().store(key, {"rows": _MEMO[key]})
    return _MEMO[key]


class RetrievalTask(Task):
    """One query of a labelled collection, scored by the PSB measures (see the module doc).

    Parameters
    ----------
    descriptor : str, default "shapedna"
        The shape descriptor's registry name (``specframe plugins --kind shape_descriptor``).
    descriptor_params : dict, default {}
        Its parameters (a ``vocabulary`` file: absolute, or relative to the working directory).
    labels : str, default "folders"
        ``"folders"``, or a ``mesh,label`` CSV file (the module doc).
    collection : str, default ""
        With ``labels = "folders"``: the collection's folder; empty: the folder above the query's own.
    index : str, default ""
        The collection's retrieval index (HDF5, :mod:`.collection_index`) that the study runner's prepare
        stage fills and the cells read; empty: ``<output>/prepared/retrieval-<descriptor>-<digest>.h5``
        through the runner, the core's cache when the task runs on its own.
    """

    name = "retrieval"
    summary = "rank a labelled collection by a shape descriptor; per-query NN, FT, ST, E-measure, DCG and AP (PSB)"
    metrics = RETRIEVAL_METRICS
    default_metrics = QUERY_MEASURES
    tags = {"uses_pipeline": False}

    def __init__(self, descriptor: str = "shapedna", descriptor_params: dict | None = None, labels: str = "folders",
                 collection: str = "", index: str = ""):
        if not isinstance(descriptor, str) or not descriptor:
            raise ParameterError(f"retrieval: descriptor must be a shape descriptor's name, got {descriptor!r}")
        if descriptor_params is not None and not isinstance(descriptor_params, dict):
            raise ParameterError(f"retrieval: descriptor_params must be a table of parameters, got {descriptor_params!r}")
        if not isinstance(labels, str) or (labels != "folders" and not os.path.isfile(labels)):
            raise ParameterError(f"retrieval: labels must be 'folders' or a mesh,label CSV file, got {labels!r} (not "
                                 f"a file; the working directory is {os.getcwd()})")
        if not isinstance(collection, str) or (collection and labels != "folders"):
            raise ParameterError("retrieval: collection is a folder (a string), and only with labels = 'folders' "
                                 "(a labels CSV lists the collection itself)")
        if not isinstance(index, str):
            raise ParameterError(f"retrieval: index must be the path of an HDF5 retrieval index (a string), got {index!r}")
        from specframe.plugin import registry

        registry.create("shape_descriptor", descriptor, **(descriptor_params or {}))  # refuses bad names and values
        self.descriptor, self.descriptor_params, self.labels, self.collection = (descriptor, descriptor_params, labels,
                                                                                 collection)
        self.index = index

    def prepare(self, meshes, folder):
        """The study runner's prepare stage (:mod:`specframe.studies.prepare`): the rows of every collection
        the queries ``meshes`` (their sources) are ranked against, into the index (:func:`.plan_index`)."""
        spec = DescriptorSpec.of(self.descriptor, self.descriptor_params)
        paths: dict[str, None] = {}
        for source in meshes:
            if not self._synthetic_source(source):
                paths.update(dict.fromkeys(find_collection(self.labels, self.collection, source)))
        if not paths:
            return None
        return plan_index(list(paths), spec, Path(self.index) if self.index else default_index(folder, spec))

    def prepare_unit(self, unit: dict) -> list[float]:
        """One collection mesh's row (in a worker of the prepare stage)."""
        return describe_unit(unit, DescriptorSpec.of(self.descriptor, self.descriptor_params))

    def check_pipeline(self, *, dictionary=None, solver=None, dictionary_params=None, solver_params=None) -> None:
        """Retrieval uses no dictionary or solver: a pipeline chooses its descriptor in ``params``."""
        if dictionary or solver:
            raise ParameterError("the retrieval task uses no dictionary or solver: choose the descriptor with "
                                 "params = { descriptor = \"bofg\", descriptor_params = { ... } }")

    def run(self, mesh, *, dictionary=None, solver=None, dictionary_params=None, solver_params=None,
            seed: int = 0) -> TaskResult:
        t0 = time.perf_counter()
        spec = DescriptorSpec.of(self.descriptor, self.descriptor_params)
        if self._synthetic(mesh):
            return self._run_synthetic(mesh, spec, t0)
        paths = find_collection(self.labels, self.collection, mesh.source)
        real = [os.path.realpath(p) for p in paths]
        own = real.index(os.path.realpath(mesh.source)) if mesh.source and os.path.realpath(mesh.source) in real else -1
        if self.index:
            rows = indexed_rows(paths, spec, self.index)
        else:
            rows = collection_rows(paths, spec, start=max(own, 0))
        t1 = time.perf_counter()
        descriptor = spec.create()
        row = rows[own] if own >= 0 else _row_of(mesh, spec, descriptor, _token(spec))
        labels = labels_of(paths, self.labels)
        label = labels[own] if own >= 0 else labels_of([mesh.source or "?"], self.labels)[0]
        D = np.asarray(descriptor.distance(row[None, :], rows), dtype=np.float64)
        relevant, n_relevant, n_retrieved = ranked_relevance(D, [label], labels, [own])
        if n_relevant[0] < 1:
            raise ParameterError(f"retrieval: {mesh.source}: no other mesh of the collection has its class {label!r}; "
                                 "a query needs at least one relevant mesh")
        measures = query_measures(relevant, n_relevant, n_retrieved)
        metrics = {k: float(v[0]) for k, v in measures.items()}
        metrics.update(n_relevant=float(n_relevant[0]), n_collection=float(len(paths)))
        order = [j for j in np.argsort(D[0], kind="stable") if j != own][:5]
        info = {"descriptor": spec.name, "label": label, "n_classes": len(set(labels)),
                "nearest": [paths[j] for j in order]}
        return TaskResult(metrics, {"seconds": time.perf_counter() - t0, "collection_seconds": t1 - t0}, info)


    def _synthetic(self, mesh) -> bool:
        """A query that is no file, with no collection named: the invariance check of the module doc."""
        return self._synthetic_source(mesh.source)

    def _synthetic_source(self, source) -> bool:
        return self.labels == "folders" and not self.collection and not (source and os.path.isfile(source))

    def _run_synthetic(self, mesh, spec: DescriptorSpec, t0: float) -> TaskResult:
        meshes, labels = synthetic_collection(mesh)
        descriptor = spec.create()
        rows = np.stack([describe_mesh(descriptor, m) for m in meshes])
        D = np.asarray(descriptor.distance(rows[:1], rows), dtype=np.float64)
        relevant, n_relevant, n_retrieved = ranked_relevance(D, [labels[0]], labels, [0])
        measures = query_measures(relevant, n_relevant, n_retrieved)
        metrics = {k: float(v[0]) for k, v in measures.items()}
        metrics.update(n_relevant=float(n_relevant[0]), n_collection=float(len(meshes)))
        return TaskResult(metrics, {"seconds": time.perf_counter() - t0}, {"descriptor": spec.name, "label": "query"})


#: The distractors of the synthetic collection (generated shapes).
DISTRACTORS = ("gen:torus", "gen:cube", "gen:cad_part", "gen:bumpy_sphere:subdivisions=3,seed=7")


def synthetic_collection(mesh) -> tuple[list, list[str]]:
    """``mesh``, a rigidly moved relabelled copy and a copy scaled by 2.5 (class ``"query"``), and the
    :data:`DISTRACTORS` (each its own class): what a query with no collection is ranked against."""
    from specframe.mesh import Mesh
    from specframe.mesh.generators import from_spec
    from specframe.testing.meshes import permuted, rigidly_moved

    moved, _ = permuted(rigidly_moved(mesh, seed=8), seed=8)
    copies = [mesh, moved, Mesh(2.5 * mesh.vertices, mesh.faces, source=f"{mesh.source} (scaled)")]
    others = [from_spec(spec) for spec in DISTRACTORS]
    return copies + others, ["query"] * 3 + [spec for spec in DISTRACTORS]


def collection_means(records) -> dict[str, dict[str, float]]:
    """``{pipeline: {nn, ft, st, e_measure, dcg, map, n}}``: the means over queries of the ok records of a
    retrieval study (the collection's measures; ``map`` is the mean of ``ap``)."""
    from specframe.studies.report.records import is_ok, latest_records

    groups: dict[str, list[dict]] = {}
    for r in latest_records(records):
        if is_ok(r):
            groups.setdefault(str(r.get("pipeline")), []).append(r.get("metrics") or {})
    out = {}
    for pipeline, metrics in groups.items():
        out[pipeline] = {("map" if k == "ap" else k): float(np.nanmean([m.get(k, np.nan) for m in metrics]))
                         for k in QUERY_MEASURES}
        out[pipeline]["n"] = float(len(metrics))
    return out
