"""The low-level layer of the .sfc format: container, integer entropy coding, connectivity, quantizer.

Round trips, the exact error messages of every container defect, the rANS coder's closeness to the
entropy, and hypothesis fuzzing of every decoder: corrupt input gives a CodecError (or, where no
checksum can see the change, a valid result), never another exception, never a hang.
"""

from __future__ import annotations

import lzma
import os
import struct
import time
import zlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from specframe import Mesh

from specframe.mesh import generators as shapes
from specframe.errors import CodecError, ParameterError
from specframe_compression.format import connectivity, entropy, varint
from specframe_compression.format.container import HEADER_ZDICT
from specframe_compression.format import (
    END_MARKER, FORMAT_VERSION, MAGIC, CodecFileNotFoundError, Container, container_bytes, decode_faces,
    decode_ints, dequantize, encode_faces, encode_ints, ints_entropy_bits, quantize, read_container,
    write_container,
)
from specframe.testing.plugin import shared_meshes_dir

I64 = np.iinfo(np.int64)
HEADER = {"kind": "specframe-mesh", "n": 3, "scale": 0.25, "tags": ["a", "é"], "nested": {"ok": True, "x": None}}
SECTIONS = {"COEF": bytes(range(256)) * 3, "IDX_": b"\x00\x01\x02", "EMPT": b"", "F2_9": b"xyz" * 10}


def _meshes_dir():
    path = shared_meshes_dir()
    if path is None or not (path / "cow.obj").exists():
        pytest.skip("shared meshes not found (../shared/meshes/cow.obj)")
    return path


# --- container ------------------------------------------------------------------------------


def test_container_round_trip_bytes_and_path(tmp_path):
    data = container_bytes(HEADER, SECTIONS)
    assert data.startswith(MAGIC) and data.endswith(END_MARKER) and len(MAGIC) == 8
    c = read_container(data)
    assert isinstance(c, Container)
    assert c.version == FORMAT_VERSION and c.header == HEADER and c.size == len(data)
    assert c.sections == SECTIONS and list(c.sections) == list(SECTIONS)
    assert c.section_sizes() == {k: len(v) for k, v in SECTIONS.items()}
    path = tmp_path / "m.sfc"
    n = write_container(path, HEADER, SECTIONS)
    assert n == len(data) == path.stat().st_size and path.read_bytes() == data
    assert read_container(path) == c and read_container(str(path)) == c
    assert os.listdir(tmp_path) == ["m.sfc"]  # no temporary file left
    with pytest.raises(AttributeError):
        c.size = 3  # frozen


def _deflate(data: bytes) -> bytes:
    c = zlib.compressobj(9, zlib.DEFLATED, -15, 9, zlib.Z_DEFAULT_STRATEGY, HEADER_ZDICT)
    return c.compress(data) + c.flush()


def test_container_layout_is_as_documented():
    data = container_bytes({"a": 1, "b": [2]}, {"ABCD": b"hello"})
    head = _deflate(b'{"a":1,"b":[2]}')
    expected = (MAGIC + struct.pack("<HHI", 2, 0, len(head)) + head + struct.pack("<II", zlib.crc32(head), 1)
                + b"ABCD" + struct.pack("<QI", 5, zlib.crc32(b"hello")) + b"hello" + b"SFC-END\0")
    assert data == expected


def test_container_empty_header_and_no_sections():
    c = read_container(container_bytes({}, {}))
    assert c.header == {} and c.sections == {} and c.section_sizes() == {}


@pytest.mark.parametrize("header, words", [
    ({"x": float("nan")}, "NaN"), ({"x": (1, 2)}, "list"), ({"x": np.float64(1.0)}, "float()"),
    ({1: "a"}, "keys must be str"), ({"x": {1, 2}}, "JSON type"), ([1, 2], "must be a dict"),
])
def test_container_rejects_non_json_headers(header, words):
    with pytest.raises(CodecError, match=words) as info:
        container_bytes(header, {})
    assert isinstance(info.value, ParameterError)


@pytest.mark.parametrize("tag", ["coef", "CO", "COEFF", "CO-F", "ÉCOF", 1234])
def test_container_rejects_bad_tags(tag):
    with pytest.raises(CodecError, match="tag"):
        container_bytes({}, {tag: b""})


def test_container_rejects_non_bytes_payload():
    with pytest.raises(CodecError, match="bytes"):
        container_bytes({}, {"COEF": "text"})


def test_write_is_atomic_and_cleans_up(tmp_path, monkeypatch):
    path = tmp_path / "m.sfc"
    write_container(path, HEADER, SECTIONS)
    before = path.read_bytes()
    with pytest.raises(CodecError):  # invalid input: nothing is touched
        write_container(path, {"x": float("inf")}, {})
    assert path.read_bytes() == before and os.listdir(tmp_path) == ["m.sfc"]

    def broken_replace(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(CodecError, match="cannot write"):
        write_container(path, {"new": 1}, {})
    assert path.read_bytes() == before and os.listdir(tmp_path) == ["m.sfc"]


def test_write_into_missing_folder(tmp_path):
    with pytest.raises(CodecError, match="cannot write"):
        write_container(tmp_path / "nope" / "m.sfc", {}, {})


def _patch_version(data: bytes, major: int, minor: int) -> bytes:
    return data[:8] + struct.pack("<HH", major, minor) + data[12:]


def test_newer_minor_is_read_and_keeps_unknown_sections():
    data = _patch_version(container_bytes({"future": [1]}, {"COEF": b"1", "ZZZZ": b"unknown"}), 2, 7)
    c = read_container(data)
    assert c.version == (2, 7) and c.sections["ZZZZ"] == b"unknown"


def test_newer_major_is_refused():
    data = _patch_version(container_bytes({}, {}), 3, 0)
    with pytest.raises(CodecError, match=r"newer specframe \(format 3\.0; this version reads 2\.x\): upgrade"):
        read_container(data)


def test_older_major_is_refused():
    with pytest.raises(CodecError, match=r"old format 0\.3"):
        read_container(_patch_version(container_bytes({}, {}), 0, 3))
    with pytest.raises(CodecError, match=r"old format 1\.1, which this version \(format 2\.x\) no longer reads"):
        read_container(_patch_version(container_bytes({}, {}), 1, 1))


def test_wrong_magic(tmp_path):
    path = tmp_path / "cow.sfc"
    path.write_bytes(b"ply\nformat ascii 1.0\n")
    with pytest.raises(CodecError) as info:
        read_container(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: not a specframe compressed mesh") and "b'ply\\nform'" in msg
    assert "specframe compress" in msg


def test_text_mode_mangling_is_diagnosed():
    data = container_bytes(HEADER, SECTIONS).replace(b"\r\n", b"\n")
    with pytest.raises(CodecError, match="text-mode"):
        read_container(data)


def test_empty_file(tmp_path):
    (tmp_path / "e.sfc").write_bytes(b"")
    with pytest.raises(CodecError, match="empty"):
        read_container(tmp_path / "e.sfc")


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(CodecFileNotFoundError) as info:
        read_container(tmp_path / "missing.sfc")
    assert isinstance(info.value, FileNotFoundError) and isinstance(info.value, CodecError)
    assert "missing.sfc" in str(info.value)
    with pytest.raises(CodecError, match="directory"):
        read_container(tmp_path)
    with pytest.raises(CodecError):
        read_container(12)


def test_paths_that_are_not_regular_files_are_refused(tmp_path):
    fifo = tmp_path / "pipe.sfc"
    os.mkfifo(fifo)
    loop = tmp_path / "loop.sfc"
    loop.symlink_to(loop)
    for path, words in [("/dev/zero", "is a device"), (fifo, "FIFO"), (loop, "loop of symbolic links"),
                        (tmp_path, "is a directory")]:
        start = time.perf_counter()
        with pytest.raises(CodecError, match=words):
            read_container(path)
        assert time.perf_counter() - start < 2


def test_a_file_past_the_input_limit_is_refused(tmp_path, monkeypatch):
    path = tmp_path / "m.sfc"
    data = container_bytes(HEADER, SECTIONS)
    path.write_bytes(data)
    monkeypatch.setenv("SPECFRAME_MAX_INPUT_BYTES", str(len(data) - 1))
    with pytest.raises(CodecError, match=f"{path}: .* larger than the input limit"):
        read_container(path)
    monkeypatch.setenv("SPECFRAME_MAX_INPUT_BYTES", str(len(data)))
    assert read_container(path).size == len(data)


def test_the_signature_is_read_before_the_file(tmp_path, monkeypatch):
    import specframe._util.files

    path = tmp_path / "mesh.sfc"
    path.write_bytes(b"OFF\n" + b"0" * 10000)
    monkeypatch.setattr(specframe._util.files, "read_input_bytes", lambda *a, **k: pytest.fail("read whole"))
    with pytest.raises(CodecError, match="not a specframe compressed mesh"):
        read_container(path)
    path.write_bytes(MAGIC[:5])
    with pytest.raises(CodecError, match="truncated at byte 5"):
        read_container(path)


def _section_bounds(data: bytes) -> list[int]:
    """Byte offsets of every field boundary of a container (after each fixed field and section)."""
    (hlen,) = struct.unpack_from("<I", data, 12)
    pos = 16 + hlen + 8
    bounds = [8, 12, 16, 16 + hlen, 16 + hlen + 4, pos]
    (count,) = struct.unpack_from("<I", data, 16 + hlen + 4)
    for _ in range(count):
        (length,) = struct.unpack_from("<Q", data, pos + 4)
        bounds += [pos + 4, pos + 12, pos + 16, pos + 16 + length]
        pos += 16 + length
    return bounds


def test_truncated_at_every_boundary_and_every_byte():
    data = container_bytes(HEADER, SECTIONS)
    bounds = _section_bounds(data)
    assert bounds[-1] == len(data) - 8
    for cut in sorted(set(bounds) | set(range(1, len(data)))):
        with pytest.raises(CodecError) as info:
            read_container(data[:cut])
        msg = str(info.value)
        assert msg.startswith("<bytes>: truncated at byte"), (cut, msg)
        assert "copy it again" in msg
    with pytest.raises(CodecError, match=r"truncated at byte \d+ of \d+ \(section 'COEF' needs 768 bytes"):
        read_container(data[:bounds[8] + 10])


def test_truncation_message_names_the_file(tmp_path):
    path = tmp_path / "cut.sfc"
    path.write_bytes(container_bytes(HEADER, SECTIONS)[:-20])
    with pytest.raises(CodecError, match="cut.sfc: truncated"):
        read_container(path)


def test_flipped_header_byte():
    data = bytearray(container_bytes(HEADER, SECTIONS))
    data[20] ^= 0x01
    with pytest.raises(CodecError, match=r"<bytes>: the header is corrupt \(CRC32 mismatch"):
        read_container(bytes(data))


def test_flipped_byte_in_each_section():
    data = container_bytes(HEADER, SECTIONS)
    bounds = _section_bounds(data)
    for i, (tag, payload) in enumerate(SECTIONS.items()):
        start = bounds[6 + 4 * i + 2]
        if not payload:
            continue
        for offset in {0, len(payload) // 2, len(payload) - 1}:
            bad = bytearray(data)
            bad[start + offset] ^= 0x40
            with pytest.raises(CodecError, match=rf"<bytes>: section '{tag}' is corrupt \(CRC32 mismatch"):
                read_container(bytes(bad))


def test_trailing_bytes_and_missing_end_marker():
    data = container_bytes(HEADER, SECTIONS)
    with pytest.raises(CodecError, match="3 trailing bytes after the end marker"):
        read_container(data + b"abc")
    with pytest.raises(CodecError, match="missing end marker"):
        read_container(data[:-8] + b"SFC-EN\0\0")


def _raw_container(header: bytes, sections: list[tuple[bytes, bytes]]) -> bytes:
    header = _deflate(header)
    out = MAGIC + struct.pack("<HHI", 2, 0, len(header)) + header + struct.pack("<II", zlib.crc32(header),
                                                                                len(sections))
    for tag, payload in sections:
        out += tag + struct.pack("<QI", len(payload), zlib.crc32(payload)) + payload
    return out + END_MARKER


def test_duplicate_and_bad_tags_and_bad_json():
    with pytest.raises(CodecError, match="'COEF' at byte .* appears twice"):
        read_container(_raw_container(b"{}", [(b"COEF", b"1"), (b"COEF", b"2")]))
    with pytest.raises(CodecError, match="bad tag"):
        read_container(_raw_container(b"{}", [(b"co\x00f", b"1")]))
    with pytest.raises(CodecError, match="not valid JSON"):
        read_container(_raw_container(b"{not json", []))
    with pytest.raises(CodecError, match="not valid JSON"):
        read_container(_raw_container(b"\xff\xfe", []))
    with pytest.raises(CodecError, match="not valid JSON"):
        read_container(_raw_container(b'{"x": NaN}', []))
    with pytest.raises(CodecError, match="not an object"):
        read_container(_raw_container(b"[1, 2]", []))
    with pytest.raises(CodecError, match="not valid JSON"):
        read_container(_raw_container(b"[" * 100000 + b"]" * 100000, []))
    plain = _raw_container(b"{}", [])
    bad = plain[:12] + struct.pack("<I", 2) + b"{}" + struct.pack("<II", zlib.crc32(b"{}"), 0) + END_MARKER
    with pytest.raises(CodecError, match="does not inflate|not one DEFLATE stream"):
        read_container(bad)
    with pytest.raises(CodecError, match="at most 1048576 bytes"):  # a deflate bomb is refused
        read_container(_raw_container(b" " * (1 << 21) + b"{}", []))


def test_huge_bogus_lengths_are_refused_without_allocating():
    data = bytearray(_raw_container(b"{}", [(b"COEF", b"abc")]))
    h = len(_deflate(b"{}"))
    pos = 16 + h + 8
    data[pos + 4:pos + 12] = struct.pack("<Q", 2**63)
    with pytest.raises(CodecError, match="truncated"):
        read_container(bytes(data))
    data = bytearray(_raw_container(b"{}", []))
    data[16 + h + 4:16 + h + 8] = struct.pack("<I", 2**32 - 1)  # section count
    with pytest.raises(CodecError, match="truncated"):
        read_container(bytes(data))
    data = bytearray(_raw_container(b"{}", []))
    data[12:16] = struct.pack("<I", 2**32 - 1)  # header length
    with pytest.raises(CodecError, match="truncated"):
        read_container(bytes(data))


# --- integer arrays -------------------------------------------------------------------------

RNG = np.random.default_rng(1234)
INT_CASES = {
    "laplace": np.round(RNG.laplace(0, 4, 20000)).astype(np.int64),
    "geometric": RNG.geometric(0.2, 20000).astype(np.int64),
    "zeros": np.zeros(5000, dtype=np.int64),
    "many_zeros": np.zeros(2_000_000, dtype=np.int64),
    "empty": np.zeros(0, dtype=np.int64),
    "one": np.array([-7], dtype=np.int64),
    "extremes": np.array([I64.min, I64.max, 0, -1, 1, I64.min + 1, I64.max - 1] * 5, dtype=np.int64),
    "outliers": np.concatenate([np.round(RNG.laplace(0, 2, 5000)), [1e15, -3e17, 2.0**62, -2.0**62]]).astype(np.int64),
    "uniform64": RNG.integers(I64.min, I64.max, 2000, dtype=np.int64, endpoint=True),
    "indices": RNG.integers(0, 60000, 8000),
    "constant_big": np.full(3000, 123456789, dtype=np.int64),
    "constant_extreme": np.full(100, I64.min, dtype=np.int64),
    "sparse": np.where(RNG.random(100000) < 0.001, 5, 0).astype(np.int64),
}


@pytest.mark.parametrize("name", list(INT_CASES))
def test_ints_round_trip(name):
    v = INT_CASES[name]
    data = encode_ints(v)
    out = decode_ints(data)
    assert out.dtype == np.int64 and out.shape == v.shape and np.array_equal(out, v)
    u = varint.zigzag(v)
    lz = lzma.compress(varint.varints(u), format=lzma.FORMAT_RAW, filters=entropy._lzma_filters(26))
    assert len(data) <= 1 + 10 + 1 + len(lz)  # never worse than plain lzma of the varints


def test_ints_accepts_lists_and_small_dtypes():
    assert np.array_equal(decode_ints(encode_ints([3, -2, 0])), [3, -2, 0])
    v = np.arange(-100, 100, dtype=np.int8)
    assert np.array_equal(decode_ints(encode_ints(v)), v)
    assert np.array_equal(decode_ints(encode_ints(np.array([True, False]))), [1, 0])
    assert len(encode_ints([])) == 2


@pytest.mark.parametrize("bad", [np.zeros((2, 2), dtype=np.int64), np.array(3), np.array([0.5]), ["a"],
                                 np.array([2**64 - 1], dtype=np.uint64)])
def test_ints_rejects_non_vectors(bad):
    with pytest.raises(ParameterError):
        encode_ints(bad)


def test_rans_is_chosen_and_close_to_the_entropy():
    v = np.round(np.random.default_rng(7).laplace(0, 3, 50000)).astype(np.int64)
    data = encode_ints(v)
    assert entropy.ints_method(data) == "rANS"
    entropy_bytes = ints_entropy_bits(v) / 8
    assert len(data) <= 1.05 * entropy_bytes + 64
    assert len(data) >= entropy_bytes - 8  # sanity: nothing beats the order-0 entropy by much
    # and the rare large values cost their bits, not a huge table
    w = v.copy()
    w[::1000] = 10**12
    assert len(encode_ints(w)) <= 1.05 * ints_entropy_bits(w) / 8 + 50 * 6 + 64


def test_entropy_bits():
    assert ints_entropy_bits([]) == 0.0
    assert ints_entropy_bits([5, 5, 5]) == 0.0
    assert ints_entropy_bits([0, 0, 1, 1]) == pytest.approx(4.0)
    assert ints_entropy_bits([-1, 1, 0, 2]) == pytest.approx(8.0)


def test_ints_corrupt_count_is_refused_without_allocating():
    data = encode_ints(np.arange(100))
    body = data[1:]
    n_len = next(i for i, b in enumerate(body) if b < 0x80) + 1
    for count in (10**12, 2**63):
        head = bytearray([data[0]])
        varint.put_uvarint(head, count)
        with pytest.raises(CodecError, match="cannot fit"):
            decode_ints(bytes(head) + body[n_len:])


@pytest.mark.parametrize("name", ["laplace", "zeros", "many_zeros", "empty", "extremes", "sparse"])
def test_ints_count_reads_the_count_without_decoding(name):
    v = INT_CASES[name]
    assert entropy.ints_count(encode_ints(v)) == v.size


def test_ints_count_refuses_what_the_payload_cannot_hold():
    data = encode_ints(np.arange(100))
    head = bytearray([data[0]])
    varint.put_uvarint(head, 10**12)
    with pytest.raises(CodecError, match="cannot fit"):
        entropy.ints_count(bytes(head) + b"\x00" * 10)
    with pytest.raises(CodecError, match="unknown integer coding method 9"):
        entropy.ints_count(b"\x09\x00")


def test_faces_counts_reads_the_counts_without_decoding():
    mesh = shapes.icosphere(2)
    data = encode_faces(mesh.faces, mesh.n_vertices)
    assert connectivity.faces_counts(data) == (mesh.n_vertices, mesh.n_faces)
    # a face count that its gate stream does not back
    rd = varint.ByteReader(data, "x")
    rd.u8("format"), rd.uvarint("n_vertices"), rd.uvarint("n_faces")
    head = bytearray(data[:1])
    varint.put_uvarint(head, mesh.n_vertices)
    varint.put_uvarint(head, 10**9)
    forged = bytes(head) + data[rd.pos:]
    for decoder in (connectivity.faces_counts, decode_faces):
        with pytest.raises(CodecError, match="320 gates for 1000000000 faces"):
            decoder(forged)
    with pytest.raises(CodecError, match="unknown connectivity format"):
        connectivity.faces_counts(b"\x07" + data[1:])


@pytest.mark.parametrize("data", [b"", b"\x09\x00", b"\x01", b"\x01\x05", b"\x00\x03\x80\x80",
                                  b"\x00\x01" + b"\xff" * 11 + b"\x01", b"\x03\x01\x00\x00", b"\x02\x01xx"])
def test_ints_garbage(data):
    with pytest.raises(CodecError):
        decode_ints(data)


# --- connectivity ---------------------------------------------------------------------------


def _gen_meshes():
    return {
        "icosphere": shapes.icosphere(3),
        "torus": shapes.torus(major_sections=24, minor_sections=12),
        "cube": shapes.cube(2),
        "cad_part": shapes.cad_part(2),
        "hemisphere": shapes.hemisphere(2),
        "two_spheres": shapes.two_spheres(1),
    }


GEN = _gen_meshes()


def _faces_round_trip(F, n):
    data = encode_faces(F, n)
    G, m = decode_faces(data)
    assert m == n and G.dtype == np.int64 and G.shape == (len(F), 3)
    assert np.array_equal(G, np.asarray(F).reshape(-1, 3))
    return data


@pytest.mark.parametrize("name", list(GEN))
def test_faces_round_trip_generated(name):
    mesh = GEN[name]
    data = _faces_round_trip(mesh.faces, mesh.n_vertices)
    raw = lzma.compress(mesh.faces.astype(np.int32).tobytes(), preset=9 | lzma.PRESET_EXTREME)
    assert len(data) < len(raw)


def test_faces_round_trip_scrambled_orders_and_rotations():
    rng = np.random.default_rng(5)
    F = GEN["icosphere"].faces
    n = GEN["icosphere"].n_vertices
    _faces_round_trip(F[rng.permutation(len(F))], n)           # shuffled faces
    rot = rng.integers(0, 3, len(F))
    _faces_round_trip(np.stack([F[np.arange(len(F)), (rot + k) % 3] for k in range(3)], 1), n)
    flipped = F.copy()
    flipped[::3] = flipped[::3, ::-1]                           # inconsistent orientation
    _faces_round_trip(flipped, n)
    relabel = rng.permutation(n)                                # random vertex numbering
    _faces_round_trip(relabel[F], n)
    _faces_round_trip(F[::-1], n)


def test_faces_round_trip_odd_cases():
    _faces_round_trip(np.zeros((0, 3), dtype=np.int64), 0)
    _faces_round_trip(np.zeros((0, 3), dtype=np.int64), 17)
    _faces_round_trip(np.array([[0, 1, 2]]), 3)
    _faces_round_trip(np.array([[5, 9, 7]]), 1000)                          # isolated vertices
    _faces_round_trip(np.array([[0, 0, 0], [0, 0, 1], [1, 0, 0], [0, 1, 1]]), 2)  # degenerate
    _faces_round_trip(np.array([[0, 1, 2]] * 5 + [[2, 1, 0]] * 3), 3)      # duplicates, both sides
    book = np.array([[0, 1, k] for k in range(2, 40)] + [[1, 0, k] for k in range(2, 40)])
    _faces_round_trip(book, 40)                                             # non-manifold edge
    rng = np.random.default_rng(0)
    for n in (1, 2, 3, 5, 50):
        _faces_round_trip(rng.integers(0, n, (200, 3)), n)
    _faces_round_trip(np.array([[0, 1, 2], [2 ** 40, 3, 1]]), 2 ** 41)        # huge vertex count
    _faces_round_trip([[0, 1, 2], [2, 1, 3]], np.int64(4))


@pytest.mark.parametrize("F, n, words", [
    (np.array([[0, 1, 3]]), 3, "0..2"), (np.array([[-1, 0, 1]]), 3, "0..2"), (np.zeros((2, 4), int), 9, "shape"),
    (np.array([[0.0, 1.0, 2.0]]), 3, "integers"), (np.array([[0, 1, 2]]), -1, "n_vertices"), (np.zeros((0, 3), int), 2**63, "n_vertices"),
])
def test_faces_bad_input(F, n, words):
    with pytest.raises(ParameterError, match=words):
        encode_faces(F, n)


def test_decode_faces_checks_indices():
    data = encode_faces(np.array([[0, 1, 9], [9, 1, 2]]), 10)
    assert data[1] == 10  # uvarint n_vertices
    with pytest.raises(CodecError, match="out of range"):
        decode_faces(data[:1] + bytes([5]) + data[2:])
    with pytest.raises(CodecError):
        decode_faces(data + b"\x00")
    with pytest.raises(CodecError):
        decode_faces(b"\x07" + data[1:])


def test_faces_shared_meshes_bits_per_vertex():
    folder = _meshes_dir()
    limits = {"cow.obj": 11.0, "fandisk.obj": 14.5, "horse.ply": 26.5}
    for name, limit in limits.items():
        if not (folder / name).exists():
            continue
        mesh = Mesh.load(folder / name)
        F, n = mesh.faces, mesh.n_vertices
        data = encode_faces(F, n)
        G, m = decode_faces(data)
        assert m == n and np.array_equal(G, F)
        bpv = 8 * len(data) / n
        lz = 8 * len(lzma.compress(F.astype(np.int32).tobytes(), preset=9 | lzma.PRESET_EXTREME)) / n
        assert bpv < limit and bpv < lz / 2, (name, bpv, lz)


# --- quantization ---------------------------------------------------------------------------


def test_quantize_round_trip_and_rounding():
    x = np.random.default_rng(2).normal(0, 10, (50, 3))
    for step in (1e-3, 0.1, 7.0):
        q = quantize(x, step)
        assert q.dtype == np.int64 and q.shape == x.shape
        assert np.all(np.abs(dequantize(q, step) - x) <= step / 2 * (1 + 1e-9))
    assert quantize(np.array([0.5, 1.5, 2.5, -0.5, -1.5]), 1.0).tolist() == [0, 2, 2, 0, -2]  # half to even
    d = dequantize(np.array([1, -2]), 0.5)
    assert d.dtype == np.float64 and d.tolist() == [0.5, -1.0]
    assert quantize(np.zeros(0), 1.0).shape == (0,)
    assert quantize(np.array([9.2e18]), 1.0)[0] == 9200000000000000000


@pytest.mark.parametrize("x, step", [
    ([np.nan], 1.0), ([np.inf], 1.0), ([1e300], 1e-10), ([9.3e18], 1.0), ([1.0], 0.0), ([1.0], -1.0),
    ([1.0], float("nan")), ([1.0], "a"),
])
def test_quantize_errors(x, step):
    with pytest.raises(CodecError) as info:
        quantize(np.array(x), step)
    assert isinstance(info.value, ParameterError)


# --- fuzzing --------------------------------------------------------------------------------

FUZZ_CONTAINER = container_bytes({"k": [1, 2, 3], "s": "text"}, {"COEF": bytes(range(40)), "IDX_": b"ab", "E___": b""})
FUZZ_INTS = [encode_ints(v) for v in (INT_CASES["laplace"][:300], INT_CASES["outliers"][-40:],
                                      INT_CASES["extremes"], np.zeros(50, np.int64), np.arange(20) * 1000,
                                      np.tile(np.arange(50), 40), np.tile(RNG.integers(-300, 300, 400), 3))]
FUZZ_FACES = [encode_faces(shapes.icosphere(1).faces, 42), encode_faces(GEN["torus"].faces[:60], GEN["torus"].n_vertices),
              encode_faces(np.random.default_rng(1).integers(0, 9, (30, 3)), 9)]


@st.composite
def mutated(draw, samples):
    data = bytearray(draw(st.sampled_from(samples)))
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["truncate", "flip", "insert", "delete", "set"]))
        pos = draw(st.integers(0, max(0, len(data) - 1)))
        if op == "truncate":
            del data[pos:]
        elif op == "flip" and data:
            data[pos] ^= 1 << draw(st.integers(0, 7))
        elif op == "set" and data:
            data[pos] = draw(st.sampled_from([0, 1, 0x7F, 0x80, 0xFF]))
        elif op == "insert":
            data[pos:pos] = draw(st.binary(min_size=1, max_size=8))
        elif data:
            del data[pos:pos + draw(st.integers(1, 8))]
    return bytes(data)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated([FUZZ_CONTAINER]))
def test_fuzz_container(data):
    original = read_container(FUZZ_CONTAINER)
    try:
        c = read_container(data)
    except CodecError:
        return
    # only what no checksum covers may change (tags, the minor version); never payloads or header
    assert c.header == original.header
    assert list(c.sections.values()) == list(original.sections.values())
    assert c.version[0] == 2 and c.size == len(data)


def test_fuzz_samples_cover_every_method():
    assert {entropy.ints_method(d) for d in FUZZ_INTS} == {"raw", "rANS", "zlib", "lzma"}


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated(FUZZ_INTS))
def test_fuzz_decode_ints(data):
    t = time.perf_counter()
    try:
        out = decode_ints(data)
    except CodecError:
        return
    finally:
        assert time.perf_counter() - t < 30.0  # a guard against endless loops, not a speed test
    assert out.dtype == np.int64 and out.ndim == 1


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated(FUZZ_FACES))
def test_fuzz_decode_faces(data):
    t = time.perf_counter()
    try:
        F, n = decode_faces(data)
    except CodecError:
        return
    finally:
        assert time.perf_counter() - t < 30.0  # a guard against endless loops, not a speed test
    assert F.dtype == np.int64 and F.ndim == 2 and F.shape[1] == 3
    assert F.size == 0 or (F.min() >= 0 and F.max() < n)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.integers(I64.min, I64.max), max_size=60))
def test_fuzz_ints_round_trip(values):
    v = np.array(values, dtype=np.int64)
    assert np.array_equal(decode_ints(encode_ints(v)), v)


@settings(max_examples=100, deadline=None)
@given(st.integers(1, 12).flatmap(lambda n: st.tuples(st.just(n), st.lists(
    st.tuples(*[st.integers(0, n - 1)] * 3), max_size=40))))
def test_fuzz_faces_round_trip(case):
    n, faces = case
    _faces_round_trip(np.array(faces, dtype=np.int64).reshape(-1, 3), n)
