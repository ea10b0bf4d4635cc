"""``specframe inpaint``, ``repair`` and ``fill-holes`` from the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from specframe import Mesh, shapes
from specframe.cli import main

SHAPE = "gen:bumpy_sphere:subdivisions=2"


def test_inpaint_random_vertices_with_json_and_render(tmp_path, capsys):
    out = tmp_path / "i.obj"
    assert main(["inpaint", SHAPE, "--missing", "0.2", "--seed", "1", "-o", str(out), "--json",
                 "--render", str(tmp_path / "i.png")]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("rmse", "n_unknown", "n_known", "seconds", "method"):
        assert key in data
    assert data["n_unknown"] == round(0.2 * 162) and 0 < data["rmse"] < 0.05
    assert Mesh.load(out).n_vertices == 162
    assert (tmp_path / "i.png").read_bytes()[:4] == b"\x89PNG"


def test_inpaint_unknown_file_and_a_baseline(tmp_path, capsys):
    ids = tmp_path / "unknown.txt"
    ids.write_text("# damaged\n3 4 5\n10,11\n")
    assert main(["inpaint", SHAPE, "--unknown", str(ids), "--method", "lsm", "-o", str(tmp_path / "o.obj"),
                 "--report"]) == 0
    text = capsys.readouterr().out
    assert "5 vertices estimated by lsm" in text and "RMSE" in text


def test_inpaint_needs_exactly_one_way_to_choose_vertices(tmp_path, capsys):
    assert main(["inpaint", SHAPE, "-o", str(tmp_path / "o.obj")]) == 1
    assert "--missing" in capsys.readouterr().err


def test_repair_a_ball(tmp_path, capsys):
    assert main(["repair", "gen:cube", "--region", "ball:10:0.3", "--method", "sparse_smooth",
                 "-o", str(tmp_path / "r.obj"), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["region"]["count"] == data["n_unknown"] > 0
    assert main(["repair", "gen:cube", "--region", "sphere:1", "-o", str(tmp_path / "x.obj")]) == 1
    assert "ball:VERTEX:RADIUS" in capsys.readouterr().err


@pytest.mark.parametrize("method", ["sparse", "thin_plate", "cgal"])
def test_fill_holes_closes_them(tmp_path, capsys, method):
    sphere = shapes.icosphere(3)
    centre = sphere.vertices[0]
    keep = np.linalg.norm(sphere.vertices[sphere.faces].mean(axis=1) - centre, axis=1) > 0.35
    holed = tmp_path / "holed.obj"
    Mesh(sphere.vertices, sphere.faces[keep]).save(holed)
    out = tmp_path / "filled.obj"
    assert main(["fill-holes", str(holed), "-o", str(out), "--method", method]) == 0
    assert "filled 1 holes" in capsys.readouterr().out
    filled = Mesh.load(out)
    assert filled.is_closed
    r = np.linalg.norm(filled.vertices, axis=1)
    assert np.all(np.abs(r - 1) < 0.2)
