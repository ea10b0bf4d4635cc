"""``specframe compress`` / ``specframe decompress`` from the command line."""

from __future__ import annotations

import json

import pytest

from specframe import Mesh
from specframe.cli import main

SHAPE = "gen:bumpy_sphere:subdivisions=2"


def test_compress_then_decompress_with_json_report_error_map_and_render(tmp_path, capsys):
    out = tmp_path / "s.sfc"
    code = main(["compress", SHAPE, "-o", str(out), "--ratio", "0.3", "--patch-size", "80", "--json",
                 "--error-map", str(tmp_path / "err.ply"), "--render", str(tmp_path / "err.png")])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    for key in ("ratio", "file_bytes", "geometry_bpv", "connectivity_bpv", "geometric_error", "differential_error",
                "combined_error", "rms_error", "hausdorff_distance", "seconds"):
        assert key in report
    assert report["file_bytes"] == out.stat().st_size
    assert (tmp_path / "err.ply").stat().st_size > 0
    assert (tmp_path / "err.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["decompress", str(out), "-o", str(tmp_path / "d.obj")]) == 0
    decoded = Mesh.load(tmp_path / "d.obj")
    assert decoded.n_vertices == report["n_vertices"]


def test_compress_with_pipeline_parameters_and_a_text_report(tmp_path, capsys):
    out = tmp_path / "s.sfc"
    assert main(["compress", SHAPE, "-o", str(out), "--dictionary", "sgw", "--solver", "sormp",
                 "--dictionary-param", "n_scales=3", "--solver-param", 'correlation_dtype="float32"',
                 "--smoothing", "0", "--report", "--no-hausdorff"]) == 0
    text = capsys.readouterr().out
    assert "sormp+sgw" in text and "bpv" in text and "smoothing filter α = 0" in text


@pytest.mark.parametrize("argv,message", [
    (["--ratio", "1.5"], "ratio"),
    (["--dictionary-param", "n_scales"], "KEY=VALUE"),
    (["--smoothing", "strong"], "smoothing"),
    (["--dictionary", "mhb", "--dictionary-param", "laplacian=cotangent"], "connectivity"),
    (["--bpv", "-3"], "bpv must be a positive number"),
    (["--max-error", "0"], "max_error must be a positive number"),
    (["--bpv", "8", "--max-error", "0.01"], "give one target"),
    (["--pipeline", "sormp+sgw"], "did you mean"),
    (["--pipeline", "kg", "--solver", "somp"], "--pipeline names a whole pipeline"),
])
def test_bad_options_give_one_clear_line(tmp_path, capsys, argv, message):
    assert main(["compress", SHAPE, "-o", str(tmp_path / "x.sfc"), *argv]) == 1
    err = capsys.readouterr().err
    assert err.startswith("specframe: error:") and message in err and "Traceback" not in err
    assert not (tmp_path / "x.sfc").exists()


def test_decompress_a_file_that_is_not_compressed(tmp_path, capsys):
    bad = tmp_path / "bad.sfc"
    bad.write_bytes(b"hello world, not a mesh" * 3)
    assert main(["decompress", str(bad), "-o", str(tmp_path / "d.obj")]) == 1
    assert "not a specframe compressed mesh" in capsys.readouterr().err


def test_help_teaches_the_pipelines(capsys):
    with pytest.raises(SystemExit):
        main(["compress", "--help"])
    text = capsys.readouterr().out
    assert "Karni-Gotsman" in text and "--ratio" in text and "--jobs" in text and "bpv" in text
    assert "--max-error" in text and "--keep-order" in text and "--pipeline" in text and "traversal" in text


BIG = "gen:bumpy_sphere:subdivisions=3"


def test_bpv_max_error_and_keep_order_targets(tmp_path, capsys):
    import numpy as np

    out = tmp_path / "b.sfc"
    assert main(["compress", BIG, "-o", str(out), "--bpv", "24", "--patch-size", "200", "--json",
                 "--no-hausdorff"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["bpv"] <= 24.0 and report["target"] == "bpv=24"
    assert set(report["section_bytes"]) >= {"connectivity", "labels", "modes", "supports", "coefficients", "residual"}
    assert sum(report["section_bytes"].values()) == report["file_bytes"] == out.stat().st_size
    assert main(["compress", BIG, "-o", str(out), "--max-error", "0.003", "--patch-size", "200", "--json",
                 "--no-hausdorff"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["max_vertex_error"] <= 0.003 and report["smoothing"] == 0.0
    assert main(["compress", BIG, "-o", str(out), "--keep-order", "--pipeline", "kg", "--patch-size", "200",
                 "--json", "--no-hausdorff"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["vertex_order"] == "input" and report["pipeline"] == "truncation+mhb"
    assert main(["decompress", str(out), "-o", str(tmp_path / "d.ply")]) == 0
    from specframe.plugin.hooks import load_mesh

    decoded, original = Mesh.load(tmp_path / "d.ply"), load_mesh(BIG, False)
    np.testing.assert_array_equal(decoded.faces, original.faces)  # the input's order, face for face
    assert np.abs(decoded.vertices - original.vertices).max() < 0.1
