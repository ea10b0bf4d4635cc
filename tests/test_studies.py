"""Studies: config validation, the grid, the store, the runner (serial, processes, Dask), the CLI."""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from specframe.plugin import registry
from specframe.errors import SpecframeWarning
from specframe.plugin.interfaces import Curve, Task, TaskResult
from specframe.studies import (ResultsStore, StoreError, StudyConfigError, expand, load_study, parse_study,
                               run_study)
from specframe.studies.grid import payload
from specframe.studies.runner import run_cell
from specframe_compression.task import CompressionTask
from specframe_inpainting.task import InpaintingTask
from specframe.testing import parametrize_with_checks

ROOT = Path(__file__).resolve().parents[1]


@parametrize_with_checks([CompressionTask(), CompressionTask(ratio=0.5, smoothing=0.0, hausdorff=False),
                          InpaintingTask(), InpaintingTask(missing=0.5, method="lsm")])
def test_builtin_tasks_conform(component, check):
    check(component)

SMALL = """
[study]
name = "small"
task = "compression"

[meshes]
generated = ["gen:icosphere:subdivisions=2", { shape = "torus", major_sections = 24, minor_sections = 12, label = "torus" }]

[params]
patch_size = 200
hausdorff = false

[[pipelines]]
name = "KG"
dictionary = "mhb"
solver = "truncation"

[[pipelines]]
name = "S-OMP/SGW+MHB"
dictionary = "sgw_mhb"
solver = "somp"

[sweep]
ratio = [0.1, 0.3]
"""


def write(path: Path, text: str) -> Path:
    path.write_text(textwrap.dedent(text))
    return path


def problems_of(text: str, tmp_path: Path) -> dict[str, str]:
    with pytest.raises(StudyConfigError) as info:
        load_study(write(tmp_path / "study.toml", text))
    return dict(info.value.problems)


# --- config -------------------------------------------------------------------------------------


def test_small_study_expands_to_its_grid(tmp_path):
    study = load_study(write(tmp_path / "small.toml", SMALL))
    assert study.n_cells == 2 * 2 * 2 * 1
    cells = expand(study)
    assert len({c.id for c in cells}) == len(cells) == study.n_cells
    assert {c.mesh.label for c in cells} == {"icosphere:subdivisions=2", "torus"}
    assert {c.params["ratio"] for c in cells} == {0.1, 0.3}
    assert all(c.params["patch_size"] == 200 and c.params["bits"] == 12 for c in cells)  # defaults filled in


def test_every_problem_is_reported_at_once_with_key_paths_and_suggestions(tmp_path):
    problems = problems_of("""
        [study]
        task = "compresion"
        repets = 2
        [meshes]
        paths = ["nothere.obj"]
        generated = ["gen:torsu", "gen:torus:majr=2"]
        [[pipelines]]
        dictionary = "sgw_mhbb"
        solver = "som"
        [[pipelines]]
        dictionary = "sgw"
        solver = "somp"
        dictionary_params = { n_scale = 3 }
        [sweep]
        "dict.x" = [1]
        [run]
        executor = "dusk"
        [extra]
        """, tmp_path)
    expected = {
        "study.task": "did you mean 'compression'?",
        "study.repets": "did you mean 'repeats'?",
        "meshes.paths[0]": "no such file",
        "meshes.generated[0]": "did you mean 'torus'?",
        "meshes.generated[1]": "major_radius",
        "pipelines[0].dictionary": "did you mean 'sgw_mhb'?",
        "pipelines[0].solver": "did you mean 'somp'?",
        "pipelines[1].dictionary_params": "did you mean 'n_scales'?",
        'sweep."dict.x"': "dictionary.NAME or solver.NAME",
        "run.executor": "did you mean 'dask'?",
        "extra": "unknown key",
    }
    for path, text in expected.items():
        assert path in problems, f"{path} not reported; got {sorted(problems)}"
        assert text in problems[path], problems[path]


def test_task_parameters_and_metrics_are_checked_against_the_plugin(tmp_path):
    problems = problems_of("""
        [study]
        task = "compression"
        metrics = ["combined_eror"]
        [meshes]
        generated = ["gen:cube"]
        [params]
        patchsize = 3
        [[pipelines]]
        dictionary = "mhb"
        solver = "truncation"
        params = { smothing = 0 }
        [sweep]
        rato = [0.1]
        """, tmp_path)
    assert "did you mean 'combined_error'?" in problems["study.metrics[0]"]
    assert "did you mean 'patch_size'?" in problems["params.patchsize"]
    assert "did you mean 'smoothing'?" in problems["pipelines[0].params.smothing"]
    assert "did you mean 'ratio'?" in problems["sweep.rato"]


def test_values_are_validated_by_the_plugins_for_every_sweep_point(tmp_path):
    problems = problems_of("""
        [study]
        task = "compression"
        [meshes]
        generated = ["gen:cube"]
        [[pipelines]]
        dictionary = "mhb"
        solver = "somp"
        dictionary_params = { laplacian = "cotangent" }
        [sweep]
        ratio = [0.2, 1.5]
        """, tmp_path)
    text = "\n".join(problems.values())
    assert "ratio must be a number in (0, 1]" in text and "got 1.5" in text
    assert "connectivity_only" in text  # a decoder cannot rebuild a geometry-dependent dictionary


def test_toml_syntax_errors_and_missing_files_are_one_clear_problem(tmp_path):
    problems = problems_of("[study\ntask = 1", tmp_path)
    assert "not valid TOML" in problems[""]
    with pytest.raises(StudyConfigError, match="no such file"):
        load_study(tmp_path / "absent.toml")


def test_mesh_paths_globs_root_and_labels(tmp_path):
    from specframe.mesh import generators as shapes

    folder = tmp_path / "meshes"
    folder.mkdir()
    for name in ("a", "b"):
        shapes.from_spec("gen:icosphere:subdivisions=1").save(folder / f"{name}.obj")
    (folder / "notes.txt").write_text("not a mesh")
    study = parse_study({"study": {"task": "compression"},
                         "meshes": {"root": "meshes", "paths": ["*.obj"], "generated": ["gen:cube"]},
                         "pipelines": [{"dictionary": "mhb", "solver": "truncation"}]}, base=tmp_path)
    assert [m.label for m in study.meshes] == ["a", "b", "cube"]
    assert study.meshes[0].identity.startswith("sha256:") and study.meshes[0].identity == study.meshes[1].identity
    os.environ["SF_TEST_MESHES"] = str(folder)
    try:
        again = parse_study({"study": {"task": "compression"}, "meshes": {"root": "$SF_TEST_MESHES", "paths": ["a.obj"]},
                             "pipelines": [{"dictionary": "mhb", "solver": "truncation"}]}, base=Path("/"))
    finally:
        del os.environ["SF_TEST_MESHES"]
    assert again.meshes[0].source == str((folder / "a.obj").resolve())
    problems = problems_of(f"""
        [study]
        task = "compression"
        [meshes]
        root = "{folder}"
        paths = ["a.obj", "a.obj", "*.ply", "notes.txt"]
        [[pipelines]]
        dictionary = "mhb"
        solver = "truncation"
        """, tmp_path)
    assert "listed twice" in problems["meshes"]
    assert "no file matches" in problems["meshes.paths[2]"]
    assert "unsupported mesh format '.txt'" in problems["meshes.paths[3]"]


def test_sweep_modes_seeds_and_repeats(tmp_path):
    base = {"study": {"task": "inpainting", "repeats": 3, "seed": 5}, "meshes": {"generated": ["gen:cube"]},
            "pipelines": [{"params": {"method": "lsm"}}]}
    study = parse_study({**base, "sweep": {"missing": [0.1, 0.2], "channels": ["separate", "joint"]}})
    assert len(study.points) == 4 and study.seeds == (5, 6, 7) and study.n_cells == 12
    zipped = parse_study({**base, "sweep": {"mode": "zip", "missing": [0.1, 0.2], "channels": ["separate", "joint"]}})
    assert [dict(p) for p in zipped.points] == [{"missing": 0.1, "channels": "separate"},
                                                {"missing": 0.2, "channels": "joint"}]
    with pytest.raises(StudyConfigError, match="one length"):
        parse_study({**base, "sweep": {"mode": "zip", "missing": [0.1, 0.2], "channels": ["joint"]}})
    with pytest.raises(StudyConfigError, match="seeds lists 2 seeds"):
        parse_study({**base, "study": {"task": "inpainting", "repeats": 3, "seeds": [1, 2]}})


def test_cell_ids_are_stable_and_follow_what_decides_the_result(tmp_path):
    study = load_study(write(tmp_path / "small.toml", SMALL))
    ids = [c.id for c in expand(study)]
    assert ids == [c.id for c in expand(load_study(tmp_path / "small.toml"))]
    edited = SMALL.replace("ratio = [0.1, 0.3]", "ratio = [0.1, 0.2]")
    changed = [c.id for c in expand(load_study(write(tmp_path / "edited.toml", edited)))]
    kept = set(ids) & set(changed)
    assert len(kept) == 4  # the ratio-0.1 cells keep their results; the others are new
    other = SMALL.replace('name = "KG"', 'name = "Karni-Gotsman"')
    assert set(ids) != {c.id for c in expand(load_study(write(tmp_path / "renamed.toml", other)))}


def test_the_examples_are_valid_studies():
    study = load_study(ROOT / "examples" / "compression.toml")
    assert study.task == "compression" and study.n_cells == 36
    assert [p.name for p in study.pipelines] == ["KG", "S-MP/MHB", "S-OMP/SGW", "S-OMP/SGW+MHB"]
    assert all(m.generated for m in study.meshes)
    shared = ROOT.parent / "shared" / "meshes"
    for name in ("compression-meshes.toml", "inpainting-meshes.toml"):
        if shared.is_dir():
            assert load_study(ROOT / "examples" / name).n_cells >= 4
        else:
            with pytest.raises(StudyConfigError, match="meshes"):
                load_study(ROOT / "examples" / name)


STUB = """
[study]
task = "inpainting"
[meshes]
generated = ["gen:cube"]
[[pipelines]]
name = "LSM"
params = { method = "lsm" }
"""


@pytest.mark.parametrize("name, why", [
    ("..", "the folder above"), (".", "the results folder itself"), ("a/b", "path separator"),
    ("/etc", "path separator"), ("a\\\\b", "path separator"), ("x\\u0000y", "NUL"), ("a\\nb", "control character"),
    ("x" * 300, "longer than a folder name"), ("", "non-empty"), ("C:evil", "absolute"),
])
def test_the_study_name_is_one_plain_folder_name(tmp_path, name, why):
    text = STUB.replace("[study]", f'[study]\nname = "{name}"\nrepets = 1')
    problems = problems_of(text, tmp_path)
    assert why in problems["study.name"] and "give study.name a plain folder name" in problems["study.name"]
    assert "did you mean 'repeats'?" in problems["study.repets"]  # every problem at once


def test_a_study_name_taken_from_the_file_name_is_checked_too(tmp_path):
    with pytest.raises(StudyConfigError) as info:
        load_study(write(tmp_path / "...toml", STUB))  # its stem is ".."
    problem = dict(info.value.problems)["study.name"]
    assert "'..'" in problem and "taken from the study file's name" in problem


def test_a_name_whose_folder_resolves_outside_results_is_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "linked").symlink_to(tmp_path / "elsewhere")
    text = STUB.replace("[study]", '[study]\nname = "linked"')
    problem = problems_of(text, tmp_path)["study.name"]
    assert "outside" in problem and str(tmp_path / "elsewhere") in problem and "run.output" in problem
    assert load_study(tmp_path / "study.toml", output="mine").name == "linked"  # -o DIR: the name is not a folder
    assert load_study(write(tmp_path / "o.toml", text + '[run]\noutput = "mine"\n')).name == "linked"
    assert load_study(write(tmp_path / "plain.toml", STUB.replace("[study]", '[study]\nname = "v1.0"'))).name == "v1.0"


def test_compare_with_a_dotdot_name_writes_nothing_anywhere(tmp_path, monkeypatch, capsys):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    config = write(work / "s.toml", STUB.replace("[study]", '[study]\nname = ".."'))
    before = sorted(p.name for p in tmp_path.rglob("*"))
    assert run_cli("compare", str(config), "--executor", "serial") == 1
    assert "study.name: '..' names the folder above" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # no store, report or figure, here or above


def test_study_files_are_read_as_checked_inputs(tmp_path):
    def problem(path) -> str:
        with pytest.raises(StudyConfigError) as info:
            load_study(path)
        assert len(info.value.problems) == 1 and "\n" not in str(info.value)  # one line, about the file
        return str(info.value)

    assert "is a directory" in problem(tmp_path)
    assert "is a device" in problem("/dev/zero")
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    assert "pipe (FIFO)" in problem(fifo)  # refused, not read: the read would never return
    big = tmp_path / "big.toml"
    with open(big, "wb") as f:
        f.truncate(17 * 2**20)  # sparse: costs no disk
    assert "larger than a study file may be (16 MiB)" in problem(big)
    deep = write(tmp_path / "deep.toml", "a = " + "[" * 5000 + "]" * 5000)
    assert "nested too deeply" in problem(deep)
    assert "no such file" in problem(tmp_path / "absent.toml")


def test_mesh_paths_that_are_not_regular_files_are_problems_not_hangs(tmp_path):
    (tmp_path / "folder.obj").mkdir()
    os.mkfifo(tmp_path / "pipe.obj")
    problems = problems_of(STUB.replace('generated = ["gen:cube"]', 'paths = ["folder.obj", "pipe.obj", "*.obj"]'),
                           tmp_path)
    assert "is a directory" in problems["meshes.paths[0]"]
    assert "pipe (FIFO)" in problems["meshes.paths[1]"]
    assert "meshes.paths[2]" in problems  # the glob finds both: each refused


def test_a_grid_too_large_is_refused_from_its_dimensions_before_it_is_built(tmp_path):
    import time as clock

    start = clock.perf_counter()
    huge = STUB.replace("[study]", "[study]\nrepeats = 1000000000")
    assert "split the study" in problems_of(huge, tmp_path)["study.repeats"]
    values = ", ".join(str(0.01 * (i + 1)) for i in range(99))
    joint, random = ", ".join(['"joint"'] * 99), ", ".join(['"random"'] * 99)
    sweep = STUB + f"[sweep]\nmissing = [{values}]\nchannels = [{joint}]\nregion = [{random}]\n"
    assert "sweep points exceed" in problems_of(sweep, tmp_path)["sweep"]
    assert clock.perf_counter() - start < 10  # nothing of that size was expanded


# --- store --------------------------------------------------------------------------------------


def test_store_appends_durably_and_cuts_a_torn_last_line(tmp_path):
    with ResultsStore(tmp_path).open_for_append() as store:
        store.append({"schema": 1, "cell": "a", "status": "ok", "metrics": {"x": float("nan")}})
        store.append({"schema": 1, "cell": "b", "status": "error"})
    path = tmp_path / "results.jsonl"
    lines = path.read_text().splitlines()
    assert len(lines) == 2 and json.loads(lines[0])["metrics"] == {"x": None}  # strict JSON: NaN is null
    with open(path, "ab") as f:
        f.write(b'{"schema": 1, "cell": "c", "sta')  # killed in the middle of a write
    assert [r["cell"] for r in ResultsStore(tmp_path).records()] == ["a", "b"]
    with pytest.warns(SpecframeWarning, match="unfinished record"):
        store = ResultsStore(tmp_path).open_for_append()
    store.append({"schema": 1, "cell": "c", "status": "ok"})
    store.close()
    assert [r["cell"] for r in ResultsStore(tmp_path).records()] == ["a", "b", "c"]
    assert ResultsStore(tmp_path).finished() == {"a", "b", "c"}
    assert ResultsStore(tmp_path).finished(retry_failed=True) == {"a", "c"}


def test_store_refuses_damage_in_the_middle_a_newer_schema_and_a_second_writer(tmp_path):
    path = tmp_path / "results.jsonl"
    path.write_text('{"schema": 1, "cell": "a"}\nGARBAGE\n{"schema": 1, "cell": "b"}\n')
    with pytest.raises(StoreError, match="line 2"):
        ResultsStore(path).records()
    path.write_text('{"schema": 99, "cell": "a"}\n')
    with pytest.raises(StoreError, match="newer"):
        ResultsStore(path).records()
    path.write_text("")
    first = ResultsStore(path).open_for_append()
    try:
        with pytest.raises(StoreError, match=f"pid {os.getpid()}"):
            ResultsStore(path).open_for_append()
    finally:
        first.close()
    ResultsStore(path).open_for_append().close()  # the lock is released with the writer


def _two_records(folder: Path) -> Path:
    with ResultsStore(folder).open_for_append() as store:
        store.append({"schema": 1, "cell": "a", "status": "ok"})
        store.append({"schema": 1, "cell": "b", "status": "ok"})
    return folder / "results.jsonl"


def test_a_complete_last_record_without_its_newline_is_kept(tmp_path):
    path = _two_records(tmp_path)
    path.write_bytes(path.read_bytes().rstrip(b"\n"))  # e.g. an editor that drops the final newline
    assert [r["cell"] for r in ResultsStore(tmp_path).records()] == ["a", "b"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # nothing to warn about: nothing is lost
        store = ResultsStore(tmp_path).open_for_append()
    store.append({"schema": 1, "cell": "c", "status": "ok"})
    store.close()
    lines = path.read_bytes().split(b"\n")
    assert lines[-1] == b"" and [json.loads(ln)["cell"] for ln in lines[:-1]] == ["a", "b", "c"]


@pytest.mark.parametrize("last", [b"[1, 2]", b"42", b'{"a": 1}', b'{"cell": 7}', b"hello", b'"text"',
                                  b'{"cell": "x", "metrics": "fast"}'])
def test_a_last_line_that_is_not_a_record_is_an_error_and_is_never_deleted(tmp_path, last):
    path = _two_records(tmp_path)
    path.write_bytes(path.read_bytes() + last)  # no final newline, but not the prefix of a record
    before = path.read_bytes()
    with pytest.raises(StoreError, match=r"results\.jsonl, line 3 \(the last\)") as info:
        ResultsStore(tmp_path).open_for_append()
    assert "not a study record" in str(info.value) or "not JSON" in str(info.value)
    assert path.read_bytes() == before
    with pytest.raises(StoreError, match="line 3"):
        ResultsStore(tmp_path).records()


def test_a_damaged_line_with_its_newline_is_an_error_even_at_the_end(tmp_path):
    path = _two_records(tmp_path)
    path.write_bytes(path.read_bytes() + b"GARBAGE\n")  # was taken for a torn line, and deleted
    before = path.read_bytes()
    with pytest.raises(StoreError, match="line 3: not JSON") as info:
        ResultsStore(tmp_path).open_for_append()
    assert "Remove that line" in str(info.value) and path.read_bytes() == before


@pytest.mark.parametrize("torn", [b'{"schema": 1, "cell": "c", "sta', b"{", b"\x00" * 300])
def test_only_an_unparseable_partial_last_line_is_cut_with_a_warning(tmp_path, torn):
    path = _two_records(tmp_path)
    good = path.read_bytes()
    path.write_bytes(good + torn)  # a kill in the middle of a write; zeros after a power loss
    assert [r["cell"] for r in ResultsStore(tmp_path).records()] == ["a", "b"]
    with pytest.warns(SpecframeWarning, match="unfinished record"):
        ResultsStore(tmp_path).open_for_append().close()
    assert path.read_bytes() == good


def test_blank_lines_are_skipped_and_kept(tmp_path):
    path = _two_records(tmp_path)
    path.write_bytes(path.read_bytes().replace(b"\n", b"\n\n", 1) + b"\n")
    before = path.read_bytes()
    assert [r["cell"] for r in ResultsStore(tmp_path).records()] == ["a", "b"]
    ResultsStore(tmp_path).open_for_append().close()
    assert path.read_bytes() == before


@pytest.mark.parametrize("record, field", [
    ({"cell": "a", "metrics": [1]}, "'metrics' must be an object"),
    ({"cell": "a", "metrics": {"x": "1"}}, "metrics['x'] must be a number"),
    ({"cell": "a", "point": "x"}, "'point' must be an object"),
    ({"cell": "a", "mesh": ["m"]}, "'mesh' must be a string"),
    ({"cell": "a", "repeat": "0"}, "'repeat' must be an integer"),
    ({"cell": "a", "error": "boom"}, "'error' must be an object or null"),
    ({"cell": "a", "versions": {"plugins": [1]}}, "'versions.plugins'"),
    ({"cell": "a", "schema": 1.0}, "'schema' must be an integer"),
    ({"cell": "a", "metrics": {"x": 10**400}}, "out of range at metrics.x"),
    ({"cell": "a", "point": {"ratio": 10**30}}, "out of range at point.ratio"),
])
def test_records_of_the_wrong_shape_are_refused_with_their_line_and_field(tmp_path, record, field):
    path = _two_records(tmp_path)
    path.write_bytes(path.read_bytes() + json.dumps(record).encode() + b"\n")
    with pytest.raises(StoreError, match="line 3") as info:
        ResultsStore(tmp_path).records()
    assert field in str(info.value)


def test_a_file_that_is_not_a_store_is_refused_as_such_and_never_edited(tmp_path):
    from specframe.mesh import generators as shapes

    mesh = tmp_path / "cube.obj"
    shapes.from_spec("gen:cube").save(mesh)
    before = mesh.read_bytes()
    for store in (ResultsStore(mesh), ResultsStore(write(tmp_path / "other.jsonl", '{"a": 1}\n{"b": 2}\n'))):
        with pytest.raises(StoreError) as info:
            store.records()
        message = str(info.value)
        assert "not a specframe results store" in message and "expected a results folder or results.jsonl " \
               "written by specframe compare" in message
        assert "Remove" not in message and "line 1 is not" in message
    mesh.with_name("results.jsonl").write_bytes(before)  # a mesh saved under the store's name
    with pytest.raises(StoreError, match="not a specframe results store"):
        ResultsStore(tmp_path).open_for_append()
    assert mesh.with_name("results.jsonl").read_bytes() == before


def test_a_store_is_never_written_through_a_symbolic_link(tmp_path):
    target = tmp_path / "victim.txt"
    target.write_text("keep me")
    for name in ("results.jsonl", "results.jsonl.lock"):
        folder = tmp_path / name.replace(".", "_")
        folder.mkdir()
        (folder / name).symlink_to(target)
        with pytest.raises(StoreError, match="symbolic link"):
            ResultsStore(folder).open_for_append()
    assert target.read_text() == "keep me"


# --- runner -------------------------------------------------------------------------------------


def test_serial_run_records_every_cell_once_and_a_rerun_skips_them(tmp_path):
    study = load_study(write(tmp_path / "small.toml", SMALL))
    summary = run_study(study, tmp_path / "out", executor="serial", progress=False)
    assert (summary.ok, summary.failed, summary.skipped) == (8, 0, 0)
    records = ResultsStore(tmp_path / "out").records()
    assert sorted(r["cell"] for r in records) == sorted(c.id for c in expand(study))
    record = records[0]
    assert record["status"] == "ok" and record["config_hash"] == study.config_hash
    assert set(record["metrics"]) == set(registry.get("task", "compression").metrics)
    assert record["versions"]["specframe"] and "dictionary:mhb" in record["versions"]["plugins"] \
        or "dictionary:sgw_mhb" in record["versions"]["plugins"]
    assert record["versions"]["plugins"]["task:compression"].startswith("specframe-compression ")
    again = run_study(study, tmp_path / "out", executor="serial", progress=False)
    assert (again.ok, again.skipped) == (0, 8) and len(ResultsStore(tmp_path / "out").records()) == 8


def test_a_failing_cell_is_recorded_and_the_study_goes_on(tmp_path):
    from specframe.mesh import generators as shapes

    shapes.from_spec("gen:icosphere:subdivisions=1").save(tmp_path / "good.obj")
    (tmp_path / "broken.obj").write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")  # face points at a missing vertex
    text = """
        [study]
        task = "inpainting"
        [meshes]
        paths = ["good.obj", "broken.obj"]
        [[pipelines]]
        name = "LSM"
        params = { method = "lsm" }
        """
    study = load_study(write(tmp_path / "s.toml", text))
    summary = run_study(study, tmp_path / "out", executor="serial", progress=False)
    assert (summary.ok, summary.failed) == (1, 1)
    failed = [r for r in ResultsStore(tmp_path / "out").records() if r["status"] == "error"][0]
    assert failed["mesh"] == "broken" and failed["error"]["type"] and "Traceback" in failed["error"]["traceback"]
    assert "broken" in summary.failures[0]
    skipped = run_study(study, tmp_path / "out", executor="serial", progress=False)
    assert skipped.ok + skipped.failed == 0
    retried = run_study(study, tmp_path / "out", executor="serial", retry_failed=True, progress=False)
    assert (retried.ok, retried.failed) == (0, 1)
    assert len(ResultsStore(tmp_path / "out").records()) == 3  # records are appended, never rewritten


class _MeanEdge(Task):
    """A third party's task: the mean edge length, times a parameter (fails when asked to)."""

    name = "mean_edge_test"
    summary = "mean edge length (a test task)"
    metrics = ("mean_edge",)
    curves = (Curve("scale", "mean_edge"),)
    tags = {"uses_pipeline": False}

    def __init__(self, scale: float = 1.0, fail: bool = False):
        self.scale = scale
        self.fail = fail

    def run(self, mesh, *, dictionary=None, solver=None, dictionary_params=None, solver_params=None, seed=0):
        if self.fail:
            raise RuntimeError("asked to fail")
        E = mesh.edges
        value = float(np.linalg.norm(mesh.vertices[E[:, 0]] - mesh.vertices[E[:, 1]], axis=1).mean())
        return TaskResult({"mean_edge": self.scale * value}, {"seconds": 0.0})


def test_a_plugin_task_runs_in_a_study_and_passes_conformance():
    from specframe.testing import check_component

    check_component(_MeanEdge)
    registry.register("task", _MeanEdge, replace=True)
    try:
        study = parse_study({"study": {"task": "mean_edge_test"}, "meshes": {"generated": ["gen:cube"]},
                             "pipelines": [{"name": "plain"}, {"name": "broken", "params": {"fail": True}}],
                             "sweep": {"scale": [1.0, 2.0]}})
        records = [run_cell(payload(c, study, core_share=None, worker_cache="shared")) for c in expand(study)]
    finally:
        registry.registry_for("task").unregister("mean_edge_test")
    ok = sorted(r["metrics"]["mean_edge"] for r in records if r["status"] == "ok")
    assert len(ok) == 2 and ok[1] == pytest.approx(2 * ok[0])
    assert [r["error"]["message"] for r in records if r["status"] == "error"] == ["asked to fail"] * 2


def test_inpainting_study_with_repeats_gives_mean_and_std(tmp_path):
    from specframe.studies.report import summarize

    study = parse_study({"study": {"task": "inpainting", "repeats": 2},
                         "meshes": {"generated": ["gen:bumpy_sphere:subdivisions=2"]},
                         "pipelines": [{"name": "LSM", "params": {"method": "lsm"}},
                                       {"name": "thin plate", "params": {"method": "thin_plate"}}],
                         "sweep": {"missing": [0.1, 0.3]}})
    run_study(study, tmp_path, executor="serial", progress=False)
    rows = summarize(ResultsStore(tmp_path).records(), ["rmse"])
    assert len(rows) == 4 and all(r.n == 2 and r.std["rmse"] > 0 for r in rows)  # two seeds, two masks


def _records_by_cell(folder: Path) -> dict[str, dict]:
    out = {}
    for r in ResultsStore(folder).records():
        assert r["cell"] not in out, f"cell {r['cell']} recorded twice"
        out[r["cell"]] = r
    return out


def wait_for_records(process: subprocess.Popen, store: Path, count: int, timeout: float = 120.0) -> None:
    """Return once ``store`` holds ``count`` records (or the process ended, or ``timeout`` passed)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and process.poll() is None:
        if store.exists() and store.read_bytes().count(b"\n") >= count:
            return
        time.sleep(0.01)


KILL_STUDY = """
[study]
name = "killed"
task = "compression"
[meshes]
generated = [{ shape = "bumpy_sphere", subdivisions = 4, label = "bumpy" }]
[params]
patch_size = 500
hausdorff = false
[[pipelines]]
name = "S-OMP/SGW+MHB"
dictionary = "sgw_mhb"
solver = "somp"
[sweep]
ratio = [0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4]
"""


@pytest.mark.slow
def test_kill_9_mid_run_then_rerun_gives_one_record_per_cell_and_the_same_metrics(tmp_path):
    config = write(tmp_path / "killed.toml", KILL_STUDY)
    study = load_study(config)
    reference = run_study(study, tmp_path / "reference", executor="serial", progress=False)
    assert reference.ok == study.n_cells == 8
    out = tmp_path / "out"
    command = [sys.executable, "-m", "specframe", "compare", str(config), "-o", str(out), "--executor", "processes",
               "--jobs", "2", "--no-report"]
    process = subprocess.Popen(command, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    wait_for_records(process, out / "results.jsonl", 2)
    os.killpg(process.pid, signal.SIGKILL)  # the runner and its workers, at once
    process.wait()
    process.stderr.close()
    partial = len(ResultsStore(out).records())
    assert 2 <= partial < 8, f"the kill should land mid-run ({partial} of 8 cells recorded)"
    resumed = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{partial} already in the store" in resumed.stdout
    got, want = _records_by_cell(out), _records_by_cell(tmp_path / "reference")
    assert set(got) == set(want)
    for cell, record in want.items():
        assert got[cell]["status"] == "ok"
        assert got[cell]["metrics"] == record["metrics"], f"cell {cell} differs from the uninterrupted run"


def _live_processes(session: int | None = None) -> dict[int, str]:
    """``pid -> command line`` of the live (not zombie) processes, of one session when given
    (psutil when installed, else /proc)."""
    try:
        import psutil
    except ImportError:
        psutil = None
    found = {}
    if psutil is not None:
        for proc in psutil.process_iter(["pid", "status", "cmdline"]):
            try:
                if proc.info["status"] in (psutil.STATUS_ZOMBIE, psutil.STATUS_DEAD):
                    continue
                if session is None or os.getsid(proc.pid) == session:
                    found[proc.pid] = " ".join(proc.info["cmdline"] or [])
            except (psutil.Error, OSError):
                continue
        return found
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            text = (entry / "stat").read_text()
            state, _ppid, _pgrp, sid = text[text.rindex(")") + 2:].split()[:4]
            if state in "ZX" or (session is not None and int(sid) != session):
                continue
            found[int(entry.name)] = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except (OSError, ValueError):
            continue
    return found


def _gone(pids, timeout: float) -> dict[int, str]:
    """Wait up to ``timeout`` seconds for the processes ``pids`` to end; those still alive."""
    deadline = time.monotonic() + timeout
    while True:
        alive = {p: c for p, c in _live_processes().items() if p in pids}
        if not alive or time.monotonic() > deadline:
            return alive
        time.sleep(0.05)


@pytest.mark.slow
def test_kill_9_of_the_driver_alone_leaves_no_worker_and_no_resource_tracker(tmp_path):
    config = write(tmp_path / "killed.toml", KILL_STUDY)
    out = tmp_path / "out"
    command = [sys.executable, "-m", "specframe", "compare", str(config), "-o", str(out), "--jobs", "2", "--no-report"]
    process = subprocess.Popen(command, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_for_records(process, out / "results.jsonl", 1)
        assert process.poll() is None, "the study ended before the kill"
        members = _live_processes(session=process.pid)
        workers = {p: c for p, c in members.items() if "multiprocessing" in c}
        assert sum("spawn_main" in c for c in workers.values()) == 2, members
        os.kill(process.pid, signal.SIGKILL)  # the driver only, as `kill -9 PID` or the OOM killer does
        process.wait()
        left = _gone(set(members), timeout=10)
        assert not left, f"alive 10 s after the driver was killed: {left}"
    finally:
        try:
            os.killpg(process.pid, signal.SIGKILL)  # whatever is left of the group, should the test fail
        except (ProcessLookupError, PermissionError):
            pass


_ORPHAN = """
import sys, time
from specframe.studies import executors
if sys.argv[2] == "watchdog":
    executors._parent_death_signal = lambda *a: False  # as on a platform without prctl
executors.exit_with_parent(int(sys.argv[1]), 0.05 if sys.argv[2] == "watchdog" else 3600)
print("ready", flush=True)
time.sleep(120)
"""

_PARENT = """
import os, subprocess, sys, time
child = subprocess.Popen([sys.executable, "-c", sys.argv[1], str(os.getpid()), sys.argv[2]])
print(child.pid, flush=True)
time.sleep(120)
"""


@pytest.mark.parametrize("how", ["prctl", "watchdog"])
def test_a_worker_exits_when_its_parent_dies(how):
    if how == "prctl" and not sys.platform.startswith("linux"):
        pytest.skip("PR_SET_PDEATHSIG is Linux's")
    parent = subprocess.Popen([sys.executable, "-c", _PARENT, _ORPHAN, how], stdout=subprocess.PIPE, text=True,
                              start_new_session=True)
    try:
        child = int(parent.stdout.readline())
        assert parent.stdout.readline().strip() == "ready"  # the child has armed its exit
        parent.kill()
        parent.wait()
        assert not _gone({child}, timeout=5), f"the orphan ({how}) outlived its parent"
    finally:
        parent.stdout.close()
        try:
            os.killpg(parent.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass


@pytest.mark.slow
def test_dask_local_cluster_runs_a_study_through_the_same_code_path(tmp_path):
    distributed = pytest.importorskip("distributed")
    study = load_study(write(tmp_path / "small.toml", SMALL))
    run_study(study, tmp_path / "reference", executor="serial", progress=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        summary = run_study(study, tmp_path / "dask", executor="dask", scheduler=cluster.scheduler_address,
                            worker_cache="local", progress=False)
    assert (summary.ok, summary.failed) == (8, 0) and "Dask at tcp://127.0.0.1" in summary.executor
    got, want = _records_by_cell(tmp_path / "dask"), _records_by_cell(tmp_path / "reference")
    assert {c: r["metrics"] for c, r in got.items()} == {c: r["metrics"] for c, r in want.items()}
    assert {r["pid"] for r in got.values()} != {os.getpid()}  # ran in the worker process
    assert {r["blas_threads"] for r in got.values()} == {1}  # the library's policy, as in every executor


def test_a_cells_blas_threads_are_the_policy_within_its_share_of_the_cores(monkeypatch):
    from specframe._util import threads
    from specframe.studies.runner import cell_blas_threads

    monkeypatch.delenv(threads.ENV, raising=False)
    assert [cell_blas_threads(s) for s in (None, 1, 4)] == [1, 1, 1]  # default: one thread everywhere
    monkeypatch.setenv(threads.ENV, "all")
    assert [cell_blas_threads(s) for s in (None, 1, 4)] == [None, 1, 4]  # no policy: the share decides
    monkeypatch.setenv(threads.ENV, "3")
    assert [cell_blas_threads(s) for s in (None, 1, 4)] == [3, 1, 3]


def test_dask_executor_errors_are_clear():
    from specframe.errors import ParameterError
    from specframe.studies.executors import start_workers

    with pytest.raises(ParameterError, match="--scheduler"):
        start_workers("dask", scheduler=None)
    pytest.importorskip("distributed")
    with pytest.raises(ParameterError, match="cannot reach the Dask scheduler"):
        start_workers("dask", scheduler="tcp://127.0.0.1:9", connect_timeout=1.0)


# --- command line -------------------------------------------------------------------------------


def run_cli(*args: str, cwd: Path | None = None):
    from specframe.cli import main

    return main(list(args))


def test_compare_dry_run_prints_the_grid_and_its_size(tmp_path, capsys):
    config = write(tmp_path / "small.toml", SMALL)
    assert run_cli("compare", str(config), "--dry-run", "-o", str(tmp_path / "out")) == 0
    out = capsys.readouterr().out
    assert "8 cells = 2 meshes × 2 pipelines × 2 sweep points × 1 repeat" in out
    assert out.count("to run") == 8
    assert not (tmp_path / "out").exists()  # nothing run, nothing written
    assert run_cli("compare", str(config), "--dry-run", "--json") == 0
    data = json.loads(capsys.readouterr().out)
    assert data["cells"] == 8 and len(data["grid"]) == 8


def test_compare_runs_reports_and_report_rebuilds(tmp_path, capsys):
    config = write(tmp_path / "small.toml", SMALL)
    out = tmp_path / "out"
    assert run_cli("compare", str(config), "-o", str(out), "--executor", "serial") == 0
    text = capsys.readouterr().out
    assert "small: 8 cells — 8 done now, 0 already in the store, 0 failed" in text
    assert "S-OMP/SGW+MHB" in text and "combined_error" in text
    for name in ("table.csv", "table.md", "report.html", "times.png", "curve-0-bpv-combined_error.png"):
        assert (out / name).is_file(), name
    import csv

    lines = (out / "results.jsonl").read_text().splitlines(keepends=True)
    (out / "results.jsonl").write_text("".join(reversed(lines)))  # as if the cells had finished backwards
    assert run_cli("compare", str(config), "-o", str(out), "--executor", "serial") == 0
    assert "0 done now, 8 already in the store" in capsys.readouterr().out
    with open(out / "table.csv", newline="") as f:
        rows = [(r["mesh"], r["pipeline"], float(r["ratio"])) for r in csv.DictReader(f)]
    assert rows == [(m, p, r) for m in ("icosphere:subdivisions=2", "torus") for p in ("KG", "S-OMP/SGW+MHB")
                    for r in (0.1, 0.3)]  # the study's order, whatever order the cells finished in
    (out / "report.html").unlink()
    assert run_cli("report", str(out), "-o", str(tmp_path / "again")) == 0
    assert (tmp_path / "again" / "report.html").is_file()
    with open(tmp_path / "again" / "table.csv", newline="") as f:  # without the study file: the records' index
        assert [(r["mesh"], r["pipeline"], float(r["ratio"])) for r in csv.DictReader(f)] == rows
    assert run_cli("report", str(tmp_path / "nothing")) == 1
    assert "no results store" in capsys.readouterr().err


def test_compare_with_a_bad_config_lists_the_problems_and_runs_nothing(tmp_path, capsys):
    config = write(tmp_path / "bad.toml", SMALL.replace('solver = "somp"', 'solver = "sompp"'))
    assert run_cli("compare", str(config), "-o", str(tmp_path / "out")) == 1
    err = capsys.readouterr().err
    assert "pipelines[1].solver" in err and "did you mean 'somp'?" in err and "nothing was run" in err
    assert not (tmp_path / "out").exists()


ROOT_USER = hasattr(os, "geteuid") and os.geteuid() == 0


def test_compare_refuses_an_output_folder_it_cannot_use_before_any_work(tmp_path, capsys, monkeypatch):
    from specframe.studies import runner

    monkeypatch.setattr(runner, "start_workers", lambda *a, **k: pytest.fail("a cell was about to run"))
    config = write(tmp_path / "s.toml", STUB)
    afile = write(tmp_path / "afile", "mine")
    (tmp_path / "store_dir" / "results.jsonl").mkdir(parents=True)
    (tmp_path / "report_dir" / "report.html").mkdir(parents=True)
    cases = {
        str(afile): "afile: is a file, not a folder",
        str(afile / "sub"): "cannot be created: " + str(afile) + " is a file",
        str(tmp_path / "store_dir"): "results.jsonl: is a directory, not a file",
        str(tmp_path / "report_dir"): "report.html: is a directory, not a file",
    }
    for output, message in cases.items():
        assert run_cli("compare", str(config), "-o", output) == 1, output
        err = capsys.readouterr().err
        assert message in err and "choose another" in err and "internal error" not in err, err
    assert afile.read_text() == "mine"
    assert run_cli("compare", str(config), "-o", str(tmp_path / "store_dir"), "--dry-run") == 1  # cannot be read
    assert "results.jsonl: is a directory" in capsys.readouterr().err
    assert not (tmp_path / "report_dir" / "results.jsonl").exists()  # refused before the store was opened


@pytest.mark.skipif(ROOT_USER, reason="the superuser writes into read-only folders")
def test_compare_refuses_a_read_only_output_folder_before_any_work(tmp_path, capsys):
    config = write(tmp_path / "s.toml", STUB)
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        assert run_cli("compare", str(config), "-o", str(locked), "--executor", "serial") == 1
        assert "is not writable" in capsys.readouterr().err
        assert run_cli("compare", str(config), "-o", str(locked / "sub"), "--executor", "serial") == 1
        assert "cannot be created" in capsys.readouterr().err
    finally:
        locked.chmod(0o755)
    assert list(locked.iterdir()) == []


def test_report_says_what_it_expected_of_anything_that_is_not_a_store(tmp_path, capsys):
    from specframe.mesh import generators as shapes

    mesh = tmp_path / "cube.obj"
    shapes.from_spec("gen:cube").save(mesh)
    (tmp_path / "empty").mkdir()
    fifo = tmp_path / "fifo.jsonl"
    os.mkfifo(fifo)
    for target in (mesh, write(tmp_path / "notes.txt", "hello\n"), tmp_path / "empty", fifo):
        assert run_cli("report", str(target)) == 1, target
        err = capsys.readouterr().err
        assert "not a specframe results store" in err and "expected a results folder or results.jsonl written " \
               "by specframe compare" in err, err
        assert "Remove" not in err and "line 1 of" not in err
    assert not (tmp_path / "report.html").exists()


def test_report_refuses_an_output_folder_it_cannot_use(tmp_path, capsys):
    study = load_study(write(tmp_path / "s.toml", STUB))
    run_study(study, tmp_path / "out", executor="serial", progress=False)
    afile = write(tmp_path / "afile", "mine")
    assert run_cli("report", str(tmp_path / "out"), "-o", str(afile)) == 1
    assert "is a file, not a folder" in capsys.readouterr().err and afile.read_text() == "mine"
    (tmp_path / "rep" / "table.csv").mkdir(parents=True)
    assert run_cli("report", str(tmp_path / "out"), "-o", str(tmp_path / "rep")) == 1
    assert "table.csv: is a directory" in capsys.readouterr().err
    assert not (tmp_path / "rep" / "report.html").exists()


def test_a_figure_of_values_beyond_plotting_range_does_not_stop_the_report(tmp_path, capsys):
    study = load_study(write(tmp_path / "s.toml", STUB))
    run_study(study, tmp_path / "out", executor="serial", progress=False)
    path = tmp_path / "out" / "results.jsonl"
    record = json.loads(path.read_text())
    record["metrics"]["rmse"], record["timings"]["seconds"] = 1e308, 1e308
    path.write_text(json.dumps(record) + "\n")
    assert run_cli("report", str(tmp_path / "out")) == 0
    assert (tmp_path / "out" / "report.html").is_file()


def test_the_task_example_of_the_plugin_guide_works(tmp_path):
    import importlib.util
    import re

    from specframe.mesh import generators as shapes
    from specframe.testing import check_component

    text = (ROOT / "docs" / "plugins.md").read_text()
    code = re.search(r"```python\n(import numpy as np\nfrom specframe.plugin.interfaces import Curve.*?)```", text, re.S)
    module_path = write(tmp_path / "guide_task.py", code.group(1))  # the guide's own code, as a module
    spec = importlib.util.spec_from_file_location("guide_task", module_path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    check_component(module.SpectralGap)
    assert module.SpectralGap().run(shapes.from_spec("gen:torus")).metrics["lambda2"] > 0


class _BreakingExecutor:
    """Stands in for a process pool whose worker dies while running the cells in ``poison``."""

    def __init__(self, poison: set[str], log: list[str], error: type[Exception] | None = None):
        self.poison, self.log, self.error = poison, log, error

    def submit(self, fn, *args):
        import concurrent.futures as cf
        from concurrent.futures.process import BrokenProcessPool

        future = cf.Future()
        job = args[-1]
        self.log.append(job["cell"])
        if job["cell"] in self.poison:
            future.set_exception((self.error or BrokenProcessPool)("a worker died"))
        else:
            future.set_result(fn(*args))
        return future

    def shutdown(self, wait=True, cancel_futures=False):
        pass


@pytest.mark.parametrize("always", [False, True])
def test_a_dead_worker_restarts_the_pool_and_its_cell_is_retried_once(tmp_path, monkeypatch, always):
    from specframe.studies import runner
    from specframe.studies.executors import Workers

    study = load_study(write(tmp_path / "small.toml", SMALL))
    victim = expand(study)[3].id
    log: list[str] = []
    pools = []

    def fake_start(executor, *, jobs=None, scheduler=None, connect_timeout=20.0):
        # the first pool loses a worker on the victim; a restarted one too when ``always``
        poison = {victim} if always or not pools else set()
        pools.append(poison)
        return Workers(_BreakingExecutor(poison, log), 2, "a test pool")

    monkeypatch.setattr(runner, "start_workers", fake_start)
    summary = run_study(study, tmp_path / "out", executor="processes", progress=False)
    records = _records_by_cell(tmp_path / "out")
    assert set(records) == {c.id for c in expand(study)}  # one record per cell, none lost
    assert log.count(victim) == 2  # tried, then retried once
    if always:
        assert (summary.ok, summary.failed) == (7, 1)
        assert "worker process died" in records[victim]["error"]["message"]
    else:
        assert (summary.ok, summary.failed) == (8, 0)


def test_an_executor_failure_is_recorded_for_its_cell_and_the_rest_goes_on(tmp_path, monkeypatch):
    from specframe.studies import runner
    from specframe.studies.executors import Workers

    study = load_study(write(tmp_path / "small.toml", SMALL))
    victim = expand(study)[5].id
    log: list[str] = []
    monkeypatch.setattr(runner, "start_workers", lambda executor, **kw: Workers(
        _BreakingExecutor({victim}, log, error=ConnectionError), 2, "a test pool"))
    summary = run_study(study, tmp_path / "out", executor="dask", progress=False)
    assert (summary.ok, summary.failed) == (7, 1) and log.count(victim) == 1
    error = _records_by_cell(tmp_path / "out")[victim]["error"]
    assert error["type"] == "ConnectionError" and "the dask executor could not run this cell" in error["message"]


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_keeps_the_finished_cells_and_says_how_to_resume(tmp_path):
    config = write(tmp_path / "killed.toml", KILL_STUDY)
    out = tmp_path / "out"
    command = [sys.executable, "-m", "specframe", "compare", str(config), "-o", str(out), "--jobs", "2"]
    process = subprocess.Popen(command, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    wait_for_records(process, out / "results.jsonl", 2)
    os.killpg(process.pid, signal.SIGINT)  # Ctrl-C reaches the runner and its workers
    stdout, stderr = process.communicate(timeout=120)
    recorded = len(ResultsStore(out).records())
    assert recorded < 8, "the interrupt should land mid-run"
    assert process.returncode == 130 and "interrupted:" in stdout and "run the same command again" in stdout
    assert "Traceback" not in stderr, stderr
    resumed = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0 and f"{recorded} already in the store" in resumed.stdout
    assert len(_records_by_cell(out)) == 8


def test_ctrl_c_leaves_an_idle_worker_quiet_and_interrupts_a_running_cell():
    """An idle worker interrupted in the pool's wait printed a traceback of the pool's internals."""
    from specframe.studies import executors

    executors._running = False
    assert executors._interrupt_if_running(signal.SIGINT, None) is None
    with pytest.raises(KeyboardInterrupt):
        executors.run_in_worker(executors._interrupt_if_running, signal.SIGINT, None)
    assert executors._running is False

    import multiprocessing

    pool = cf.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                                  initializer=executors.exit_with_parent, initargs=(os.getpid(),))
    try:
        pid = pool.submit(os.getpid).result(timeout=60)
        os.kill(pid, signal.SIGINT)  # the worker is idle now
        time.sleep(0.5)
        assert pool.submit(os.getpid).result(timeout=60) == pid, "the idle worker did not survive Ctrl-C"
    finally:
        pool.shutdown()
