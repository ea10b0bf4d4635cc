"""The compressed-mesh file: canonical dictionaries on symmetric meshes, and every way a file can be bad."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import specframe.eigen as eigen
from specframe import shapes
from specframe.errors import CodecError
from specframe.tasks import codec
from specframe.tasks.compress import compress, decompress


def _scrambling_solver(real):
    """An eigensolver that returns another valid basis: random rotations inside every eigenspace."""
    rng = np.random.default_rng(12345)

    def solve(*args, **kwargs):
        basis = real(*args, **kwargs)
        vectors = np.array(basis.vectors)
        for a, b in eigen.eigenspace_ranges(basis.values):
            Q, _ = np.linalg.qr(rng.standard_normal((b - a, b - a)))
            vectors[:, a:b] = vectors[:, a:b] @ Q
        return eigen.Eigenbasis(basis.values, vectors, basis.mass, basis.method)

    return solve


@pytest.mark.parametrize("mesh", [shapes.cube(2), shapes.icosphere(2)], ids=["cube", "icosphere"])
@pytest.mark.parametrize("dictionary,solver", [("mhb", "smp"), ("sgw_mhb", "somp")])
def test_symmetric_meshes_decode_whatever_basis_the_decoder_solver_returns(monkeypatch, mesh, dictionary, solver):
    result = compress(mesh, 0.3, dictionary=dictionary, solver=solver, patch_size=mesh.n_vertices, hausdorff=False)
    data = result.to_bytes()
    monkeypatch.setattr(eigen, "compute_eigenbasis", _scrambling_solver(eigen.compute_eigenbasis))
    decoded = decompress(data)
    np.testing.assert_allclose(decoded.vertices, result.reconstruction.vertices, atol=1e-6)


def test_without_canonical_bases_the_scrambled_decoder_would_be_wrong(monkeypatch):
    # the test above can fail: with the canonicalization switched off, the decoder's MHB differs
    mesh = shapes.cube(2)
    monkeypatch.setattr(eigen, "canonical_eigenbasis", lambda basis, **kw: basis)
    result = compress(mesh, 0.3, dictionary="mhb", solver="smp", patch_size=mesh.n_vertices, hausdorff=False)
    monkeypatch.setattr(eigen, "compute_eigenbasis", _scrambling_solver(eigen.compute_eigenbasis))
    decoded = decompress(result.to_bytes())
    assert np.abs(decoded.vertices - result.reconstruction.vertices).max() > 1e-3


@pytest.fixture(scope="module")
def small_file() -> bytes:
    return compress(shapes.icosphere(1), 0.4, patch_size=20, hausdorff=False).to_bytes()


def test_the_header_says_what_wrote_the_file(small_file):
    header = codec.read_header(small_file)
    assert header["format"] == codec.FORMAT_NAME
    assert header["pipeline"]["dictionary"] == "sgw_mhb" and header["pipeline"]["solver"] == "somp"
    assert header["pipeline"]["dictionary_params"] == {"fraction": 1.0}
    assert "specframe" in header["versions"] and "dictionary:sgw_mhb" in header["versions"]


def test_wrong_magic(tmp_path):
    path = tmp_path / "mesh.sfc"
    path.write_bytes(b"ply\nformat ascii 1.0\n" + b"\0" * 40)
    with pytest.raises(CodecError, match="not a specframe compressed mesh"):
        decompress(path)


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        decompress(tmp_path / "absent.sfc")


def test_newer_version(small_file):
    data = bytearray(small_file)
    data[8:10] = struct.pack("<H", 2)
    with pytest.raises(CodecError, match="newer"):
        decompress(bytes(data))


@pytest.mark.parametrize("cut", [0, 5, 12, 40, -100, -9, -1])
def test_truncated(small_file, cut):
    with pytest.raises(CodecError, match="truncated|cut short|not a specframe|missing|end"):
        decompress(small_file[:cut])


def test_corrupted_sections(small_file):
    for offset in (30, len(small_file) // 2, len(small_file) - 20):
        data = bytearray(small_file)
        data[offset] ^= 0x5A
        with pytest.raises(CodecError):
            decompress(bytes(data))


def test_a_pipeline_that_is_not_installed(small_file, monkeypatch):
    from specframe.tasks import bitstream

    container = bitstream.read_container(small_file)
    header = dict(container.header)
    header["pipeline"] = {**header["pipeline"], "dictionary": "not_installed"}
    data = bitstream.container_bytes(header, dict(container.sections))
    with pytest.raises(CodecError, match="not_installed.*Install"):
        decompress(data)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzz_mutated_files_give_a_codec_error_or_the_right_mesh(small_file, data):
    raw = bytearray(small_file)
    kind = data.draw(st.sampled_from(["flip", "truncate", "insert", "delete"]))
    pos = data.draw(st.integers(0, len(raw) - 1))
    if kind == "flip":
        raw[pos] ^= data.draw(st.integers(1, 255))
    elif kind == "truncate":
        raw = raw[:pos]
    elif kind == "insert":
        raw[pos:pos] = data.draw(st.binary(min_size=1, max_size=8))
    else:
        del raw[pos:pos + data.draw(st.integers(1, 8))]
    try:
        decoded = decompress(bytes(raw))
    except CodecError:
        return
    # a mutation the checksums cannot see (e.g. the unprotected version bytes set to the same major)
    expected = decompress(small_file)
    np.testing.assert_allclose(decoded.vertices, expected.vertices, atol=1e-9)
