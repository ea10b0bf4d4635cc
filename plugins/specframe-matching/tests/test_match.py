"""Maps, their evaluation, the zoomout adapter, the match command and the correspondence task."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from specframe import Mesh, Shape
from specframe.errors import ParameterError
from specframe.mesh.generators import from_spec
from specframe.testing.meshes import permuted, rigidly_moved
from specframe_matching.evaluation import map_quality, orientation
from specframe_matching.maps import read_map, write_map
from specframe_matching.match import run_match
from specframe_matching.pairs import read_pairs

pytest.importorskip("pyFM")

#: A short ZoomOut (the defaults run 70 steps): these tests check the plumbing, not the peer's accuracy.
FAST = {"k_init": 20, "iterations": 20}


@pytest.fixture(scope="module")
def bumpy():
    return from_spec("gen:bumpy_sphere:subdivisions=3")


def _truth_of_permutation(perm: np.ndarray) -> np.ndarray:
    truth = np.empty(perm.size, dtype=np.int64)
    truth[perm] = np.arange(perm.size)
    return truth


def test_zoomout_recovers_a_moved_relabelled_copy(bumpy):
    copy, perm = permuted(rigidly_moved(bumpy, seed=1), seed=2)
    result = run_match(Shape(bumpy), Shape(copy), "zoomout", FAST, truth=_truth_of_permutation(perm))
    assert result.quality.within[0.05] == 1.0 and result.quality.mean == 0.0
    assert result.orientation > 0.99 and result.correspondence.dense is not None


def test_zoomout_identity_and_landmarks(bumpy):
    shape = Shape(bumpy)
    identity = np.arange(bumpy.n_vertices)
    result = run_match(shape, shape, "zoomout", FAST, landmarks=np.array([[0, 0], [100, 100], [300, 300]]))
    assert (result.dense == identity).mean() > 0.99


def test_geodesic_errors_against_a_closed_form():
    """On the unit sphere the error of mapping each vertex to its antipode is π / √(4π) = √π / 2."""
    sphere = from_spec("gen:icosphere:subdivisions=3")
    V = sphere.vertices
    antipode = np.array([int(np.argmin(np.linalg.norm(V + v, axis=1))) for v in V])
    q = map_quality(sphere, antipode, np.arange(sphere.n_vertices), sample=200)
    assert q.mean == pytest.approx(np.sqrt(np.pi) / 2 * np.sqrt(4 * np.pi / sphere.area), rel=0.03)
    assert q.within[0.05] == 0.0 and q.curve[0] == 0.0


def test_orientation_flags_a_mirror_flip():
    """A map onto the mirror image that pairs each vertex with its mirror reverses orientation everywhere."""
    mesh = from_spec("gen:bumpy_sphere:subdivisions=3")
    mirror = Mesh(mesh.vertices * [-1.0, 1.0, 1.0], mesh.faces[:, ::-1])
    ids = np.arange(mesh.n_vertices)
    assert orientation(mesh, mesh, ids) > 0.99
    assert orientation(mesh, mirror, ids) < 0.01


def test_map_files_round_trip_and_bad_files(tmp_path):
    dense = np.array([3, 0, -1, 2])
    path = write_map(tmp_path / "m.txt", dense)
    np.testing.assert_array_equal(read_map(path, 4, 5), dense)
    with pytest.raises(ParameterError, match="holds 4 vertex ids but the first mesh has 6"):
        read_map(path, 6, 5)
    with pytest.raises(ParameterError, match="maps to 3"):
        read_map(path, 4, 3)
    (tmp_path / "bad.txt").write_text("1\nx\n")
    with pytest.raises(ParameterError, match="line 2"):
        read_map(tmp_path / "bad.txt", 2, 3)
    (tmp_path / "pairs.txt").write_text("# a b\n0 1\n2, 3\n")
    np.testing.assert_array_equal(read_pairs(tmp_path / "pairs.txt", 3, 4), [[0, 1], [2, 3]])
    with pytest.raises(ParameterError, match="second shape"):
        read_pairs(tmp_path / "pairs.txt", 3, 3)
    (tmp_path / "empty.txt").write_text("# nothing\n")
    with pytest.raises(ParameterError, match="no landmark pairs"):
        read_pairs(tmp_path / "empty.txt", 3, 3)


def test_meshes_with_different_component_counts_are_refused(bumpy):
    with pytest.raises(ParameterError, match="components"):
        run_match(Shape(bumpy), Shape(from_spec("gen:two_spheres")), "zoomout")


def test_matcher_without_landmarks_refuses_them(bumpy):
    from specframe.plugin.interfaces import Correspondence, Matcher
    from specframe.plugin.registry import refresh, register

    class Nearest(Matcher):
        name = "test_nearest"
        summary = "the first three vertices onto the first three"

        def match(self, a, b):
            return Correspondence(np.arange(3), np.arange(3))

    register("matcher", Nearest, replace=True)
    try:
        with pytest.raises(ParameterError, match="takes no landmarks"):
            run_match(Shape(bumpy), Shape(bumpy), "test_nearest", landmarks=np.array([[0, 0]]))
        result = run_match(Shape(bumpy), Shape(bumpy), "test_nearest")
        assert (result.dense >= 0).sum() == 3 and result.correspondence.dense is None
    finally:
        refresh()


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "specframe", *args], capture_output=True, text=True, timeout=600)


def test_match_command_writes_the_map_and_reports(tmp_path, bumpy):
    a, b = tmp_path / "a.ply", tmp_path / "b.ply"
    bumpy.save(a)
    copy, perm = permuted(bumpy, seed=4)
    copy.save(b)
    write_map(tmp_path / "truth.txt", _truth_of_permutation(perm))
    run = _cli("match", str(a), str(b), "-o", str(tmp_path / "map.txt"), "--method", "zoomout",
               "--method-param", "iterations=20",
               "--truth", str(tmp_path / "truth.txt"), "--json", "--render", str(tmp_path / "map.png"))
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    assert data["method"] == "zoomout" and data["n_vertices"] == bumpy.n_vertices
    assert data["mean_geodesic_error"] == 0.0 and data["within_0.05"] == 1.0 and not data["symmetry_flip"]
    assert isinstance(data["seconds"], float)
    np.testing.assert_array_equal(read_map(tmp_path / "map.txt", bumpy.n_vertices, bumpy.n_vertices),
                                  _truth_of_permutation(perm))
    assert (tmp_path / "map.png").read_bytes()[:4] == b"\x89PNG"
    (tmp_path / "short.txt").write_text("0\n1\n")
    run = _cli("match", str(a), str(b), "-o", str(tmp_path / "m2.txt"), "--truth", str(tmp_path / "short.txt"))
    assert run.returncode == 1 and "holds 2 vertex ids" in run.stderr and "Traceback" not in run.stderr
    assert not (tmp_path / "m2.txt").exists()


def test_correspondence_task_on_a_pairs_file(tmp_path, bumpy):
    from specframe_matching.task import CorrespondenceTask

    bumpy.save(tmp_path / "a.ply")
    copy, perm = permuted(bumpy, seed=6)
    copy.save(tmp_path / "b.ply")
    write_map(tmp_path / "t.txt", _truth_of_permutation(perm))
    (tmp_path / "pairs.csv").write_text("a,b,truth\na.ply,b.ply,t.txt\n")
    result = CorrespondenceTask(pairs=str(tmp_path / "pairs.csv"), method="zoomout",
                                method_params=FAST).run(Mesh.load(tmp_path / "a.ply"))
    assert result.metrics["n_pairs"] == 1 and result.metrics["within_0.05"] == 1.0
    with pytest.raises(ParameterError, match="no row"):
        CorrespondenceTask(pairs=str(tmp_path / "pairs.csv")).run(bumpy)


def test_the_default_pipeline_is_zoomout_guided_by_hkt():
    from specframe_matching.hkt import HeatKernelTensorMatcher
    from specframe_matching.match import DEFAULT_PARAMS, pipeline
    from specframe_matching.zoomout import ZoomOutMatcher

    assert pipeline(None, None) == ("zoomout", DEFAULT_PARAMS) and DEFAULT_PARAMS["guide"] == "hkt"
    assert pipeline(None, {"k_init": 20}) == ("zoomout", {**DEFAULT_PARAMS, "k_init": 20})
    assert pipeline("zoomout", None) == ("zoomout", {})          # named: the plain peer
    # it zooms out to every eigenfunction the guide computes (no larger eigenbasis), plain zoomout to 100
    default, plain = ZoomOutMatcher(**DEFAULT_PARAMS), ZoomOutMatcher()
    assert default.k_init + default.step * default.iterations == default.n_eigenvectors == HeatKernelTensorMatcher().n_eigenvectors
    assert (plain.k_init, plain.iterations, plain.step) == (30, 70, 1)


def test_the_default_pipeline_recovers_a_moved_relabelled_copy(bumpy):
    copy, perm = permuted(rigidly_moved(bumpy, seed=7), seed=8)
    result = run_match(Shape(bumpy), Shape(copy), truth=_truth_of_permutation(perm))
    assert result.quality.mean == 0.0 and result.orientation > 0.99
    same = run_match(Shape(bumpy), Shape(bumpy))
    assert (same.dense == np.arange(bumpy.n_vertices)).all()


def test_zoomout_step_is_checked():
    from specframe_matching.zoomout import ZoomOutMatcher

    with pytest.raises(ParameterError, match="step"):
        ZoomOutMatcher(step=0)
    with pytest.raises(ParameterError, match="step"):
        ZoomOutMatcher(step=5, iterations=30)                   # 30 + 5 × 30 > 150 eigenpairs


def test_zoomout_on_a_subsample_keeps_the_map_of_a_relabelled_copy(bumpy):
    """Forced subsampling (the mesh is above 4 × 100 vertices) still recovers a relabelling exactly."""
    copy, perm = permuted(bumpy, seed=3)
    result = run_match(Shape(bumpy), Shape(copy), "zoomout", {**FAST, "subsample": 100},
                       truth=_truth_of_permutation(perm))
    assert result.quality.within[0.05] > 0.99


def _mirror_symmetric():
    """An ellipsoid (axes 3, 2, 1) from an icosphere, whose vertex set is symmetric under x → −x, and the
    vertex map of that mirror."""
    base = from_spec("gen:icosphere:subdivisions=3")
    mesh = Mesh(base.vertices * [3.0, 2.0, 1.0], base.faces)
    V = mesh.vertices
    mirror = np.array([int(np.argmin(np.linalg.norm(V - v * [-1.0, 1.0, 1.0], axis=1))) for v in V])
    assert np.allclose(V[mirror], V * [-1.0, 1.0, 1.0])
    return mesh, mirror


@pytest.mark.filterwarnings("ignore::scipy.linalg.LinAlgWarning")   # the ellipsoid's fit is ill-conditioned by design
def test_the_flip_guard_redoes_a_mirror_map():
    """Landmarks that pair vertices with their mirror images pull ZoomOut into the mirror map (orientation
    about 0); with ``unflip`` the map is redone without them, with the orientation term, and kept."""
    from specframe_matching.zoomout import ZoomOutMatcher

    mesh, mirror = _mirror_symmetric()
    shape = Shape(mesh)
    V = mesh.vertices
    marks = [int(np.argmax(V[:, 0] + 0.3 * V[:, 1] + 0.1 * V[:, 2])), int(np.argmax(V[:, 1] + 0.2 * V[:, 2])),
             int(np.argmax(V[:, 2] + 0.4 * V[:, 0]))]
    landmarks = np.array([[v, mirror[v]] for v in marks])
    flipped = ZoomOutMatcher(**FAST, landmarks=landmarks).match(shape, shape).dense
    assert orientation(mesh, mesh, flipped) < 0.5
    guarded = ZoomOutMatcher(**FAST, landmarks=landmarks, unflip=True).match(shape, shape).dense
    assert orientation(mesh, mesh, guarded) > 0.9


def test_the_flip_guard_keeps_a_faithful_map(bumpy):
    from specframe_matching.zoomout import ZoomOutMatcher

    copy, _ = permuted(rigidly_moved(bumpy, seed=3), seed=4)
    plain = ZoomOutMatcher(**FAST).match(Shape(bumpy), Shape(copy)).dense
    guarded = ZoomOutMatcher(**FAST, unflip=True).match(Shape(bumpy), Shape(copy)).dense
    np.testing.assert_array_equal(plain, guarded)
    with pytest.raises(ParameterError, match="unflip"):
        ZoomOutMatcher(unflip="yes")
