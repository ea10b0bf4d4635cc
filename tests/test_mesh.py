"""Mesh: loading, saving, validation errors, report, normalization, digest."""

from __future__ import annotations

import numpy as np
import pytest

from specframe import Mesh, shapes
from specframe.errors import MeshError, MeshFileError, MeshFileNotFoundError, SpecframeError

TETRA_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
TETRA_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


# --- round trips --------------------------------------------------------------------------------


@pytest.mark.parametrize("suffix", [".obj", ".off", ".ply", ".stl"])
def test_save_load_round_trip(tmp_path, suffix):
    mesh = shapes.bumpy_sphere(subdivisions=2)
    path = mesh.save(tmp_path / f"m{suffix}")
    back = Mesh.load(path)
    assert back.n_faces == mesh.n_faces
    if suffix == ".stl":  # STL has no shared vertices: compare geometry, not order
        assert back.n_vertices == mesh.n_vertices
        np.testing.assert_allclose(np.sort(back.vertices, axis=0), np.sort(mesh.vertices, axis=0), atol=1e-6)
        assert back.area == pytest.approx(mesh.area, rel=1e-6)
    else:
        np.testing.assert_array_equal(back.faces, mesh.faces)
        np.testing.assert_allclose(back.vertices, mesh.vertices, rtol=0, atol=1e-12 if suffix != ".ply" else 1e-6)


def test_obj_polygons_negative_indices_and_slashes(tmp_path):
    path = write(tmp_path, "quad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1 4/1\nf -4//1 -2//1 -1//1\n")
    mesh = Mesh.load(path)
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [0, 2, 3], [0, 2, 3]])


def test_arrays_are_read_only():
    mesh = Mesh(TETRA_V, TETRA_F)
    with pytest.raises(ValueError):
        mesh.vertices[0, 0] = 5.0
    with pytest.raises(ValueError):
        mesh.faces[0, 0] = 1
    assert mesh.vertices.dtype == np.float64 and mesh.faces.dtype == np.int64
    with pytest.raises(ValueError):  # the write flag cannot be turned back on
        mesh.vertices.flags.writeable = True


def test_input_arrays_are_copied():
    V = TETRA_V.copy()
    mesh = Mesh(V, TETRA_F)
    V[0, 0] = 99.0
    assert mesh.vertices[0, 0] == 0.0


# --- errors with file, element and fix ----------------------------------------------------------


def test_missing_file(tmp_path):
    with pytest.raises(MeshFileNotFoundError, match="no such file"):
        Mesh.load(tmp_path / "nope.obj")


@pytest.mark.parametrize("name, text, error, match", [
    pytest.param("m.xyz", "1 2 3\n", MeshFileError, r"m\.xyz.*supported formats are .obj", id="unsupported_format"),
    pytest.param("pts.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n",
                 MeshError, r"pts\.obj: the mesh has no faces \(3 vertices\)", id="no_faces"),
    pytest.param("oor.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n",
                 MeshError, r"oor\.obj:5: face 1 references vertex 8, but the mesh has 3 vertices",
                 id="face_index_out_of_range_obj"),
    pytest.param("oor.off", "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 7\n",
                 MeshError, r"oor\.off:7: face 1 references vertex 7", id="face_index_out_of_range_off"),
    pytest.param("zero.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n",
                 MeshFileError, r"zero\.obj:4: .*start at 1", id="obj_index_zero"),
    pytest.param("t.off", "OFF\n4 4 0\n0 0 0\n1 0 0\n", MeshFileError, "truncated", id="truncated_off"),
])
def test_file_errors(tmp_path, name, text, error, match):
    """The error names the file (and the line and element where there is one)."""
    path = write(tmp_path, name, text)
    with pytest.raises(error, match=match):
        Mesh.load(path)


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf"])
def test_non_finite_coordinates(tmp_path, bad):
    path = write(tmp_path, "nan.obj", f"v 0 0 0\nv 1 0 0\nv 0 1 0\nv {bad} 0 1\nf 1 2 3\nf 1 2 4\n")
    with pytest.raises(MeshError, match=r"nan\.obj: vertex 3 has a non-finite coordinate"):
        Mesh.load(path)


def test_negative_face_index_in_arrays():
    with pytest.raises(MeshError, match="face 1 references vertex -1"):
        Mesh(TETRA_V, np.array([[0, 1, 2], [0, 1, -1]]))


def test_face_repeating_a_vertex_and_the_fix(tmp_path):
    path = write(tmp_path, "rep.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 2\nf 1 2 3\n")
    with pytest.raises(MeshError, match=r"rep\.obj:4: face 0 \[0, 1, 1\] repeats a vertex.*drop_collapsed_faces=True"):
        Mesh.load(path)
    mesh = Mesh.load(path, drop_collapsed_faces=True)
    assert mesh.n_faces == 1


def test_garbage_binary_ply(tmp_path):
    path = tmp_path / "bad.ply"
    path.write_bytes(b"\x00\x01garbage\xff")
    with pytest.raises(MeshFileError, match=r"bad\.ply: cannot parse"):
        Mesh.load(path)


def test_binary_garbage_obj(tmp_path):
    path = tmp_path / "bad.obj"
    path.write_bytes(b"v \xff\xfe 1 2\n")
    with pytest.raises(MeshFileError, match="not a text"):
        Mesh.load(path)


@pytest.mark.parametrize("V, F", [
    (np.zeros((3, 2)), [[0, 1, 2]]),
    (np.zeros((3, 3)), [[0, 1]]),
    (np.zeros((3, 3)), [[0.5, 1, 2]]),
    ([["a", "b", "c"]], [[0, 0, 0]]),
])
def test_bad_array_shapes(V, F):
    with pytest.raises(MeshError):
        Mesh(V, F)


def test_two_vertex_mesh_is_refused():
    # the only faces two vertices can make repeat a vertex
    with pytest.raises(MeshError, match="repeats a vertex"):
        Mesh(np.eye(3)[:2], [[0, 1, 1]])
    with pytest.raises(MeshError, match="no faces"):
        Mesh(np.eye(3)[:2], np.zeros((0, 3), dtype=int))


def test_all_errors_are_specframe_errors():
    assert issubclass(MeshError, SpecframeError) and issubclass(MeshError, ValueError)
    assert issubclass(MeshFileNotFoundError, FileNotFoundError)


# --- unusual but valid --------------------------------------------------------------------------


def test_report_closed_sphere_and_torus():
    r = shapes.icosphere(2).report()
    assert (r.vertices, r.faces, r.components, r.genus, r.closed) == (162, 320, 1, [0], True)
    assert r.euler_characteristic == 2 and r.problems() == []
    t = shapes.torus().report()
    assert t.genus == [1] and t.euler_characteristic == 0


def test_report_two_components_and_boundary():
    r = shapes.two_spheres().report()
    assert r.components == 2 and r.genus == [0, 0]
    h = shapes.hemisphere(2).report()
    assert h.boundary_loops == 1 and not h.closed and h.genus == [0]
    loops = shapes.hemisphere(2).boundary_loops()
    assert len(loops) == 1 and len(loops[0]) == h.boundary_edges


def test_report_isolated_duplicate_degenerate_nonmanifold():
    V = np.vstack([TETRA_V, [[5, 5, 5]], [[0, 0, 0]], [[0.5, 0.5, 0]]])
    # tetra + an isolated vertex (4) + a duplicate of vertex 0 (5) + a zero-area face (0,1,6 collinear? no:)
    F = np.vstack([TETRA_F, [[0, 1, 5]]])  # degenerate: vertices 0 and 5 coincide
    mesh = Mesh(V, F)
    r = mesh.report()
    assert r.isolated_vertices == 2  # vertex 4 and 6
    assert r.duplicate_vertices == 1
    assert r.degenerate_faces == 1
    assert r.non_manifold_edges == 1  # edge (0,1) now in three faces
    assert r.genus[0] is None


def test_bowtie_vertex_is_non_manifold():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]], dtype=float)
    mesh = Mesh(V, [[0, 1, 2], [0, 3, 4]])
    r = mesh.report()
    assert r.non_manifold_vertices == 1 and r.non_manifold_edges == 0
    assert r.components == 1


def test_merge_vertices(tmp_path):
    mesh = shapes.icosphere(1)
    # split: every face gets its own three vertices, as an STL or a UV-seamed OBJ would
    V = mesh.vertices[mesh.faces.reshape(-1)]
    F = np.arange(len(V)).reshape(-1, 3)
    soup = Mesh(V, F)
    assert soup.report().components == mesh.n_faces
    merged = soup.merged()
    assert merged.n_vertices == mesh.n_vertices and merged.report().components == 1
    assert merged.report().closed
    path = soup.save(tmp_path / "soup.obj")
    assert Mesh.load(path, merge_vertices=True).n_vertices == mesh.n_vertices


def test_shared_spot_loads_as_one_closed_surface(meshes_dir):
    mesh = Mesh.load(meshes_dir / "spot.obj", merge_vertices=True)
    r = mesh.report()
    assert r.components == 1 and r.closed and r.genus == [0]


def test_shared_stanford_bunny_report(meshes_dir):
    r = Mesh.load(meshes_dir / "stanford-bunny.obj").report()
    assert r.boundary_edges == 223 and r.vertices - r.isolated_vertices == 34834


# --- normalization and digest -------------------------------------------------------------------


def test_normalizations():
    mesh = shapes.bumpy_sphere(subdivisions=2).with_vertices(shapes.bumpy_sphere(subdivisions=2).vertices * 3 + 7)
    unit = mesh.normalized("area")
    assert unit.area == pytest.approx(1.0)
    centroid = (unit.face_areas[:, None] * unit.vertices[unit.faces].mean(1)).sum(0)
    np.testing.assert_allclose(centroid, 0, atol=1e-12)
    box = mesh.normalized("bbox")
    ext = box.vertices.max(0) - box.vertices.min(0)
    assert ext.max() == pytest.approx(1.0)
    np.testing.assert_allclose(box.vertices.max(0) + box.vertices.min(0), 0, atol=1e-12)
    centered = mesh.normalized("center")
    assert centered.area == pytest.approx(mesh.area)
    with pytest.raises(MeshError, match="choose one of"):
        mesh.normalized("unit")


def test_digest_is_content_hash():
    a = shapes.icosphere(1)
    b = Mesh(a.vertices.copy(), a.faces.copy())
    assert a.digest == b.digest and len(a.digest) == 64
    moved = a.with_vertices(a.vertices + 1e-12)
    assert moved.digest != a.digest
    flipped = Mesh(a.vertices, a.faces[:, ::-1])
    assert flipped.digest != a.digest


def test_generated_spec():
    mesh = shapes.from_spec("gen:torus:major_sections=20,minor_sections=10")
    assert mesh.n_vertices == 200
    with pytest.raises(SpecframeError, match="did you mean 'torus'"):
        shapes.from_spec("gen:tours")
    with pytest.raises(SpecframeError, match="key=value"):
        shapes.from_spec("gen:torus:radius=2")


@pytest.mark.parametrize("name", sorted(shapes.GENERATORS))
def test_every_generator_makes_a_valid_mesh(name):
    mesh = shapes.GENERATORS[name]()
    r = mesh.report()
    assert r.degenerate_faces == 0 and r.non_manifold_edges == 0 and r.isolated_vertices == 0
    expected_components = 2 if name == "two_spheres" else 1
    assert r.components == expected_components
