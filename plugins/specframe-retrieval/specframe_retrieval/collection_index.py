"""The ``retrieval`` task's collection index: built by the study runner's prepare stage, read by the cells.

The rows of a study's collection are computed **once, in parallel, before the query cells**
(:mod:`specframe.studies.prepare`): :func:`plan_index` (in the driver) lists the collection's meshes
that the index file does not hold yet with the same SHA-256; the runner's workers describe one mesh
each (:func:`describe_unit`); :class:`IndexWriter` (in the driver, the only writer) adds the rows to
the index — a :class:`~specframe_retrieval.index.RetrievalIndex` HDF5 file, the format of
``specframe index`` — rewriting it atomically at most every :data:`FLUSH_SECONDS` and at the end of
the stage. A run killed during the stage loses only the rows not yet written; the rerun computes the
rest. The cells then read their collection's rows from the file (:func:`indexed_rows`, once per worker
process), each row checked against its file's SHA-256; a mesh the index lacks (its unit failed) is
described by the cell itself, through the per-mesh row cache (:func:`row_of`).

The index is ``<study output>/prepared/retrieval-<descriptor>-<digest>.h5`` (the digest of the
descriptor's parameters and vocabulary), or the task's ``index`` parameter: an existing index (e.g.
from ``specframe index``) is appended to, and refused when its descriptor differs.
"""

from __future__ import annotations

import hashlib
import os
import time
from pathlib import Path

import numpy as np

from specframe.errors import ParameterError

from .index import DescriptorSpec, RetrievalIndex, check_row, describe_mesh, mesh_sha256

#: The index file is rewritten at most this often during the stage (seconds): what a crash may lose.
FLUSH_SECONDS = 5.0
_ROWS: dict[tuple, np.ndarray] = {}  # rows already read by this process, by index and collection stats


def token_of(spec: DescriptorSpec) -> str:
    """What a cached row depends on: the spec and the descriptor's distribution and version."""
    from specframe.plugin import registry

    return spec.token() + registry.provenance("shape_descriptor", spec.name)


def row_of(mesh, spec: DescriptorSpec, descriptor, token: str) -> np.ndarray:
    """The ``(d,)`` row of ``mesh``, through the core's HDF5 cache (key: ``token`` and ``Mesh.digest``)."""
    from specframe.spectral.cache import cache_key, shared_cache

    key = cache_key("specframe-retrieval row", token, mesh.digest)
    entry = shared_cache().load(key)
    if entry is not None and "row" in entry.arrays:
        return check_row(entry["row"], spec.name, mesh.source or "mesh")
    row = describe_mesh(descriptor, mesh)
    shared_cache().store(key, {"row": row})
    return row


def default_index(folder, spec: DescriptorSpec) -> Path:
    """``folder/retrieval-<descriptor>-<16 hex digits of its token>.h5``."""
    digest = hashlib.sha256(token_of(spec).encode()).hexdigest()[:16]
    return Path(folder) / f"retrieval-{spec.name}-{digest}.h5"


def _load(path: Path, spec: DescriptorSpec) -> RetrievalIndex | None:
    if not path.exists():
        return None
    index = RetrievalIndex.load(path)
    index.spec.check_matches(spec, path)
    return index


class IndexWriter:
    """The driver's end of the stage: adds each finished row to the index file (module doc)."""

    def __init__(self, path: Path, spec: DescriptorSpec, base: RetrievalIndex | None):
        self.path, self.spec = path, spec
        self.index = base or RetrievalIndex(spec, (), (), np.zeros((0, 0)))
        self.pending: list[tuple[str, str, np.ndarray]] = []
        self.failed: dict[str, str] = {}
        self._flushed = time.monotonic()

    def save(self, unit: dict, value, error: str | None) -> None:
        """One unit's result (:class:`specframe.studies.prepare.PrepareStage` ``save``)."""
        if error is None:
            d = self.index.rows.shape[1] if len(self.index) else (self.pending[0][2].shape[0] if self.pending else None)
            try:
                self.pending.append((unit["mesh"], unit["sha256"], check_row(np.asarray(value), self.spec.name,
                                                                             unit["mesh"], d)))
            except ParameterError as exc:
                error = str(exc)
        if error is not None:
            self.failed[unit["mesh"]] = error
        if self.pending and time.monotonic() - self._flushed >= FLUSH_SECONDS:
            self.flush()

    def flush(self) -> None:
        """Write the rows received so far (atomically: the old index or the new one)."""
        if self.pending:
            self.index = self.index.updated(self.pending)
            self.index.save(self.path)
            self.pending = []
        self._flushed = time.monotonic()


def plan_index(paths, spec: DescriptorSpec, path: Path):
    """The prepare stage of the collection ``paths`` into the index file ``path`` (module doc)."""
    from specframe.studies import PrepareStage

    path = Path(os.path.abspath(path))
    if not path.parent.is_dir():
        raise ParameterError(f"retrieval: the index {path} cannot be written: its folder does not exist")
    base = _load(path, spec)
    units, done = [], 0
    for p in paths:
        digest = mesh_sha256(p)
        i = base.find(p) if base is not None else -1
        if i >= 0 and base.sha256[i] == digest:
            done += 1
        else:
            units.append({"mesh": p, "sha256": digest})
    writer = IndexWriter(path, spec, base)
    return PrepareStage(key=str(path), units=units, save=writer.save, finish=writer.flush,
                        cell_params={"index": str(path)}, description=f"retrieval index {path.name}", done=done)


def describe_unit(unit: dict, spec: DescriptorSpec) -> list[float]:
    """The row of one unit's mesh file (in a worker), as a list of floats."""
    from specframe.plugin.hooks import load_mesh

    return row_of(load_mesh(unit["mesh"]), spec, spec.create(), token_of(spec)).tolist()


def indexed_rows(paths, spec: DescriptorSpec, index) -> np.ndarray:
    """The ``(N, d)`` rows of the mesh files ``paths`` from the index file ``index`` (module doc)."""
    from specframe.plugin.hooks import load_mesh

    path = Path(index)
    stats = [(os.path.realpath(p), os.stat(p).st_size, os.stat(p).st_mtime_ns) for p in paths]
    st = os.stat(path) if path.exists() else None
    key = (str(path.resolve()), st and (st.st_size, st.st_mtime_ns), spec.token(), tuple(stats))
    if key not in _ROWS:
        found = _load(path, spec)
        rows, descriptor, token = [], None, token_of(spec)
        for p in paths:
            i = found.find(p) if found is not None else -1
            if i >= 0 and found.sha256[i] == mesh_sha256(p):
                rows.append(found.rows[i])
                continue
            descriptor = descriptor or spec.create()
            rows.append(row_of(load_mesh(p), spec, descriptor, token))
        d = rows[0].shape[0]
        _ROWS[key] = np.stack([check_row(r, spec.name, p, d) for r, p in zip(rows, paths)])
    return _ROWS[key]
