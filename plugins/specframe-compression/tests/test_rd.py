"""Rate–distortion modes: neighbour prediction, per-context supports, the Lagrangian choice, the targets."""

from __future__ import annotations

import numpy as np
import pytest

from specframe import Mesh
from specframe.errors import CodecError
from specframe.mesh import generators as shapes
from specframe_compression import KARNI_GOTSMAN, compress, decompress
from specframe_compression.format import codec
from specframe_compression.format.prediction import PREDICTORS, PredictionPlan, decode_field, encode_field
from specframe_compression.format.supports import decode_supports, encode_supports, n_contexts
from specframe_compression.rd import _lower_hull, est_bits


def _grid(k: int) -> Mesh:
    """A k × k planar grid of unit squares, two triangles each, vertices row by row."""
    x, y = np.meshgrid(np.arange(k, dtype=float), np.arange(k, dtype=float))
    V = np.stack([x.ravel(), y.ravel(), np.zeros(k * k)], axis=1)
    i = np.arange(k - 1)[:, None] * k + np.arange(k - 1)[None, :]
    i = i.ravel()
    F = np.concatenate([np.stack([i, i + 1, i + k], 1), np.stack([i + 1, i + k + 1, i + k], 1)])
    return Mesh(V, F)


def test_parallelogram_prediction_is_exact_on_an_affine_field_and_decodes():
    mesh = _grid(8)
    plan = PredictionPlan.of(mesh.faces, mesh.n_vertices)
    Q = (np.array([[3, -1, 2]]) + mesh.vertices[:, :2] @ np.array([[5, 7, -2], [-4, 1, 9]])).astype(np.int64)
    C = encode_field(Q, plan, PREDICTORS["parallelogram"])
    covered = np.diff(plan.ptr) > 0
    assert covered.sum() >= 40 and np.all(C[covered] == 0)  # Q_j + Q_k − Q_l is exact on an affine field
    np.testing.assert_array_equal(decode_field(C, plan, PREDICTORS["parallelogram"]), Q)
    np.testing.assert_array_equal(encode_field(Q, plan, PREDICTORS["none"]), Q)


def test_prediction_uses_only_earlier_vertices_and_decodes_any_order():
    rng = np.random.default_rng(3)
    mesh = shapes.bumpy_sphere(2)
    perm = rng.permutation(mesh.n_vertices)
    inv = np.empty_like(perm)
    inv[perm] = np.arange(perm.size)
    faces = inv[mesh.faces]
    plan = PredictionPlan.of(faces, mesh.n_vertices)
    assert np.all(plan.triples.max(axis=1) < np.repeat(np.arange(mesh.n_vertices), np.diff(plan.ptr)))
    assert np.all(plan.parent < np.arange(mesh.n_vertices))
    Q = rng.integers(-1000, 1000, (mesh.n_vertices, 3))
    for code in PREDICTORS.values():
        np.testing.assert_array_equal(decode_field(encode_field(Q, plan, code), plan, code), Q)


def test_supports_round_trip_by_context_and_refuse_bad_indices():
    rng = np.random.default_rng(0)
    sizes, ms = [100, 60, 30], [700, 420, 210]
    sups = [np.sort(rng.choice(700, 50, replace=False)), np.arange(600, 610) - 240, np.zeros(0, np.int64)]
    data = encode_supports(sups, sizes, ms)
    out = decode_supports(data, sizes, ms, [50, 10, 0])
    assert all(np.array_equal(a, b) for a, b in zip(sups, out))
    assert n_contexts(100, 700) == 7
    with pytest.raises(CodecError, match="do not add up"):
        decode_supports(data, sizes, ms, [49, 10, 0])
    with pytest.raises(CodecError, match="outside its context"):
        decode_supports(encode_supports([np.array([0, 699])], [100], [700]), [100], [650], [2])
    with pytest.raises(CodecError):
        decode_supports(data[:-3], sizes, ms, [50, 10, 0])
    # a Karni–Gotsman prefix costs almost nothing: sorted gaps of 0 in the eigenvector context
    prefix = encode_supports([600 + np.arange(80)], [100], [700])
    scattered = encode_supports([np.sort(rng.choice(700, 80, replace=False))], [100], [700])
    assert len(prefix) * 2 < len(scattered)


def test_rate_estimate_and_hull():
    rng = np.random.default_rng(1)
    small, large = np.round(rng.laplace(0, 2, 3000)), np.round(rng.laplace(0, 64, 3000))
    assert est_bits(small) < est_bits(large) and est_bits(np.zeros(3000)) < 20
    assert est_bits(large) / 3000 == pytest.approx(np.log2(64) + 1.7, abs=1.0)
    R = np.array([0.0, 1.0, 2.0, 3.0, 1.5])
    D = np.array([10.0, 5.0, 4.5, 1.0, 8.0])
    assert _lower_hull(R, D).tolist() == [0, 1, 3]  # 2 lies above the segment 1–3, 4 is dominated


MODES_MESH = shapes.bumpy_sphere(3)


@pytest.mark.parametrize("target", [{"ratio": 0.2}, {"bpv": 18}, {"bpv": 40}, {"max_error": 0.004},
                                    {"ratio": 0.2, "rate_distortion": False}])
def test_every_mode_decodes_to_the_encoders_reconstruction(target):
    result = compress(MODES_MESH, patch_size=160, hausdorff=False, **target)
    decoded = decompress(result.to_bytes())
    expected = result.reconstruction.vertices
    for code, part in zip(result.codes, codec.decode(result.to_bytes()).codes):
        assert (code.base, code.residual_shift, code.predictor, code.coef_shift) == \
            (part.base, part.residual_shift, part.predictor, part.coef_shift)
    np.testing.assert_allclose(decoded.vertices, expected, rtol=0, atol=1e-12)
    labels = result.labels
    for code in result.codes:  # the patches without atoms: exactly, integer symbols times the grid
        if code.base == "none":
            np.testing.assert_array_equal(decoded.vertices[labels == code.index], expected[labels == code.index])


def test_the_modes_cover_the_rate_range():
    seen = set()
    for target in ({"bpv": 14}, {"bpv": 30}, {"bpv": 60}):
        seen |= {m for m, k in compress(MODES_MESH, patch_size=160, hausdorff=False, **target).report.modes.items()
                 if k}
    assert seen == {"atoms", "atoms+residual", "residual"} or seen >= {"atoms", "residual"}


def test_bpv_targets_are_met_and_the_error_falls_with_the_rate_to_the_quantization_limit():
    sizes, errors = [], []
    for bpv in (14, 20, 30, 45):
        report = compress(MODES_MESH, patch_size=160, hausdorff=False, bpv=bpv).report
        assert report.bpv <= bpv
        sizes.append(report.bpv)
        errors.append(report.geometric_error)
    assert all(b < a for a, b in zip(errors, errors[1:])), errors
    # with bits to spare, every vertex is on the residual grid: the error is the quantization limit
    fine = compress(MODES_MESH, patch_size=160, hausdorff=False, bpv=80, bits=10, smoothing=0.0)
    assert fine.report.max_vertex_error <= 0.5 * np.sqrt(3) * fine.res_step * (1 + 1e-9)


def test_max_error_bounds_every_vertex():
    for bound in (0.01, 0.002):
        result = compress(MODES_MESH, patch_size=160, hausdorff=False, max_error=bound)
        per_vertex = np.linalg.norm(result.unit_original - result.unit_reconstruction, axis=1)
        assert per_vertex.max() <= bound and result.smoothing == 0.0
        assert result.report.modes["atoms"] == 0  # every patch has its residual


def test_never_worse_than_karni_gotsman_at_its_own_rate():
    for ratio in (0.05, 0.2):
        kg = compress(MODES_MESH, ratio, pipeline=KARNI_GOTSMAN, patch_size=160, hausdorff=False,
                      rate_distortion=False, smoothing=0.0).report
        ours = compress(MODES_MESH, patch_size=160, hausdorff=False, bpv=kg.bpv, smoothing=0.0).report
        assert ours.bpv <= kg.bpv and ours.geometric_error <= kg.geometric_error * 1.02
