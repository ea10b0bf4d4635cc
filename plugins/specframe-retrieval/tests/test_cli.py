"""``specframe index`` and ``specframe query`` (in this process, where the test descriptor is registered), their
output, their refusals, and one run of the real command line on a corrupt index."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest


def _helpers():
    import importlib.util

    spec = importlib.util.spec_from_file_location("retrieval_test_helpers", Path(__file__).with_name("test_index.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def collection(tmp_path):
    """The labelled test collection, with ``test_box`` registered."""
    from specframe.plugin.registry import refresh, register

    helpers = _helpers()
    register("shape_descriptor", helpers.BoxDescriptor, replace=True)
    yield helpers.write_collection(tmp_path / "shapes")
    refresh()


def _run(capsys, *argv):
    from specframe.cli.main import main

    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_a_query_returns_itself_first_at_distance_zero(collection, tmp_path, capsys):
    index = tmp_path / "i.h5"
    code, out, err = _run(capsys, "index", *collection, "-o", index, "--descriptor", "test_box")
    assert code == 0, err
    assert f"{index}: 9 meshes, descriptor test_box (d = 4): 9 added, 0 replaced, 0 unchanged, 0 failed" in out
    code, out, err = _run(capsys, "query", index, collection[4], "--top", 3, "--json")
    assert code == 0, err
    data = json.loads(out)
    assert list(data) == ["queries"] and len(data["queries"]) == 1
    query = data["queries"][0]
    assert list(query) == ["query", "results"] and query["query"] == collection[4]
    assert all(list(r) == ["rank", "mesh", "distance"] for r in query["results"])
    assert [r["rank"] for r in query["results"]] == [1, 2, 3]
    assert query["results"][0] == {"rank": 1, "mesh": collection[4], "distance": 0.0}
    assert {Path(r["mesh"]).parent.name for r in query["results"]} == {"torus"}
    code, out, _ = _run(capsys, "query", index, collection[4], "--top", 2)
    assert code == 0 and f"1. {collection[4]}  0" in out


def test_query_all_excludes_each_mesh_itself_and_draws_the_figures(collection, tmp_path, capsys):
    index = tmp_path / "i.h5"
    assert _run(capsys, "index", *collection, "-o", index, "--descriptor", "test_box", "--jobs", 2)[0] == 0
    code, out, err = _run(capsys, "query", index, "--all", "--top", 8, "--json", "--figures", tmp_path / "fig")
    assert code == 0, err
    queries = json.loads(out)["queries"]
    assert [q["query"] for q in queries] == collection
    for q in queries:
        meshes = [r["mesh"] for r in q["results"]]
        assert q["query"] not in meshes and len(meshes) == 8
        assert {Path(m).parent.name for m in meshes[:2]} == {Path(q["query"]).parent.name}
    assert "NN 1.0000" in err and (tmp_path / "fig" / "pr.png").read_bytes()[:4] == b"\x89PNG"
    code, out, _ = _run(capsys, "query", index, "--all", "--top", 1, "--figures", tmp_path / "fig")
    assert code == 0 and "mAP 1.0000" in out and "wrote" in out


def test_appending_and_mismatches_through_the_command(collection, tmp_path, capsys):
    index = tmp_path / "i.h5"
    assert _run(capsys, "index", *collection[:5], "-o", index, "--descriptor", "test_box")[0] == 0
    code, out, _ = _run(capsys, "index", *collection[3:], "-o", index, "--json")
    data = json.loads(out)
    assert code == 0 and data["n_meshes"] == 9 and data["unchanged"] == collection[3:5]
    assert data["added"] == collection[5:] and data["descriptor_params"] == {"scale": 1.0, "vocabulary": None}
    code, _, err = _run(capsys, "index", collection[0], "-o", index, "--descriptor", "test_box",
                        "--descriptor-param", "scale=2")
    assert code == 1 and "descriptor parameter 'scale': the index has 1.0, the request 2" in err
    code, out, _ = _run(capsys, "index", collection[0], "-o", tmp_path / "new.h5", "--json")  # default: bow
    assert code == 0 and json.loads(out)["descriptor"] == "bow"
    code, _, err = _run(capsys, "query", index, collection[0], "--all")
    assert code == 1 and "not both" in err


def test_a_corrupt_index_is_one_error_line_from_the_real_command(tmp_path):
    bad = tmp_path / "index.h5"
    bad.write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(range(256)) * 8)
    run = subprocess.run([sys.executable, "-m", "specframe", "query", str(bad), "--all"], capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 1 and "Traceback" not in run.stderr
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("specframe: error: ") and str(bad) in lines[0]


def test_help_teaches_with_examples(capsys):
    from specframe.cli.main import main

    for command, example in (("index", "specframe index shapes/*/*.ply -o index.h5 --descriptor shapedna"),
                             ("query", "specframe query index.h5 --all"), ("vocabulary", "-o vocab.h5")):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        assert example in capsys.readouterr().out


def test_the_vocabulary_command_writes_a_file_that_loads(tmp_path, capsys):
    Vocabulary = pytest.importorskip("specframe_retrieval.vocabulary").Vocabulary
    out = tmp_path / "vocab.h5"
    meshes = ["gen:icosphere:subdivisions=1", "gen:torus:major_sections=12,minor_sections=6", str(tmp_path / "no.ply")]
    code, text, err = _run(capsys, "vocabulary", *meshes, "-o", out, "--words", 4, "--eigenvectors", 12, "--samples", 100,
                           "--json")
    assert code == 0, err
    data = json.loads(text)
    assert data["words"] == 4 and data["trained_on"] == 2 and [f["mesh"] for f in data["failed"]] == [str(tmp_path / "no.ply")]
    assert Vocabulary.load(out).digest == data["digest"]
    code, _, err = _run(capsys, "vocabulary", "gen:torus", "-o", tmp_path / "v.txt")
    assert code == 1 and "must be a .h5 file" in err
