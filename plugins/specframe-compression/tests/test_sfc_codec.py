"""The compressed-mesh file: canonical dictionaries on symmetric meshes, and every way a file can be bad."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import specframe.spectral.eigen as eigen
from specframe.mesh import generators as shapes
from specframe.errors import CodecError
from specframe_compression import PatchCode, compress, decompress
from specframe_compression.format import codec, entropy, fingerprint
from specframe_compression.format.container import container_bytes, read_container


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
    # the test above can fail: with the canonicalization switched off, the decoder's MHB differs, and
    # the reconstruction fingerprint says so instead of returning another mesh
    mesh = shapes.cube(2)
    monkeypatch.setattr(eigen, "canonical_eigenbasis", lambda basis, **kw: basis)
    result = compress(mesh, 0.3, dictionary="mhb", solver="smp", patch_size=mesh.n_vertices, hausdorff=False,
                      rate_distortion=False)  # (a flat cube is cheapest predicted from neighbours: no atoms)
    monkeypatch.setattr(eigen, "compute_eigenbasis", _scrambling_solver(eigen.compute_eigenbasis))
    with pytest.raises(CodecError, match="does not match the encoder's reconstruction"):
        decompress(result.to_bytes())
    monkeypatch.setattr(codec.DecodedFile, "verify", lambda self, vertices: None)
    decoded = decompress(result.to_bytes())
    assert np.abs(decoded.vertices - result.reconstruction.vertices).max() > 1e-3


@pytest.fixture(scope="module")
def small_file() -> bytes:
    # the published pipeline (somp, 4 scales) as published (atoms in every patch: a 14-vertex patch
    # is otherwise cheapest predicted from neighbours), whose parameters the forgeries below change;
    # the rate–distortion modes are forged in test_codec_fuzz
    return compress(shapes.icosphere(1), 0.4, dictionary="sgw_mhb", solver="somp", patch_size=20,
                    hausdorff=False, rate_distortion=False).to_bytes()


def test_the_header_says_what_wrote_the_file(small_file):
    header = codec.read_header(small_file)
    assert header["format"] == codec.FORMAT_NAME
    assert header["pipeline"]["dictionary"] == "sgw_mhb" and header["pipeline"]["solver"] == "somp"
    assert header["pipeline"]["dictionary_params"] == {"fraction": 1.0}
    assert header["vertex_order"] in ("traversal", "input") and header["residual_step"] > 0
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
    data[8:10] = struct.pack("<H", 3)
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
    container = read_container(small_file)
    header = dict(container.header)
    header["pipeline"] = {**header["pipeline"], "dictionary": "not_installed"}
    data = container_bytes(header, dict(container.sections))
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


# --- hostile files: what a CRC-valid file says is checked before it is believed --------------------


def _forge(data: bytes, *, version=None, drop=(), sections=None, **changes) -> bytes:
    """``data`` with header values replaced (``key=value``; ``pipeline__KEY`` / ``dictionary__KEY`` inside the
    pipeline) and the CRCs recomputed, so only the decoder's semantic checks can catch the change."""
    container = read_container(data)
    header = dict(container.header)
    pipe = dict(header["pipeline"])
    params = dict(pipe["dictionary_params"])
    for key, value in changes.items():
        if key.startswith("dictionary__"):
            params[key[len("dictionary__"):]] = value
        elif key.startswith("pipeline__"):
            pipe[key[len("pipeline__"):]] = value
        else:
            header[key] = value
    if any(key.startswith("dictionary__") for key in changes):
        pipe["dictionary_params"] = params
    header["pipeline"] = pipe
    secs = {t: p for t, p in container.sections.items() if t not in drop}
    secs.update(sections or {})
    out = container_bytes(header, secs)
    if version is not None:
        out = out[:8] + struct.pack("<HH", *version) + out[12:]
    return out


def _bounded(fn, *, seconds=5.0, mib=64):
    """Run ``fn()``; assert it took under ``seconds`` and allocated under ``mib`` MiB (tracemalloc sees numpy)."""
    import time
    import tracemalloc

    tracemalloc.start()
    start = time.perf_counter()
    try:
        return fn()
    finally:
        elapsed = time.perf_counter() - start
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert elapsed < seconds, f"took {elapsed:.1f} s"
        assert peak < mib * 2**20, f"allocated {peak / 2**20:.0f} MiB"


@pytest.mark.parametrize("n_scales", [100000, 200, 33])
def test_a_forged_number_of_scales_is_refused_at_once(small_file, n_scales):
    forged = _forge(small_file, dictionary__n_scales=n_scales)
    with pytest.raises(CodecError, match=rf"parameters that the installed plugins refuse: SGWMHB: n_scales must be "
                                         rf".*at most 32, got {n_scales}.*incompatible plugin version"):
        _bounded(lambda: decompress(forged))


@pytest.mark.parametrize("change", [
    {"dictionary__n_scales": 5}, {"dictionary__lower": 2.5}, {"dictionary__upper": 30.0}, {"smoothing": 0.0},
    {"step": 3e-4}, {"frame": {"centroid": [0.0, 0.0, 1.0], "scale": 0.29}},
])
def test_a_valid_but_different_header_decodes_to_a_mismatch_not_to_another_mesh(small_file, change):
    forged = _forge(small_file, **change)
    with pytest.raises(CodecError, match=r"does not match the encoder's reconstruction \(file corrupt or produced by "
                                         r"an incompatible plugin version\)"):
        _bounded(lambda: decompress(forged))


def test_a_forged_fingerprint_is_a_mismatch(small_file):
    payload = bytearray(read_container(small_file).sections["RCHK"])
    fp = fingerprint.Fingerprint.from_bytes(bytes(payload), codec.read_header(small_file)["n_patches"], "x")
    sketch = fp.sketch.astype(np.float32)
    sketch[1, 2] += 0.01
    forged = _forge(small_file, sections={"RCHK": fingerprint.Fingerprint(fp.origin, fp.diagonal, sketch).to_bytes()})
    with pytest.raises(CodecError, match="1 of 3 patches differ, patch 1"):
        decompress(forged)
    with pytest.raises(CodecError, match="'RCHK' holds 41 bytes for 3 patches"):
        decompress(_forge(small_file, sections={"RCHK": bytes(payload[:41])}))
    with pytest.raises(CodecError, match="'RCHK' is not a version-1"):
        decompress(_forge(small_file, sections={"RCHK": b"\x07" + bytes(payload[1:])}))


def test_the_fingerprint_tolerates_rounding_and_nothing_more(small_file):
    decoded = codec.decode(small_file)
    mesh = decompress(small_file)
    D = decoded.fingerprint.diagonal
    signs = fingerprint.vertex_signs(mesh.n_vertices)[:, None]
    decoded.verify(mesh.vertices + 0.9 * fingerprint.RECONSTRUCTION_RTOL * D * signs)  # the worst rounding passes
    moved = mesh.vertices.copy()
    moved[5, 1] += 1e-3 * D  # one coordinate of one vertex, by a thousandth of the mesh's size
    with pytest.raises(CodecError, match="1 of 3 patches differ"):
        decoded.verify(moved)
    with pytest.raises(CodecError, match="non-finite"):
        decoded.verify(np.full_like(mesh.vertices, np.nan))


def test_the_signs_are_fixed_integers():
    r = fingerprint.vertex_signs(10)
    assert set(r.tolist()) == {-1.0, 1.0}
    assert r.tolist() == fingerprint.vertex_signs(10).tolist() and fingerprint.vertex_signs(1000)[:10].tolist() == r.tolist()
    assert abs(fingerprint.vertex_signs(100000).mean()) < 0.01


def test_a_file_of_the_previous_format_is_refused_with_its_version():
    # written by specframe-compression 0.1.0 (format 1.1: in-order connectivity, atoms/raw modes)
    old = Path(__file__).parent / "data" / "icosphere1-format-1.1.sfc"
    with pytest.raises(CodecError, match=r"old format 1\.1, which this version \(format 2\.x\) no longer reads: "
                                         r"decompress it with the specframe that wrote it and compress it again"):
        decompress(old)
    with pytest.raises(CodecError, match="'RCHK' is missing"):
        decompress(_forge(small_file_bytes(), drop=("RCHK",)))


@pytest.mark.parametrize("change, words", [
    ({"n_vertices": 43}, "connectivity has 42 vertices and 80 faces but the header says 43|'LABL' holds 42 patch "
                         "labels for the header's 43 vertices"),
    ({"n_vertices": 2**62}, "connectivity has 42 vertices|'LABL' holds 42 patch labels"),
    ({"n_vertices": -1}, "n_vertices = -1 is outside"),
    ({"n_vertices": "42"}, "no valid 'n_vertices'"),
    ({"n_faces": 10**9}, "but the header says 42 and 1000000000"),
    ({"n_patches": 43}, "n_patches = 43 is outside 1..42"),
    ({"n_patches": 4}, "'MODE' has 15 entries, expected 20"),
    ({"patch_size": 10}, "a patch of 1[0-9] vertices, but the header's patch size is 10"),
    ({"prefix_support": True}, "prefix_support=True but the installed solver 'somp' says False"),
    ({"bits": 64}, "bits must be an integer in 4..30"),
    ({"ratio": 7}, "compression ratio"),
    ({"canonical_rtol": "x"}, "canonical-basis tolerance"),
    ({"dictionary__n_scales": True}, "n_scales must be an integer"),
    ({"dictionary__laplacian": "cotangent"}, "depends on the vertex positions"),
    ({"dictionary__method": ["exact"]}, "method must be one of"),
    ({"pipeline__solver_params": {"n_atoms": 3}}, "has no parameter 'n_atoms'"),
    ({"pipeline__dictionary_params": [1]}, "dictionary_params is not an object"),
])
def test_forged_header_values_are_refused_before_any_dictionary(small_file, monkeypatch, change, words):
    from specframe_compression import decode as decode_module

    def no_dictionary(*args, **kwargs):
        raise AssertionError("a dictionary was built")

    monkeypatch.setattr(decode_module, "decode_patch", no_dictionary)
    with pytest.raises(CodecError, match=words):
        _bounded(lambda: decompress(_forge(small_file, **change)))


def test_patches_above_the_decoder_limit_are_refused(small_file, monkeypatch):
    monkeypatch.setattr(codec, "MAX_PATCH_SIZE", 10)
    with pytest.raises(CodecError, match="at most MAX_PATCH_SIZE = 10 vertices"):
        decompress(small_file)


def test_atom_counts_and_indices_are_checked_against_the_dictionary_size(small_file):
    from specframe_compression.format import supports

    container = read_container(small_file)
    decoded = codec.decode(small_file)
    table = entropy.decode_ints(container.sections["MODE"]).reshape(5, -1)
    atom = [c for c in decoded.codes if c.base == "atoms" and c.support.size]
    assert atom, "the fixture has atom patches"
    sizes = [int(np.sum(decoded.labels == c.index)) for c in atom]
    ms = [c.m for c in atom]
    m0 = 5 * sizes[0] + sizes[0]  # sgw_mhb: (4 scales + scaling) n + the whole eigenbasis
    assert ms[0] == m0
    # the last atom of the first atom patch moved just outside its dictionary (its last context)
    bad = [c.support.copy() for c in atom]
    bad[0][-1] = m0
    with pytest.raises(CodecError, match=rf"atom index {m0} is outside its context"):
        decompress(_forge(small_file, sections={"SUPP": supports.encode_supports(bad, sizes, ms)}))
    # a patch claiming more atoms than it has vertices: refused before any section is decoded further
    p = atom[0].index
    more = table.copy()
    more[1, p] = sizes[0] + 1
    with pytest.raises(CodecError, match=rf"patch {p} stores {sizes[0] + 1} atoms, but a patch of {sizes[0]} vertices "
                                         rf"is coded with at most {sizes[0]}"):
        decompress(_forge(small_file, sections={"MODE": entropy.encode_ints(more.reshape(-1))}))


def test_a_patch_with_no_atom_builds_no_dictionary(monkeypatch):
    from specframe_compression.patch_coding import decode_patch
    from specframe_compression.patches import Patch

    patch = Patch(0, np.arange(4), np.array([[0, 1, 2], [0, 2, 3]]))
    code = PatchCode(0, "atoms", np.zeros(0, dtype=np.int64), np.zeros((0, 3), dtype=np.int64))

    class Exploding:
        def make_dictionary(self):
            raise AssertionError("built")

    np.testing.assert_array_equal(decode_patch(patch, Exploding(), code, 0.1, 0.1), np.zeros((4, 3)))


# --- hostile paths -----------------------------------------------------------------------------------


def test_paths_that_are_not_regular_files_are_refused_before_reading(tmp_path, monkeypatch):
    import os

    fifo = tmp_path / "pipe.sfc"
    os.mkfifo(fifo)
    loop = tmp_path / "loop.sfc"
    loop.symlink_to(loop)
    zero = tmp_path / "zero.sfc"
    zero.symlink_to("/dev/zero")
    cases = [("/dev/zero", "is a device"), (zero, "is a device"), (fifo, r"is a pipe \(FIFO\)"),
             (tmp_path, "is a directory"), (loop, "loop of symbolic links")]
    for path, words in cases:
        with pytest.raises(CodecError, match=words):
            _bounded(lambda: decompress(path), seconds=2)


def test_a_file_past_the_input_limit_is_refused(small_file, tmp_path, monkeypatch):
    path = tmp_path / "m.sfc"
    path.write_bytes(small_file)
    monkeypatch.setenv("SPECFRAME_MAX_INPUT_BYTES", str(len(small_file) - 1))
    with pytest.raises(CodecError, match="larger than the input limit.*SPECFRAME_MAX_INPUT_BYTES"):
        decompress(path)
    monkeypatch.setenv("SPECFRAME_MAX_INPUT_BYTES", str(len(small_file)))
    assert decompress(path).n_vertices == 42
    monkeypatch.setenv("SPECFRAME_MAX_INPUT_BYTES", "lots")
    with pytest.raises(CodecError, match="SPECFRAME_MAX_INPUT_BYTES='lots'"):
        decompress(path)


def test_the_signature_is_checked_before_the_file_is_read(tmp_path, monkeypatch):
    import specframe._util.files

    path = tmp_path / "big.sfc"
    with open(path, "wb") as fh:
        fh.write(b"solid cube\n")
        fh.truncate(200 * 2**20)  # sparse: 200 MiB that are never read
    monkeypatch.setattr(specframe._util.files, "read_input_bytes", lambda *a, **k: pytest.fail("the whole file was read"))
    with pytest.raises(CodecError, match=r"not a specframe compressed mesh \(the first 8 bytes are b'solid cu'"):
        _bounded(lambda: decompress(path), seconds=2)


def test_the_header_names_the_plugin_versions(small_file):
    versions = codec.read_header(small_file)["versions"]
    assert versions["dictionary:sgw_mhb"].startswith("specframe-spectral ")
    assert versions["solver:somp"].startswith("specframe-pursuit ")


def small_file_bytes() -> bytes:
    return compress(shapes.icosphere(1), 0.4, patch_size=20, hausdorff=False).to_bytes()
