"""``specframe inpaint``, ``repair`` and ``fill-holes`` from the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from specframe import Mesh

from specframe.mesh import generators as shapes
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


@pytest.mark.parametrize("method", [None, "joint", "sparse", "thin_plate", "cgal"])
def test_fill_holes_closes_them(tmp_path, capsys, method):
    sphere = shapes.icosphere(3)
    centre = sphere.vertices[0]
    keep = np.linalg.norm(sphere.vertices[sphere.faces].mean(axis=1) - centre, axis=1) > 0.35
    holed = tmp_path / "holed.obj"
    Mesh(sphere.vertices, sphere.faces[keep]).save(holed)
    out = tmp_path / "filled.obj"
    assert main(["fill-holes", str(holed), "-o", str(out)] + (["--method", method] if method else [])) == 0
    assert "filled 1 holes" in capsys.readouterr().out
    filled = Mesh.load(out)
    assert filled.is_closed
    r = np.linalg.norm(filled.vertices, axis=1)
    assert np.all(np.abs(r - 1) < 0.2)


# --- hostile input: one clear error, before any work -----------------------------------------------


@pytest.fixture
def cow(tmp_path):
    path = tmp_path / "cow.obj"
    shapes.icosphere(2).save(path)  # 162 vertices
    return path


@pytest.fixture
def no_work(monkeypatch):
    """Fail the test if a mesh is loaded or an inpainting runs (the refusal must come first)."""
    import specframe.mesh.load as load
    import specframe_inpainting.inpaint as inpaint

    def forbidden(*args, **kwargs):
        raise AssertionError("work started before the refusal")

    monkeypatch.setattr(load, "load_mesh", forbidden)
    monkeypatch.setattr(inpaint, "inpaint", forbidden)
    monkeypatch.setattr(inpaint, "fill_and_inpaint", forbidden)


def refused(capsys, argv, pattern):
    import re

    assert main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("specframe: error: "), err
    assert re.search(pattern, err[0]), err[0]


@pytest.mark.parametrize("command, extra", [("inpaint", ["--missing", "0.2"]), ("repair", ["--region", "ids:3"]),
                                            ("fill-holes", [])])
def test_no_command_writes_over_its_input(cow, capsys, no_work, command, extra, tmp_path):
    before = cow.read_bytes(), cow.stat().st_mtime_ns
    refused(capsys, [command, str(cow), *extra, "-o", str(cow)], r"-o .*cow\.obj: would overwrite the input")
    link = tmp_path / "link.obj"
    link.symlink_to(cow)
    refused(capsys, [command, str(cow), *extra, "-o", str(link)], "would overwrite the input")
    refused(capsys, [command, str(cow), *extra, "-o", str(tmp_path / "x.txt")], r"must be a \.obj, \.off, \.ply or \.stl")
    refused(capsys, [command, str(cow), *extra, "-o", "/dev/null"], "is a device")
    refused(capsys, [command, str(cow), *extra, "-o", str(tmp_path)], "is a directory")
    refused(capsys, [command, str(cow), *extra, "-o", str(tmp_path / "no" / "x.obj")], "does not exist: create it")
    refused(capsys, [command, str(cow), *extra, "-o", str(tmp_path / "x.obj"), "--render", str(tmp_path / "x.jpg")],
            r"--render .*x\.jpg: the picture must be a \.png file")
    refused(capsys, [command, str(cow), *extra, "-o", str(tmp_path / "x.obj"), "--render", str(cow)],
            r"--render .*the picture must be a \.png")
    assert (cow.read_bytes(), cow.stat().st_mtime_ns) == before


@pytest.mark.parametrize("command, extra", [("inpaint", ["--missing", "0.2"]), ("repair", ["--region", "ids:3"]),
                                            ("fill-holes", [])])
def test_mesh_inputs_that_cannot_be_read_safely_are_refused(tmp_path, capsys, no_work, command, extra):
    import os

    fifo = tmp_path / "pipe.obj"
    os.mkfifo(fifo)
    loop = tmp_path / "loop.obj"
    loop.symlink_to(loop)
    out = str(tmp_path / "o.obj")
    refused(capsys, [command, str(fifo), *extra, "-o", out], r"is a pipe \(FIFO\), not a mesh file")
    refused(capsys, [command, str(loop), *extra, "-o", out], "loop of symbolic links")
    refused(capsys, [command, str(tmp_path), *extra, "-o", out], "is a directory")
    refused(capsys, [command, str(tmp_path / "missing.obj"), *extra, "-o", out], "no such mesh")


@pytest.mark.parametrize("argv, pattern", [
    (["--missing", "0.2", "--seed", "-1"], r"--seed must be a non-negative integer below 4294967296 \(2\*\*32\), got -1"),
    (["--missing", "0.2", "--seed", str(2**32)], "--seed must be a non-negative integer below"),
    (["--missing", "nan"], r"--missing nan: the fraction of vertices to hide must lie strictly between 0 and 1"),
    (["--missing", "inf"], "--missing inf: "),
    (["--missing", "0"], "--missing 0: "),
    (["--missing", "1"], "--missing 1: "),
    (["--missing", "-0.5"], "--missing -0.5: "),
    (["--missing", "0.2", "--fraction", "0"], r"--fraction 0: the MHB size must be a fraction of the vertices in \(0, 1\]"),
    (["--missing", "0.2", "--fraction", "nan"], "--fraction nan: "),
    (["--missing", "0.2", "--fraction", "1.5"], "--fraction 1.5: "),
    (["--missing", "0.2", "--unknown", "ids.txt"], "one of them"),
    (["--unknown", "/dev/zero"], "/dev/zero: is a device, not a vertex list file"),
])
def test_inpaint_numbers_and_files_are_checked_first(cow, capsys, no_work, tmp_path, argv, pattern):
    refused(capsys, ["inpaint", str(cow), *argv, "-o", str(tmp_path / "o.obj")], pattern)


def test_a_request_that_selects_no_vertex_or_leaves_none_known_is_an_error(cow, capsys, tmp_path):
    out = str(tmp_path / "o.obj")
    refused(capsys, ["inpaint", str(cow), "--missing", "0.001", "-o", out],
            r"--missing 0\.001 selects round\(0\.001 × 162\) = 0 of the 162 vertices: no vertex to estimate; the "
            r"smallest --missing that selects one vertex on this mesh is 0\.0031")
    refused(capsys, ["inpaint", str(cow), "--missing", "0.999", "-o", out],
            r"= 162 of the 162 vertices: no vertex is left known.* 0\.9969")
    zeros = tmp_path / "zeros.txt"
    zeros.write_text("0\n" * 162)
    refused(capsys, ["inpaint", str(cow), "--unknown", str(zeros), "-o", out],
            r"--unknown .*zeros\.txt marks none of the mesh's 162 vertices unknown: there is nothing to estimate")
    every = tmp_path / "all.txt"
    every.write_text(" ".join(map(str, range(162))))
    refused(capsys, ["inpaint", str(cow), "--unknown", str(every), "-o", out],
            r"marks all 162 vertices of the mesh unknown: no vertex is left known")
    refused(capsys, ["repair", str(cow), "--region", f"file:{zeros}", "-o", out], "selects none of the mesh's 162")
    refused(capsys, ["repair", str(cow), "--region", "ball:0:100", "-o", out],
            r"holds all 162 vertices of the mesh: no vertex is left known to estimate it from; use a radius below 2")
    assert not (tmp_path / "o.obj").exists()
    assert main(["inpaint", str(cow), "--missing", "0.0031", "-o", out]) == 0
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize("method", ["sparse", "sparse_smooth", "lsm", "harmonic", "thin_plate"])
def test_every_method_refuses_a_component_without_a_known_vertex(tmp_path, capsys, method):
    mesh = shapes.two_spheres(1)
    path = tmp_path / "two.obj"
    mesh.save(path)
    ids = tmp_path / "second.txt"
    ids.write_text(" ".join(map(str, range(42, 84))))
    refused(capsys, ["inpaint", str(path), "--unknown", str(ids), "--method", method, "-o", str(tmp_path / "o.obj")],
            r"^specframe: error: a connected component of the mesh with 42 vertices \(containing vertex 42\) has no "
            r"known vertex: nothing to estimate its positions from: mark at least one vertex of every component as "
            r"known, or remove the component$")
    assert not (tmp_path / "o.obj").exists()


def test_repair_region_files_are_inputs(cow, capsys, tmp_path, no_work):
    region = tmp_path / "region.obj"
    region.write_text("3 4 5\n")
    refused(capsys, ["repair", str(cow), "--region", f"file:{region}", "-o", str(region)],
            "would overwrite the input")
    assert region.read_text() == "3 4 5\n"
    refused(capsys, ["repair", str(cow), "--region", "file:/dev/zero", "-o", str(tmp_path / "o.obj")], "is a device")


def test_repair_region_file_contents_are_checked_with_line_numbers(cow, capsys, tmp_path):
    region = tmp_path / "region.txt"
    region.write_bytes(b"3 4\n5 x\n")
    refused(capsys, ["repair", str(cow), "--region", f"file:{region}", "-o", str(tmp_path / "o.obj")],
            r"region\.txt:2: 'x' is not an integer vertex id")
    region.write_bytes(b"3 4\n\n9999999999999999999999\n")
    refused(capsys, ["repair", str(cow), "--region", f"file:{region}", "-o", str(tmp_path / "o.obj")],
            r"region\.txt:3: vertex id 9999999999999999999999 is outside the mesh's 162 vertices")


def test_fill_holes_numbers_are_checked_first(cow, capsys, no_work, tmp_path):
    refused(capsys, ["fill-holes", str(cow), "--max-hole-edges", "2", "-o", str(tmp_path / "o.obj")],
            r"--max-hole-edges 2: a hole has at least 3 edges")
    refused(capsys, ["fill-holes", str(cow), "--fraction", "-1", "-o", str(tmp_path / "o.obj")], "--fraction -1: ")


def test_missing_draws_among_the_vertices_faces_use(tmp_path, capsys):
    base = shapes.icosphere(2)
    path = tmp_path / "isolated.obj"
    Mesh(np.vstack([base.vertices, [[5.0, 5.0, 5.0]]]), base.faces).save(path)
    assert main(["inpaint", str(path), "--missing", "0.5", "--seed", "0", "-o", str(tmp_path / "o.obj"),
                 "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["n_unknown"] == 81  # round(0.5 × 162): the isolated vertex is never drawn
