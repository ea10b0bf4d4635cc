"""Hostile ``.sfc`` input to ``specframe decompress``: forged headers, paths that are not files, sizes past the limit.

Every case runs the real command under the harness's memory limit and timeout and must end in one
clear ``specframe: error:`` line, fast, without writing the output.
"""

from __future__ import annotations

import os
import struct
import time

import pytest

from specframe.mesh import generators as shapes
from specframe_compression import compress
from specframe_compression.format.container import FORMAT_VERSION, container_bytes, read_container

#: seconds within which a refusal must come (the command's start-up, numpy and scipy, included)
FAST = 30
#: a refusal needs no more than the interpreter and its libraries
MEM_MB = 1536


@pytest.fixture(scope="module")
def sfc() -> bytes:
    """A real small file: an icosphere in three patches, the default pipeline with atoms in every patch
    (``rate_distortion=False``: a 14-vertex patch is otherwise cheapest as predicted coordinates, which
    no dictionary parameter changes)."""
    return compress(shapes.icosphere(1), 0.4, patch_size=20, hausdorff=False, rate_distortion=False).to_bytes()


def _forge(data: bytes, **params) -> bytes:
    """``data`` with dictionary parameters replaced and every CRC recomputed: only the meaning is wrong."""
    container = read_container(data)
    header = dict(container.header)
    pipeline = dict(header["pipeline"])
    pipeline["dictionary_params"] = {**pipeline["dictionary_params"], **params}
    header["pipeline"] = pipeline
    forged = container_bytes(header, dict(container.sections))
    assert forged[:12] == data[:12] and read_container(forged).header == header  # a valid container
    return forged


def _decompress(cli, path, **kw):
    start = time.perf_counter()
    run = cli("decompress", str(path), "-o", "out.obj", timeout=FAST, mem_mb=kw.pop("mem_mb", MEM_MB), **kw)
    return run, time.perf_counter() - start


def test_the_real_file_decodes_under_the_same_limits(tmp_path, cli, sfc):
    (tmp_path / "m.sfc").write_bytes(sfc)
    run, _ = _decompress(cli, "m.sfc")
    cli.clean(run)
    assert (tmp_path / "out.obj").is_file()


@pytest.mark.parametrize("n_scales", [100000, 200])
def test_a_forged_number_of_scales_is_refused_fast(tmp_path, cli, sfc, n_scales):
    # 100000 scales took 35 s and 8.7 GB, and 200 decoded silently to another mesh
    (tmp_path / "forged.sfc").write_bytes(_forge(sfc, n_scales=n_scales))
    snap = cli.snapshot(tmp_path / "forged.sfc")
    run, seconds = _decompress(cli, "forged.sfc")
    cli.refused(run, rf"forged\.sfc: the header's pipeline .* refuse: SGWMHB: n_scales must be .*at most 32, "
                     rf"got {n_scales}")
    assert seconds < FAST and not (tmp_path / "out.obj").exists()
    cli.untouched(snap)


@pytest.mark.parametrize("params", [{"n_scales": 5}, {"lower": 2.5}])
def test_a_forged_but_valid_parameter_is_a_mismatch_not_another_mesh(tmp_path, cli, sfc, params):
    (tmp_path / "forged.sfc").write_bytes(_forge(sfc, **params))
    run, _ = _decompress(cli, "forged.sfc")
    # caught either where a support indexes past the forged (smaller) dictionary or by the fingerprint
    cli.refused(run, r"(the decoded mesh does not match the encoder's reconstruction \(file corrupt or produced by "
                     r"an incompatible plugin version\)|section 'SUPP': atom patch \d+ uses support context \d+ "
                     r"beyond its dictionary)")
    assert not (tmp_path / "out.obj").exists()


def test_dev_zero_is_refused(cli):
    run, _ = _decompress(cli, "/dev/zero")
    cli.refused(run, r"/dev/zero: is a device, not a compressed mesh file")


def test_a_symlink_to_dev_zero_is_refused(tmp_path, cli):
    (tmp_path / "zero.sfc").symlink_to("/dev/zero")
    run, _ = _decompress(cli, "zero.sfc")
    cli.refused(run, r"zero\.sfc: is a device")


def test_a_fifo_is_refused_without_blocking(tmp_path, cli):
    os.mkfifo(tmp_path / "pipe.sfc")  # nobody writes: opening it would block for ever
    run, _ = _decompress(cli, "pipe.sfc")
    cli.refused(run, r"pipe\.sfc: is a pipe \(FIFO\)")


def test_a_directory_is_refused(tmp_path, cli):
    (tmp_path / "folder.sfc").mkdir()
    run, _ = _decompress(cli, "folder.sfc")
    cli.refused(run, r"folder\.sfc: is a directory, not a compressed mesh file: give the path of a file inside it")


def test_a_symlink_loop_is_refused(tmp_path, cli):
    (tmp_path / "loop.sfc").symlink_to("loop.sfc")
    run, _ = _decompress(cli, "loop.sfc")
    cli.refused(run, r"loop\.sfc: a loop of symbolic links")


def test_a_file_past_the_input_limit_is_refused(tmp_path, cli, sfc):
    (tmp_path / "m.sfc").write_bytes(sfc)
    run, _ = _decompress(cli, "m.sfc", env={"SPECFRAME_MAX_INPUT_BYTES": str(len(sfc) - 1)})
    cli.refused(run, r"m\.sfc: .* larger than the input limit .*raise SPECFRAME_MAX_INPUT_BYTES")
    run, _ = _decompress(cli, "m.sfc", env={"SPECFRAME_MAX_INPUT_BYTES": str(len(sfc))})
    cli.clean(run)


def test_a_huge_file_that_is_not_sfc_is_refused_by_its_signature(tmp_path, cli):
    with open(tmp_path / "big.sfc", "wb") as fh:  # sparse: 1 GiB that must not be read (the limit is 1.5 GiB)
        fh.write(b"ply\nformat ascii 1.0\n")
        fh.truncate(2**30)
    run, _ = _decompress(cli, "big.sfc", mem_mb=MEM_MB)
    cli.refused(run, r"big\.sfc: not a specframe compressed mesh \(the first 8 bytes are b'ply\\nform")


def test_a_newer_format_is_refused(tmp_path, cli, sfc):
    major = FORMAT_VERSION[0]
    (tmp_path / "new.sfc").write_bytes(sfc[:8] + struct.pack("<HH", major + 1, 0) + sfc[12:])
    run, _ = _decompress(cli, "new.sfc")
    cli.refused(run, rf"new\.sfc: written by a newer specframe \(format {major + 1}\.0")
