"""Forged ``.sfc`` headers (any values, CRC recomputed): the decoder gives a fast CodecError or the
mesh the encoder reconstructed, nothing else."""

from __future__ import annotations

import time

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from specframe.errors import CodecError
from specframe.mesh import generators as shapes
from specframe_compression import compress, decompress
from specframe_compression.format import codec, fingerprint
from specframe_compression.format.container import container_bytes, read_container

_HEADER_KEYS = ["n_vertices", "n_faces", "n_patches", "patch_size", "step", "bits", "ratio", "smoothing",
                "canonical_rtol", "prefix_support", "frame", "format", "pipeline", "versions", "residual_step",
                "vertex_order", "connectivity", "target"]
_PIPELINE_KEYS = ["dictionary", "solver", "dictionary_params", "solver_params"]
_PARAM_KEYS = ["n_scales", "lower", "upper", "method", "order", "tol", "scaling", "dtype", "n_eigenvectors",
               "fraction", "sgw_eigenvectors", "laplacian", "bogus"]
_values = st.one_of(
    st.integers(-(2**70), 2**70),
    st.sampled_from([0, 1, 2, 3, 5, 19, 20, 33, 42, 80, 200, 100000, 2**31, 2**63]),
    st.floats(allow_nan=False, allow_infinity=False),
    st.sampled_from([0.0, 0.3, 0.5, 1.0, 1.5, 2.5, 40.0, 1e-300, 1e300]),
    st.booleans(), st.none(), st.text(max_size=6),
    st.sampled_from(["exact", "chebyshev", "auto", "graph", "robust", "float32", "somp", "smp", "truncation", "mhb",
                     "sgw", "sgw_mhb", "traversal", "input", "in-order", "edgebreaker"]),
    st.lists(st.integers(-3, 3), max_size=3),
    st.fixed_dictionaries({"centroid": st.lists(st.floats(-1e3, 1e3), min_size=2, max_size=4),
                           "scale": st.floats(-1, 10)}),
)


@st.composite
def _header_edits(draw):
    edits = []
    for _ in range(draw(st.integers(1, 3))):
        where = draw(st.sampled_from(["top", "pipeline", "dictionary_params", "solver_params"]))
        key = draw(st.sampled_from(_HEADER_KEYS if where == "top" else _PIPELINE_KEYS if where == "pipeline"
                                   else _PARAM_KEYS))
        edits.append((where, key, draw(_values)))
    return edits


_SFC: dict = {}


def _small_sfc():
    if not _SFC:
        result = compress(shapes.icosphere(1), 0.4, patch_size=20, hausdorff=False)
        _SFC.update(data=result.to_bytes(), vertices=result.reconstruction.vertices)
    return _SFC


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_header_edits())
def test_forged_sfc_headers_give_a_codec_error_or_the_encoders_mesh(edits):
    """Any header values, CRC recomputed: a fast CodecError, or the mesh the encoder reconstructed."""
    sfc = _small_sfc()
    container = read_container(sfc["data"])
    header = {**container.header, "pipeline": {**container.header["pipeline"]}}
    pipe = header["pipeline"]
    pipe["dictionary_params"] = dict(pipe["dictionary_params"])
    pipe["solver_params"] = dict(pipe["solver_params"])
    for where, key, value in edits:
        target = header if where == "top" else pipe if where == "pipeline" else pipe[where]
        if not isinstance(target, dict):
            continue
        target[key] = value
    data = container_bytes(header, dict(container.sections))
    start = time.perf_counter()
    try:
        decoded = decompress(data)
    except CodecError:
        assert time.perf_counter() - start < 10
        return
    # accepted: the fingerprint vouches for it (every coordinate within its tolerance on these patches)
    D = fingerprint.Fingerprint.of(sfc["vertices"], codec.decode(sfc["data"]).labels, 3).diagonal
    assert np.abs(decoded.vertices - sfc["vertices"]).max() <= 20 * fingerprint.RECONSTRUCTION_RTOL * D


_RD: dict = {}


def _rd_sfc():
    """A file with every new section in use: atoms with residuals, residual-only patches with the
    parallelogram predictor, per-context supports (a torus of 162 vertices at 60 bpv, 10-bit grid)."""
    if not _RD:
        result = compress(shapes.torus(major_sections=18, minor_sections=9), bpv=60, bits=10, patch_size=40,
                          hausdorff=False)
        modes = {c.mode for c in result.codes}
        assert {"atoms+residual", "residual"} <= modes and any(c.predictor == 1 for c in result.codes)
        _RD.update(data=result.to_bytes(), vertices=result.reconstruction.vertices,
                   labels=codec.decode(result.to_bytes()).labels, n=result.report.n_patches)
    return _RD


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(["CONN", "LABL", "MODE", "SUPP", "COEF", "RESI"]), st.data())
def test_forged_sections_give_a_codec_error_or_the_encoders_mesh(tag, data):
    """Any bytes of a section (CRC recomputed): a fast CodecError, or the mesh the encoder reconstructed."""
    sfc = _rd_sfc()
    container = read_container(sfc["data"])
    sections = dict(container.sections)
    raw = bytearray(sections[tag])
    op = data.draw(st.sampled_from(["flip", "set", "truncate", "insert", "delete"]))
    pos = data.draw(st.integers(0, max(0, len(raw) - 1)))
    if op == "flip" and raw:
        raw[pos] ^= 1 << data.draw(st.integers(0, 7))
    elif op == "set" and raw:
        raw[pos] = data.draw(st.sampled_from([0, 1, 2, 0x7F, 0x80, 0xFF]))
    elif op == "truncate":
        del raw[pos:]
    elif op == "insert":
        raw[pos:pos] = data.draw(st.binary(min_size=1, max_size=6))
    elif raw:
        del raw[pos:pos + data.draw(st.integers(1, 6))]
    sections[tag] = bytes(raw)
    forged = container_bytes(container.header, sections)
    start = time.perf_counter()
    try:
        decoded = decompress(forged)
    except CodecError:
        assert time.perf_counter() - start < 10
        return
    D = fingerprint.Fingerprint.of(sfc["vertices"], sfc["labels"], sfc["n"]).diagonal
    assert decoded.n_vertices == len(sfc["vertices"])
    assert np.abs(decoded.vertices - sfc["vertices"]).max() <= 20 * fingerprint.RECONSTRUCTION_RTOL * D
