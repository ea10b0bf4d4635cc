"""The runner's prepare stage (specframe.studies.prepare): a task's per-mesh units run once, before the
cells, on the study's executor; the task keeps their results, so an interrupted stage resumes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from specframe.plugin import registry
from specframe.plugin.interfaces import Task, TaskResult
from specframe.studies import PrepareStage, ResultsStore, parse_study, run_study
from specframe.studies.executors import Workers

#: Units computed by :class:`_VertexTable` in this process (the serial executor runs them here).
COMPUTED: list[str] = []


class _VertexTable(Task):
    """A test task whose prepare stage tabulates every study mesh's vertex count in a JSON file (its own
    store); a cell reports its mesh's count from the table and the table's size."""

    name = "vertex_table_test"
    summary = "vertex counts from a prepared table (a test task)"
    metrics = ("vertices", "tabulated")
    tags = {"uses_pipeline": False}

    def __init__(self, table: str = "", factor: int = 1, store: str = "table", fail: str = "", stop_after: int = 0):
        self.table, self.factor, self.store, self.fail, self.stop_after = table, factor, store, fail, stop_after

    def prepare(self, meshes, folder):
        path = Path(folder) / f"{self.store}.json"
        table = json.loads(path.read_text()) if path.exists() else {}
        saved = []

        def save(unit, value, error):
            if error is None:
                table[unit["mesh"]] = value
                path.write_text(json.dumps(table))
            saved.append(unit["mesh"])
            if self.stop_after and len(saved) == self.stop_after:
                raise KeyboardInterrupt  # a run stopped in the middle of the stage

        units = [{"mesh": m} for m in meshes if m not in table]
        return PrepareStage(key=str(path), units=units, save=save, cell_params={"table": str(path)},
                            description=f"table {path.name}", done=len(meshes) - len(units))

    def prepare_unit(self, unit):
        from specframe.plugin.hooks import load_mesh

        if self.fail and unit["mesh"].endswith(self.fail):
            raise ValueError(f"cannot tabulate {unit['mesh']}")
        COMPUTED.append(unit["mesh"])
        return int(load_mesh(unit["mesh"]).n_vertices)

    def run(self, mesh, *, dictionary=None, solver=None, dictionary_params=None, solver_params=None, seed=0):
        table = json.loads(Path(self.table).read_text())
        return TaskResult({"vertices": float(self.factor * table.get(mesh.source, -1)), "tabulated": float(len(table))},
                          {"seconds": 0.0})


@pytest.fixture
def meshes(tmp_path):
    from specframe.mesh.generators import from_spec

    registry.register("task", _VertexTable, replace=True)
    COMPUTED.clear()
    specs = ["gen:icosphere:subdivisions=1", "gen:icosphere:subdivisions=2", "gen:cube", "gen:torus"]
    paths = [str(from_spec(s).save(tmp_path / f"m{i}.ply")) for i, s in enumerate(specs)]
    yield paths
    registry.registry_for("task").unregister("vertex_table_test")


def _study(paths, **params):
    return parse_study({"study": {"name": "prep", "task": "vertex_table_test"}, "meshes": {"paths": paths},
                        "params": params, "pipelines": [{"name": "x1"}, {"name": "x2", "params": {"factor": 2}}]})


def test_units_run_once_before_the_cells_which_get_the_stage_parameters(meshes, tmp_path):
    from specframe.mesh import Mesh

    summary = run_study(_study(meshes), tmp_path / "out", executor="serial", progress=False)
    assert (summary.ok, summary.failed) == (8, 0)
    assert sorted(COMPUTED) == sorted(meshes)  # two configurations, one store (the same key): once each
    assert (summary.prepare.ran, summary.prepare.done, summary.prepare.failed) == (4, 0, [])
    assert "prepare stage: 4 units computed" in summary.line() and summary.to_dict()["prepare"]["ran"] == 4
    records = ResultsStore(tmp_path / "out").records()
    for r in records:
        n = Mesh.load(r["mesh_source"]).n_vertices
        assert r["metrics"] == {"vertices": float(n * (2 if r["pipeline"] == "x2" else 1)), "tabulated": 4.0}
        assert r["params"]["table"] == "" and "prepared_params" not in r  # derived, not part of the cell
    assert (tmp_path / "out" / "prepared" / "table.json").is_file()


def test_an_interrupted_stage_resumes_with_what_the_task_saved(meshes, tmp_path):
    first = run_study(_study(meshes, stop_after=2), tmp_path / "out", executor="serial", progress=False)
    assert first.interrupted and first.ok == 0 and len(COMPUTED) == 2
    assert len(json.loads((tmp_path / "out" / "prepared" / "table.json").read_text())) == 2
    again = run_study(_study(meshes, stop_after=3), tmp_path / "out", executor="serial", progress=False)
    assert (again.prepare.ran, again.prepare.done) == (2, 2) and sorted(COMPUTED) == sorted(meshes)
    assert again.ok == 8 and not again.interrupted
    rerun = run_study(_study(meshes), tmp_path / "out2", executor="serial", progress=False)
    assert rerun.prepare.ran == 4 and len(COMPUTED) == 8  # another output folder: its own store


def test_a_failing_unit_is_reported_and_the_cells_go_on(meshes, tmp_path):
    summary = run_study(_study(meshes, fail="m2.ply"), tmp_path / "out", executor="serial", progress=False)
    assert len(summary.prepare.failed) == 1 and "cannot tabulate" in summary.prepare.failed[0]
    assert "1 failed" in summary.line() and summary.ok == 8
    values = {r["mesh"]: r["metrics"]["vertices"] for r in ResultsStore(tmp_path / "out").records()
              if r["pipeline"] == "x1"}
    assert values["m2"] == -1.0 and values["m0"] > 0


def test_a_dead_worker_during_the_stage_restarts_the_pool_and_retries_the_unit(meshes, tmp_path, monkeypatch):
    import concurrent.futures as cf
    from concurrent.futures.process import BrokenProcessPool

    from specframe.studies import runner
    from specframe.studies.executors import SerialExecutor

    pools = []

    class Breaking(SerialExecutor):
        def submit(self, fn, *args):
            job = args[-1]
            if pools[-1] == "breaks" and job.get("unit", {}).get("mesh", "").endswith("m1.ply"):
                future = cf.Future()
                future.set_exception(BrokenProcessPool("a worker died"))
                return future
            return super().submit(fn, *args)

    def start(executor, **kw):
        pools.append("breaks" if not pools else "fine")
        return Workers(Breaking(), 2, "a test pool")

    monkeypatch.setattr(runner, "start_workers", start)
    summary = run_study(_study(meshes), tmp_path / "out", executor="processes", progress=False)
    assert pools == ["breaks", "fine"] and summary.ok == 8 and summary.prepare.failed == []
    assert sorted(COMPUTED) == sorted(meshes)


def test_a_task_without_a_stage_runs_as_before(tmp_path):
    study = parse_study({"study": {"task": "inpainting"}, "meshes": {"generated": ["gen:icosphere:subdivisions=1"]},
                         "pipelines": [{"name": "LSM", "params": {"method": "lsm"}}]})
    summary = run_study(study, tmp_path / "out", executor="serial", progress=False)
    assert summary.ok == 1 and summary.prepare is None and "prepare" not in summary.line()
    assert not (tmp_path / "out" / "prepared").exists()


def test_compare_stopped_during_the_stage_prints_its_summary_not_a_report_error(meshes, tmp_path, capsys):
    from specframe.cli.main import main

    config = tmp_path / "prep.toml"
    config.write_text('[study]\nname = "prep"\ntask = "vertex_table_test"\n[meshes]\npaths = ['
                      + ", ".join(f'"{m}"' for m in meshes) + ']\n[params]\nstop_after = 2\n[[pipelines]]\nname = "x1"\n')
    code = main(["compare", str(config), "-o", str(tmp_path / "out"), "--executor", "serial"])
    out, err = capsys.readouterr()
    assert code == 130 and "interrupted: 4 cells left" in out and "prepare stage: 1 units computed" in out
    assert "no records" not in out + err
