"""The retrieval study's collection index: built by the runner's prepare stage into an HDF5 retrieval index,
resumed after an interruption, appended to, read by the query cells; one run of the real ``specframe compare``
on 2 processes."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from specframe.errors import ParameterError


def _helpers():
    import importlib.util

    spec = importlib.util.spec_from_file_location("retrieval_test_helpers", Path(__file__).with_name("test_index.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class _Counting:
    """A ``test_box`` that counts the meshes it describes (in this process) and can stop a run at one."""

    described: list[int] = []
    stop_at = -1


@pytest.fixture
def collection(tmp_path, monkeypatch):
    """The labelled test collection with ``test_box`` and the counting ``test_box_counting`` registered, and
    a cache of the test's own (no row described by another test)."""
    from specframe.plugin.registry import refresh, register
    from specframe.spectral.cache import reset_shared_cache

    helpers = _helpers()

    class CountingBox(helpers.BoxDescriptor):
        name = "test_box_counting"

        def describe_shape(self, shape):
            _Counting.described.append(shape.mesh.n_vertices)
            if len(_Counting.described) == _Counting.stop_at:
                raise KeyboardInterrupt  # Ctrl-C in the middle of the stage
            return super().describe_shape(shape)

    register("shape_descriptor", helpers.BoxDescriptor, replace=True)
    register("shape_descriptor", CountingBox, replace=True)
    _Counting.described, _Counting.stop_at = [], -1
    monkeypatch.setenv("SPECFRAME_CACHE", str(tmp_path / "cache"))
    reset_shared_cache()
    paths = helpers.write_collection(tmp_path / "shapes")
    yield paths
    refresh()
    monkeypatch.undo()
    reset_shared_cache()


def _study(tmp_path, descriptor="test_box_counting", **params):
    from specframe.studies import load_study

    extra = "".join(f", {k} = {v!r}" for k, v in params.items()).replace("'", '"')
    (tmp_path / "study.toml").write_text(
        '[study]\nname = "r"\ntask = "retrieval"\n[meshes]\nroot = "shapes"\npaths = ["*/*.ply"]\n'
        f'[[pipelines]]\nname = "box"\nparams = {{ descriptor = "{descriptor}"{extra} }}\n')
    return load_study(tmp_path / "study.toml")


def _run(study, out, **kw):
    from specframe.studies import run_study

    return run_study(study, out, executor="serial", progress=False, **kw)


def test_the_stage_writes_the_index_once_and_the_cells_read_it(collection, tmp_path):
    from specframe.studies import ResultsStore
    from specframe_retrieval.index import RetrievalIndex, mesh_sha256
    from specframe_retrieval.task import RetrievalTask

    summary = _run(_study(tmp_path), tmp_path / "out")
    assert summary.ok == 9 and (summary.prepare.ran, summary.prepare.done) == (9, 0)
    assert len(_Counting.described) == 9  # each collection mesh once; the query cells describe nothing
    [path] = (tmp_path / "out" / "prepared").glob("retrieval-test_box_counting-*.h5")
    index = RetrievalIndex.load(path)
    assert sorted(index.paths) == sorted(collection) and index.spec.name == "test_box_counting"
    assert all(index.sha256[index.find(p)] == mesh_sha256(p) for p in collection)
    records = {r["mesh_source"]: r for r in ResultsStore(tmp_path / "out").records()}
    alone = RetrievalTask(descriptor="test_box_counting").run(__import__("specframe").Mesh.load(collection[4]))
    assert records[collection[4]]["metrics"] == pytest.approx(alone.metrics)  # the same as without the stage
    (tmp_path / "out" / "results.jsonl").unlink()
    again = _run(_study(tmp_path), tmp_path / "out")
    assert (again.prepare.ran, again.prepare.done, again.ok) == (0, 9, 9)


def test_an_interrupted_stage_keeps_its_rows_and_the_rerun_computes_the_rest(collection, tmp_path):
    from specframe_retrieval.index import RetrievalIndex

    _Counting.stop_at = 5
    first = _run(_study(tmp_path), tmp_path / "out")
    assert first.interrupted and first.ok == 0
    [path] = (tmp_path / "out" / "prepared").glob("*.h5")
    assert len(RetrievalIndex.load(path)) == 4  # the rows finished before the interruption
    _Counting.stop_at, _Counting.described = -1, []
    again = _run(_study(tmp_path), tmp_path / "out")
    assert (again.prepare.ran, again.prepare.done, again.ok) == (5, 4, 9) and len(_Counting.described) == 5


def test_rows_are_written_as_they_arrive_and_a_changed_file_is_recomputed(collection, tmp_path, monkeypatch):
    from specframe.mesh.generators import from_spec
    from specframe_retrieval import collection_index as ci
    from specframe_retrieval.index import DescriptorSpec, RetrievalIndex

    monkeypatch.setattr(ci, "FLUSH_SECONDS", 0.0)
    spec, out = DescriptorSpec.of("test_box"), tmp_path / "i.h5"
    stage = ci.plan_index(collection, spec, out)
    for unit in stage.units[:3]:  # no finish(): what a kill -9 of the driver leaves
        stage.save(unit, ci.describe_unit(unit, spec), None)
    assert len(RetrievalIndex.load(out)) == 3
    from_spec("gen:torus").save(collection[0])
    stage = ci.plan_index(collection, spec, out)
    assert stage.done == 2 and [u["mesh"] for u in stage.units] == [collection[0]] + collection[3:]
    stage.save(stage.units[1], None, "ValueError: broken")
    stage.save(stage.units[2], [1.0, 2.0], None)  # a row of the wrong length is a failure, not a row
    stage.finish()
    assert len(RetrievalIndex.load(out)) == 3


def test_a_given_index_is_appended_to_and_a_mismatched_one_refused_before_any_work(collection, tmp_path):
    from specframe_retrieval.index import DescriptorSpec, RetrievalIndex, build_index

    own = tmp_path / "own.h5"
    build_index(collection[:3], own, DescriptorSpec.of("test_box_counting"))
    summary = _run(_study(tmp_path, index=str(own)), tmp_path / "out")
    assert (summary.prepare.ran, summary.prepare.done, summary.ok) == (6, 3, 9)
    assert RetrievalIndex.load(own).paths[:3] == tuple(collection[:3]) and len(RetrievalIndex.load(own)) == 9
    other = tmp_path / "other.h5"
    build_index(collection[:3], other, DescriptorSpec.of("test_box", {"scale": 2.0}))
    with pytest.raises(ParameterError, match="another descriptor"):
        _run(_study(tmp_path, index=str(other)), tmp_path / "out2")
    assert not (tmp_path / "out2" / "results.jsonl").exists() or not (tmp_path / "out2" / "results.jsonl").read_text()


def test_compare_builds_the_index_on_two_processes(tmp_path):
    from specframe.studies import ResultsStore
    from specframe_retrieval.index import RetrievalIndex

    _helpers().write_collection(tmp_path / "shapes")
    (tmp_path / "study.toml").write_text(
        '[study]\nname = "r"\ntask = "retrieval"\n[meshes]\nroot = "shapes"\npaths = ["*/*.ply"]\n'
        '[[pipelines]]\nname = "d2"\nparams = { descriptor = "d2" }\n')
    done = subprocess.run([sys.executable, "-m", "specframe", "compare", "study.toml", "-o", "out", "--jobs", "2",
                           "--no-report"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "prepare stage: 9 units computed" in done.stdout and "9 done now" in done.stdout
    [path] = (tmp_path / "out" / "prepared").glob("retrieval-d2-*.h5")
    assert len(RetrievalIndex.load(path)) == 9
    records = ResultsStore(tmp_path / "out").records()
    assert {r["status"] for r in records} == {"ok"} and len({r["pid"] for r in records}) >= 1
    assert np.mean([r["metrics"]["nn"] for r in records]) > 0.5
