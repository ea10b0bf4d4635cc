"""The compressed-mesh file (``.sfc``): what :func:`specframe.tasks.compress.compress` writes.

A container of :mod:`specframe.tasks.bitstream` (signature, format version, JSON header, checksummed
sections). The header holds everything needed to rebuild the dictionaries (pipeline names and
parameters, the canonical-basis tolerance), the quantization step, the unit-area frame and the
versions of specframe and of the plugins that wrote it. Sections (all integer streams entropy coded
by :func:`~specframe.tasks.bitstream.encode_ints` unless said):

======  ===================================================================================
CONN    the faces, lossless and in order (:func:`~specframe.tasks.bitstream.encode_faces`)
LABL    the patch of every vertex, predicted from its smallest-index lower neighbour: symbol 0 =
        "same patch as the prediction", ``p + 1`` otherwise (about 0.1–0.3 bit per vertex)
MODE    per patch: 0 = atoms, 1 = raw coordinates; then per patch the number of stored rows
SUPP    per atom patch, its ascending atom indices as gaps (first index, then differences − 1);
        empty for prefix-support solvers (Karni–Gotsman: the support is ``0 … k−1``)
COEF    the quantized coefficients of all atom patches: x of every row, then y, then z
RAWC    the quantized unit-area coordinates of the raw patches, in the same planar order
======  ===================================================================================

The decoder rebuilds each patch mesh from CONN + LABL (:mod:`specframe.tasks.patches`), each
dictionary from the patch's connectivity with canonical eigenbases, and returns
``A[:, support] · q Δ`` mapped back to the original frame. Any inconsistency (counts that do not add
up, an index outside the dictionary, a pipeline whose plugin is not installed) is a
:class:`~specframe.errors.CodecError` naming the file and the fix.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import CodecError, SpecframeError
from .compress import CompressedMesh, Frame, PatchCode
from .pipeline import Pipeline

#: ``header["format"]`` of every file.
FORMAT_NAME = "specframe.compressed-mesh"
#: The file name extension (not required to read).
SUFFIX = ".sfc"

_MODES = {"atoms": 0, "raw": 1}


# --------------------------------------------------------------------------------------------
# patch labels
# --------------------------------------------------------------------------------------------


def _label_predictors(faces: np.ndarray, n: int) -> np.ndarray:
    """For every vertex, the vertex whose label predicts its own: its smallest-index neighbour below
    it, else the previous vertex (−1 for vertex 0)."""
    F = np.asarray(faces, dtype=np.int64)
    a = np.concatenate([F[:, 0], F[:, 1], F[:, 2]])
    b = np.concatenate([F[:, 1], F[:, 2], F[:, 0]])
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    pred = np.arange(n, dtype=np.int64) - 1
    best = np.full(n, n, dtype=np.int64)
    np.minimum.at(best, hi, lo)
    has = best < n
    pred[has] = best[has]
    return pred


def encode_labels(labels: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Label symbols (see LABL above): ``(n,)`` int64."""
    labels = np.asarray(labels, dtype=np.int64)
    pred = _label_predictors(faces, labels.size)
    predicted = np.where(pred >= 0, labels[np.maximum(pred, 0)], 0)
    return np.where(labels == predicted, 0, labels + 1)


def decode_labels(symbols: np.ndarray, faces: np.ndarray, n: int) -> np.ndarray:
    pred = _label_predictors(faces, n)
    out = np.empty(n, dtype=np.int64)
    sym = symbols.tolist()
    pr = pred.tolist()
    for i in range(n):
        s = sym[i]
        out[i] = (out[pr[i]] if pr[i] >= 0 else 0) if s == 0 else s - 1
    return out


# --------------------------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------------------------


def _versions(pipeline: Pipeline) -> dict[str, str]:
    from .. import __version__, registry

    out = {"specframe": __version__}
    for kind, name in (("dictionary", pipeline.dictionary), ("solver", pipeline.solver)):
        try:
            info = registry.info(kind, name)
            out[f"{kind}:{name}"] = f"{info.distribution} {info.version}"
        except Exception:  # the versions are informative only
            out[f"{kind}:{name}"] = "unknown"
    return out


def encode(result: CompressedMesh) -> bytes:
    """The file's bytes for a compression result."""
    from .bitstream import container_bytes, encode_faces, encode_ints

    mesh = result.mesh
    pipeline = result.pipeline
    prefix = pipeline.prefix_support()
    from ..eigen import CANONICAL_RTOL

    header = {
        "format": FORMAT_NAME,
        "versions": _versions(pipeline),
        "pipeline": {**pipeline.to_dict(), "dictionary_params": pipeline.effective_dictionary_params()},
        "prefix_support": prefix,
        "canonical_rtol": CANONICAL_RTOL,
        "ratio": result.ratio,
        "bits": result.bits,
        "step": result.step,
        "smoothing": result.smoothing,
        "patch_size": result.patch_size,
        "n_vertices": mesh.n_vertices,
        "n_faces": mesh.n_faces,
        "n_patches": len(result.codes),
        "frame": {"centroid": list(result.frame.centroid), "scale": result.frame.scale},
    }
    modes = np.array([_MODES[c.mode] for c in result.codes], dtype=np.int64)
    counts = np.array([c.q.shape[0] for c in result.codes], dtype=np.int64)
    atom_codes = [c for c in result.codes if c.mode == "atoms"]
    raw_codes = [c for c in result.codes if c.mode == "raw"]
    gaps = []
    if not prefix:
        for c in atom_codes:
            if c.support.size:
                gaps.append(np.concatenate([c.support[:1], np.diff(c.support) - 1]))
    coef = np.concatenate([c.q for c in atom_codes]) if atom_codes else np.zeros((0, 3), dtype=np.int64)
    raw = np.concatenate([c.q for c in raw_codes]) if raw_codes else np.zeros((0, 3), dtype=np.int64)
    sections = {
        "CONN": encode_faces(mesh.faces, mesh.n_vertices),
        "LABL": encode_ints(encode_labels(result.labels, mesh.faces)),
        "MODE": encode_ints(np.concatenate([modes, counts])),
        "SUPP": encode_ints(np.concatenate(gaps) if gaps else np.zeros(0, dtype=np.int64)),
        "COEF": encode_ints(coef.T.reshape(-1)),
        "RAWC": encode_ints(raw.T.reshape(-1)),
    }
    return container_bytes(header, sections)


def section_sizes(data: bytes) -> dict[str, int]:
    """Bytes of the connectivity (CONN) and of everything else (geometry) in a file's bytes."""
    from .bitstream import read_container

    container = read_container(data)
    conn = len(container.sections.get("CONN", b""))
    return {"connectivity": conn, "geometry": container.size - conn}


def write_file(path, data: bytes) -> int:
    """Write ``data`` to ``path`` atomically (temporary file + rename); returns the byte count."""
    from ..atomic import write_bytes

    return write_bytes(path, data, error=CodecError, what="compressed file")


# --------------------------------------------------------------------------------------------
# reading
# --------------------------------------------------------------------------------------------


@dataclass
class DecodedFile:
    """A parsed compressed file, before the dictionaries are rebuilt."""

    header: dict
    pipeline: Pipeline
    faces: np.ndarray
    n_vertices: int
    labels: np.ndarray
    codes: list[PatchCode]
    step: float
    frame: Frame
    smoothing: float


def _need(header: dict, key: str, kind, where: str):
    if key not in header or not isinstance(header[key], kind) or isinstance(header[key], bool) and kind is not bool:
        raise CodecError(f"{where}: the header has no valid {key!r}; the file is damaged or was not written by "
                         "`specframe compress`")
    return header[key]


def decode(source) -> DecodedFile:
    """Parse a compressed file (path or bytes): every count and index is checked."""
    from .bitstream import decode_faces, decode_ints, read_container

    where = "<bytes>" if isinstance(source, (bytes, bytearray)) else str(source)
    container = read_container(source)
    header = container.header
    if header.get("format") != FORMAT_NAME:
        raise CodecError(f"{where}: the header says format {header.get('format')!r}, not {FORMAT_NAME!r}")
    for tag in ("CONN", "LABL", "MODE", "SUPP", "COEF", "RAWC"):
        if tag not in container.sections:
            raise CodecError(f"{where}: section {tag!r} is missing; the file is damaged — compress the mesh again")
    pipe = _need(header, "pipeline", dict, where)
    try:
        pipeline = Pipeline.from_dict(pipe)
    except SpecframeError as exc:
        raise CodecError(f"{where}: {exc}") from None
    try:
        pipeline.make_dictionary(), pipeline.make_solver()
    except SpecframeError as exc:
        versions = header.get("versions", {})
        raise CodecError(f"{where}: written with the pipeline {pipeline.label} ({versions}), which cannot be rebuilt "
                         f"here: {exc}. Install the plugins that wrote it (specframe plugins lists what is "
                         "installed)") from None
    step = float(_need(header, "step", (int, float), where))
    n = int(_need(header, "n_vertices", int, where))
    n_patches = int(_need(header, "n_patches", int, where))
    prefix = bool(header.get("prefix_support", False))
    frame_d = _need(header, "frame", dict, where)
    try:
        frame = Frame(tuple(float(c) for c in frame_d["centroid"]), float(frame_d["scale"]))
        if len(frame.centroid) != 3 or not np.isfinite(frame.scale) or frame.scale <= 0:
            raise ValueError
    except (KeyError, TypeError, ValueError):
        raise CodecError(f"{where}: the header's frame is invalid") from None
    if not (np.isfinite(step) and step > 0):
        raise CodecError(f"{where}: the header's quantization step {step!r} is not a positive number")
    smoothing = header.get("smoothing", 0.0)
    if isinstance(smoothing, bool) or not isinstance(smoothing, (int, float)) or not 0.0 <= smoothing <= 1.0:
        raise CodecError(f"{where}: the header's smoothing strength {smoothing!r} is not in [0, 1]")
    faces, n_faces_vertices = decode_faces(container.sections["CONN"])
    if n_faces_vertices != n or faces.shape[0] != int(header.get("n_faces", -1)):
        raise CodecError(f"{where}: the connectivity has {n_faces_vertices} vertices and {faces.shape[0]} faces but "
                         f"the header says {n} and {header.get('n_faces')}")
    symbols = decode_ints(container.sections["LABL"])
    if symbols.size != n or symbols.min(initial=0) < 0 or symbols.max(initial=0) > n_patches:
        raise CodecError(f"{where}: the patch labels do not match {n} vertices and {n_patches} patches")
    labels = decode_labels(symbols, faces, n)
    if n and (labels.max() != n_patches - 1 or np.unique(labels).size != n_patches):
        raise CodecError(f"{where}: the patch labels do not number {n_patches} patches")
    mode_counts = decode_ints(container.sections["MODE"])
    if mode_counts.size != 2 * n_patches:
        raise CodecError(f"{where}: section 'MODE' has {mode_counts.size} entries, expected {2 * n_patches}")
    modes, counts = mode_counts[:n_patches], mode_counts[n_patches:]
    sizes = np.bincount(labels, minlength=n_patches)
    if np.any((modes != 0) & (modes != 1)) or np.any(counts < 0) or np.any((modes == 1) & (counts != sizes)):
        raise CodecError(f"{where}: section 'MODE' is inconsistent with the patches")
    gaps = decode_ints(container.sections["SUPP"])
    coef = decode_ints(container.sections["COEF"])
    raw = decode_ints(container.sections["RAWC"])
    atom_rows = int(counts[modes == 0].sum())
    raw_rows = int(counts[modes == 1].sum())
    if coef.size != 3 * atom_rows or raw.size != 3 * raw_rows or (not prefix and gaps.size != atom_rows) \
            or np.any(gaps < 0):
        raise CodecError(f"{where}: the coefficient, support and raw sections do not add up to the patch counts")
    coef = coef.reshape(3, atom_rows).T
    raw = raw.reshape(3, raw_rows).T
    codes = []
    a = r = 0
    for p in range(n_patches):
        k = int(counts[p])
        if modes[p] == 1:
            codes.append(PatchCode(p, "raw", np.zeros(0, dtype=np.int64), raw[r:r + k]))
            r += k
            continue
        support = np.arange(k, dtype=np.int64) if prefix else np.cumsum(gaps[a:a + k] + 1) - 1
        codes.append(PatchCode(p, "atoms", support, coef[a:a + k]))
        a += k
    return DecodedFile(header, pipeline, faces, n, labels, codes, step, frame, float(smoothing))


def read_header(source) -> dict:
    """The JSON header of a compressed file (checked like the whole file)."""
    from .bitstream import read_container

    return read_container(source).header
