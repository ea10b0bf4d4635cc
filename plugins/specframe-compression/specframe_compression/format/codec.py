"""The compressed-mesh file (``.sfc``): what :func:`specframe_compression.compress` writes.

A container of :mod:`specframe_compression.format.container` (signature, format version, JSON header, checksummed
sections). The header holds everything needed to rebuild the dictionaries (pipeline names and
parameters, the canonical-basis tolerance), the quantization step, the unit-area frame and the
versions of specframe and of the plugins that wrote it. Sections (all integer streams entropy coded
by :func:`~specframe_compression.format.entropy.encode_ints` unless said):

======  ===================================================================================
CONN    the faces (:mod:`specframe_compression.format.faces`): in traversal order with the vertices
        renumbered (header ``vertex_order = "traversal"``, the default) or exactly in the input's
        order (``"input"``, ``--keep-order``)
LABL    the patch of every vertex, predicted from its smallest-index lower neighbour: symbol 0 =
        "same patch as the prediction", ``p + 1`` otherwise (:mod:`specframe_compression.format.labels`)
MODE    per patch, five integers (all bases, then all counts, …): base (0 = atoms, 1 = none), the
        number of atoms, the coefficient grid shift ``s`` (step ``Δ·2^s``), the residual grid shift
        plus one (0 = no residual; step ``Δ_r·2^j``) and the residual's predictor
SUPP    the atom patches' ascending supports, as per-context sorted gaps
        (:mod:`specframe_compression.format.supports`); empty for prefix-support solvers
COEF    the quantized coefficients of all atom patches: x of every row, then y, then z
RESI    the residual symbols of the patches that have one (prediction of the quantized remainder
        from earlier vertices, :mod:`specframe_compression.format.prediction`), x then y then z
RCHK    the encoder's fingerprint of its reconstruction, not entropy coded:
        ``u8 version (1) | u32 n_patches | 3 × f64 origin o | f64 diagonal D |
        n_patches × 3 × f32 sketch`` (little-endian): :mod:`specframe_compression.format.fingerprint`
======  ===================================================================================

Format 2.0 (this one) replaced the mode table, the support coding and the raw-coordinate section
(``RAWC``) of 1.x and added the traversal order; a 1.x file is refused by the container with a
message naming its version (:func:`~specframe_compression.format.container.read_container`).

The decoder rebuilds each patch mesh from CONN + LABL (:mod:`specframe_compression.patches`), each
dictionary from the patch's connectivity with canonical eigenbases, and returns
``A[:, support] · q Δ`` mapped back to the original frame. Any inconsistency (counts that do not add
up, an index outside the dictionary, a pipeline whose plugin is not installed) is a
:class:`~specframe.errors.CodecError` naming the file and the fix.

Hostile files. The checksums only prove that the bytes are those written; the decoder also checks
what they *say* before it spends anything on them. In this order: the header's counts (vertices,
faces, patches) against each other and against the counts each section says it holds (read without
decoding, and each refused if its payload could not hold it: :func:`~specframe_compression.format.entropy.ints_count`);
the pipeline's names and parameters by the plugins' own validation (e.g. ``n_scales`` at most
``specframe_spectral.dictionaries.MAX_SCALES``); then, after the small sections are decoded, every
patch against :data:`~specframe_compression.patches.MAX_PATCH_SIZE` and the header's patch size, every
atom count against the patch's size and its dictionary's size (``n_atoms(n_p)``, without building
it) and every atom index against that size. Only then is any dictionary built (one patch at a time,
only for patches that store atoms), so the work is bounded by the number of patches the bytes can
describe times the cost of a dictionary of at most :data:`~specframe_compression.patches.MAX_PATCH_SIZE`
vertices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from specframe.errors import CodecError, ParameterError, SpecframeError
from specframe.spectral.eigen import CANONICAL_RTOL
from specframe_compression.budget import check_ratio
from specframe_compression.format.faces import VERTEX_ORDERS, connectivity_counts, decode_connectivity
from specframe_compression.format.container import container_bytes, read_container
from specframe_compression.format.entropy import decode_ints, encode_ints, ints_count
from specframe_compression.format.fingerprint import Fingerprint
from specframe_compression.format.labels import decode_labels, encode_labels
from specframe_compression.format.supports import decode_supports, encode_supports, supports_count
from specframe_compression.format.quantize import check_bits
from specframe_compression.model import Frame, PatchCode
from specframe_compression.patches import MAX_PATCH_SIZE
from specframe_compression.pipeline import Pipeline

#: ``header["format"]`` of every file.
FORMAT_NAME = "specframe.compressed-mesh"

_BASES = {"atoms": 0, "none": 1}
_SECTIONS = ("CONN", "LABL", "MODE", "SUPP", "COEF", "RESI", "RCHK")
#: Bytes of the file by part (the report's ``section_bytes``): section tags of each part.
PARTS = {"connectivity": ("CONN",), "labels": ("LABL",), "modes": ("MODE",), "supports": ("SUPP",),
         "coefficients": ("COEF",), "residual": ("RESI",), "fingerprint": ("RCHK",)}
_FIX = ("the file is corrupt or was produced by an incompatible plugin version — compress the mesh again "
        "or decompress it with the specframe and plugins that wrote it")


def _versions(pipeline: Pipeline) -> dict[str, str]:
    from specframe import __version__
    from specframe.plugin import registry

    out = {"specframe": __version__}
    for kind, name in (("dictionary", pipeline.dictionary), ("solver", pipeline.solver)):
        try:
            out[f"{kind}:{name}"] = registry.provenance(kind, name)
        except Exception:  # the versions are informative only
            out[f"{kind}:{name}"] = "unknown"
    return out


def encode(result) -> bytes:
    """The file's bytes for a compression result (a :class:`~specframe_compression.model.CompressedMesh`
    whose ``data`` is not yet set)."""
    pipeline = result.pipeline
    prefix = pipeline.prefix_support()
    conn = result.connectivity
    header = {
        "format": FORMAT_NAME,
        "versions": _versions(pipeline),
        "pipeline": {**pipeline.to_dict(), "dictionary_params": pipeline.effective_dictionary_params()},
        "prefix_support": prefix,
        "canonical_rtol": CANONICAL_RTOL,
        "ratio": result.ratio,
        "bits": result.bits,
        "step": result.step,
        "residual_step": result.res_step,
        "smoothing": result.smoothing,
        "patch_size": result.patch_size,
        "n_vertices": int(conn.order.size),
        "n_faces": int(conn.faces.shape[0]),
        "n_patches": len(result.codes),
        "vertex_order": conn.vertex_order,
        "connectivity": conn.method,
        "target": result.target,
        "frame": {"centroid": list(result.frame.centroid), "scale": result.frame.scale},
    }
    codes = result.codes
    table = np.array([[_BASES[c.base] for c in codes], [c.q.shape[0] for c in codes],
                      [c.coef_shift for c in codes], [c.residual_shift + 1 for c in codes],
                      [c.predictor for c in codes]], dtype=np.int64)
    atom_codes = [c for c in codes if c.base == "atoms"]
    res_codes = [c for c in codes if c.residual_shift >= 0]
    sizes = np.bincount(result.labels, minlength=len(codes))
    coef = np.concatenate([c.q for c in atom_codes]) if atom_codes else np.zeros((0, 3), dtype=np.int64)
    resi = np.concatenate([c.residual for c in res_codes]) if res_codes else np.zeros((0, 3), dtype=np.int64)
    supp = b"" if prefix else encode_supports([c.support for c in atom_codes],
                                               [int(sizes[c.index]) for c in atom_codes], [c.m for c in atom_codes])
    sections = {
        "CONN": conn.data,
        "LABL": encode_ints(encode_labels(result.labels, conn.faces)),
        "MODE": encode_ints(table.reshape(-1)),
        "SUPP": supp,
        "COEF": encode_ints(coef.T.reshape(-1)),
        "RESI": encode_ints(resi.T.reshape(-1)),
        "RCHK": Fingerprint.of(result.frame.inverse(result.unit_reconstruction), np.asarray(result.labels),
                               len(codes)).to_bytes(),
    }
    return container_bytes(header, sections)


def section_sizes(data: bytes) -> dict[str, int]:
    """Bytes of each part of a file (:data:`PARTS`; ``header`` is the rest: signature, JSON header,
    section records, end marker), plus ``geometry`` (everything but the connectivity)."""
    container = read_container(data)
    out = {part: sum(len(container.sections.get(t, b"")) for t in tags) for part, tags in PARTS.items()}
    out["header"] = container.size - sum(out.values())
    out["geometry"] = container.size - out["connectivity"]
    return out


@dataclass
class DecodedFile:
    """A parsed compressed file, before the dictionaries are rebuilt.

    ``faces (f, 3)`` are in the file's vertex labels: ``vertex_order`` says which — ``"traversal"``
    (the default: vertices renumbered in the order the connectivity traversal meets them, faces in
    its order) or ``"input"`` (the input's vertex and face order, ``specframe compress --keep-order``).
    ``step``/``res_step``: the coefficient and residual grids; ``where`` names the file in messages;
    ``fingerprint`` is the encoder's RCHK; ``version`` the file's ``(major, minor)``.
    """

    header: dict
    pipeline: Pipeline
    faces: np.ndarray
    n_vertices: int
    labels: np.ndarray
    codes: list[PatchCode]
    step: float
    frame: Frame
    smoothing: float
    where: str = "<bytes>"
    fingerprint: Fingerprint | None = None
    version: tuple[int, int] = (2, 0)
    vertex_order: str = "traversal"
    res_step: float = 0.0

    def verify(self, vertices: np.ndarray) -> None:
        """Raise a CodecError unless the decoded ``vertices`` (input frame) match the encoder's fingerprint."""
        if self.fingerprint is not None:
            self.fingerprint.check(vertices, self.labels, self.where)


def _need(header: dict, key: str, kind, where: str):
    if key not in header or not isinstance(header[key], kind) or isinstance(header[key], bool) and kind is not bool:
        raise CodecError(f"{where}: the header has no valid {key!r}; the file is damaged or was not written by "
                         "`specframe compress`")
    return header[key]


def _count(header: dict, key: str, where: str, low: int, high: int) -> int:
    value = int(_need(header, key, int, where))
    if not low <= value <= high:
        raise CodecError(f"{where}: the header's {key} = {value} is outside {low}..{high}: {_FIX}")
    return value


def _written_by(header: dict) -> str:
    """What the header says wrote the file, for messages: ``"specframe 0.1.0, dictionary:… …"``."""
    versions = header.get("versions")
    if not isinstance(versions, dict) or not versions:
        return "unknown versions"
    return ", ".join(f"{k} {v}" if k == "specframe" else f"{k} from {v}" for k, v in list(versions.items())[:8])[:400]


def _pipeline_of(header: dict, where: str) -> Pipeline:
    """The header's pipeline, its names resolved and its parameters validated by the plugins."""
    pipe = _need(header, "pipeline", dict, where)
    for key in ("dictionary_params", "solver_params"):
        if key in pipe and not isinstance(pipe[key], dict):
            raise CodecError(f"{where}: the header's pipeline {key} is not an object: {_FIX}")
    try:
        pipeline = Pipeline.from_dict(pipe)
    except SpecframeError as exc:
        raise CodecError(f"{where}: {exc}") from None
    versions = _written_by(header)
    try:
        pipeline.make_dictionary(), pipeline.make_solver()
        prefix = pipeline.prefix_support()
    except ParameterError as exc:
        raise CodecError(f"{where}: the header's pipeline {pipeline.label} has parameters that the installed "
                         f"plugins refuse: {exc}. Written by {versions}; {_FIX}") from None
    except SpecframeError as exc:  # a plugin that is not installed, or cannot be loaded
        raise CodecError(f"{where}: written with the pipeline {pipeline.label} (by {versions}), which cannot be "
                         f"rebuilt here: {exc}. Install the plugins that wrote it (specframe plugins lists what is "
                         "installed)") from None
    except (TypeError, ValueError, ArithmeticError, LookupError, AttributeError, RecursionError) as exc:
        # a plugin whose own validation did not expect such a value: still the header's fault
        raise CodecError(f"{where}: the header's pipeline {pipeline.label} has parameters that the installed "
                         f"plugins cannot use ({type(exc).__name__}: {str(exc)[:200]}). Written by {versions}; "
                         f"{_FIX}") from None
    if _need(header, "prefix_support", bool, where) != prefix:
        raise CodecError(f"{where}: the header says prefix_support={header['prefix_support']} but the installed "
                         f"solver {pipeline.solver!r} says {prefix}: {_FIX}")
    return pipeline


def _section_count(container, tag: str, where: str) -> int:
    return ints_count(container.sections[tag], where=f"{where} section {tag!r}")


def _positive(header: dict, key: str, where: str) -> float:
    value = float(_need(header, key, (int, float), where))
    if not (np.isfinite(value) and value > 0):
        raise CodecError(f"{where}: the header's {key} {value!r} is not a positive number")
    return value


def decode(source) -> DecodedFile:
    """Parse a compressed file (path or bytes): every count and index is checked (module docstring),
    before any dictionary is built; raises :class:`~specframe.errors.CodecError`."""
    where = "<bytes>" if isinstance(source, (bytes, bytearray, memoryview)) else str(source)
    container = read_container(source)
    header = container.header
    if header.get("format") != FORMAT_NAME:
        raise CodecError(f"{where}: the header says format {header.get('format')!r}, not {FORMAT_NAME!r}")
    for tag in _SECTIONS:
        if tag not in container.sections:
            raise CodecError(f"{where}: section {tag!r} is missing; the file is damaged — compress the mesh again")
    # the header's scalars
    n = _count(header, "n_vertices", where, 3, 1 << 62)
    n_faces = _count(header, "n_faces", where, 1, 1 << 62)
    n_patches = _count(header, "n_patches", where, 1, n)
    patch_size = _count(header, "patch_size", where, 1, 1 << 62)
    step, res_step = _positive(header, "step", where), _positive(header, "residual_step", where)
    order = header.get("vertex_order")
    if order not in VERTEX_ORDERS:
        raise CodecError(f"{where}: the header's vertex_order {order!r} is not one of {VERTEX_ORDERS}: {_FIX}")
    try:
        check_ratio(_need(header, "ratio", (int, float), where))
        check_bits(_need(header, "bits", int, where))
    except ParameterError as exc:
        raise CodecError(f"{where}: the header is invalid: {exc}") from None
    rtol = header.get("canonical_rtol")
    if isinstance(rtol, bool) or not isinstance(rtol, (int, float)) or not 0 < rtol < 1:
        raise CodecError(f"{where}: the header's canonical-basis tolerance {rtol!r} is not in (0, 1): {_FIX}")
    frame_d = _need(header, "frame", dict, where)
    try:
        frame = Frame(tuple(float(c) for c in frame_d["centroid"]), float(frame_d["scale"]))
        if len(frame.centroid) != 3 or not np.all(np.isfinite(frame.centroid)) or not np.isfinite(frame.scale) \
                or frame.scale <= 0:
            raise ValueError
    except (KeyError, TypeError, ValueError):
        raise CodecError(f"{where}: the header's frame is invalid") from None
    smoothing = header.get("smoothing", 0.0)
    if isinstance(smoothing, bool) or not isinstance(smoothing, (int, float)) or not 0.0 <= smoothing <= 1.0:
        raise CodecError(f"{where}: the header's smoothing strength {smoothing!r} is not in [0, 1]")
    # the counts each section says it holds, against the header (nothing decoded yet)
    counted = connectivity_counts(container.sections["CONN"], order, where=f"{where} section 'CONN'")
    if counted is not None and counted != (n, n_faces):
        raise CodecError(f"{where}: the connectivity has {counted[0]} vertices and {counted[1]} faces but the "
                         f"header says {n} and {n_faces}")
    if _section_count(container, "LABL", where) != n:
        raise CodecError(f"{where}: section 'LABL' holds {_section_count(container, 'LABL', where)} patch labels "
                         f"for the header's {n} vertices")
    if _section_count(container, "MODE", where) != 5 * n_patches:
        raise CodecError(f"{where}: section 'MODE' has {_section_count(container, 'MODE', where)} entries, expected "
                         f"{5 * n_patches}")
    n_coef, n_res = _section_count(container, "COEF", where), _section_count(container, "RESI", where)
    if n_coef % 3 or n_res % 3 or n_res > 3 * n:
        raise CodecError(f"{where}: the coefficient and residual sections do not add up to the patch counts")
    fingerprint = Fingerprint.from_bytes(container.sections["RCHK"], n_patches, where)
    # the pipeline, validated by its plugins (no dictionary is built)
    pipeline = _pipeline_of(header, where)
    prefix = pipeline.prefix_support()
    dictionary = pipeline.make_dictionary()
    if not prefix and supports_count(container.sections["SUPP"], where=f"{where} section 'SUPP'") > n_coef // 3:
        raise CodecError(f"{where}: the support section holds more indices than there are coefficients")
    # the small sections: modes, labels, then the connectivity
    table = decode_ints(container.sections["MODE"], where=f"{where} section 'MODE'").reshape(5, n_patches)
    bases, counts, cshift, rshift, preds = table
    if np.any((bases != 0) & (bases != 1)) or np.any(counts < 0) or np.any(counts > n) \
            or np.any((cshift < 0) | (cshift > 40)) or np.any((rshift < 0) | (rshift > 41)) \
            or np.any((preds != 0) & (preds != 1)) or np.any((bases == 1) & (counts != 0)) \
            or np.any((bases == 1) & (rshift == 0)):
        raise CodecError(f"{where}: section 'MODE' is inconsistent with the patches")
    symbols = decode_ints(container.sections["LABL"], where=f"{where} section 'LABL'")
    if symbols.min(initial=0) < 0 or symbols.max(initial=0) > n_patches:
        raise CodecError(f"{where}: the patch labels do not match {n} vertices and {n_patches} patches")
    faces, n_conn = decode_connectivity(container.sections["CONN"], order, where=f"{where} section 'CONN'")
    if n_conn != n or faces.shape[0] != n_faces:
        raise CodecError(f"{where}: the connectivity has {n_conn} vertices and {faces.shape[0]} faces but the "
                         f"header says {n} and {n_faces}")
    labels = decode_labels(symbols, faces, n)
    if labels.max() != n_patches - 1 or np.unique(labels).size != n_patches:
        raise CodecError(f"{where}: the patch labels do not number {n_patches} patches")
    sizes = np.bincount(labels, minlength=n_patches)
    largest = int(sizes.max())
    if largest > min(patch_size, MAX_PATCH_SIZE):
        raise CodecError(f"{where}: a patch of {largest} vertices, but the header's patch size is {patch_size} and "
                         f"decoders rebuild patches of at most MAX_PATCH_SIZE = {MAX_PATCH_SIZE} vertices: {_FIX}")
    face_labels = labels[faces]
    inside = (face_labels[:, 0] == face_labels[:, 1]) & (face_labels[:, 1] == face_labels[:, 2])
    patch_faces = np.bincount(face_labels[inside, 0], minlength=n_patches)
    atom = bases == 0
    if np.any(atom & (counts > 0) & (patch_faces == 0)):
        raise CodecError(f"{where}: section 'MODE' is inconsistent with the patches")
    # atoms per patch: at most the patch's size and its dictionary's (asked without building it)
    m_of = {int(k): pipeline.n_atoms(dictionary, int(k)) for k in np.unique(sizes[atom])}
    limit = np.array([min(int(sizes[p]), m_of[int(sizes[p])] or int(sizes[p])) if atom[p] else 0
                      for p in range(n_patches)], dtype=np.int64)
    over = np.flatnonzero(counts > limit)
    if over.size:
        p = int(over[0])
        raise CodecError(f"{where}: patch {p} stores {int(counts[p])} atoms, but a patch of {int(sizes[p])} vertices "
                         f"is coded with at most {int(limit[p])} (its size and its dictionary's): {_FIX}")
    atom_rows = int(counts.sum())
    res_rows = int(sizes[rshift > 0].sum())
    if n_coef != 3 * atom_rows or n_res != 3 * res_rows:
        raise CodecError(f"{where}: the coefficient and residual sections do not add up to the patch counts")
    atom_ids = np.flatnonzero(atom)
    ms = [m_of[int(sizes[p])] or int(sizes[p]) for p in atom_ids]
    supports = None
    if not prefix:
        supports = decode_supports(container.sections["SUPP"], [int(sizes[p]) for p in atom_ids], ms,
                                   [int(counts[p]) for p in atom_ids], where=f"{where} section 'SUPP'")
    coef = decode_ints(container.sections["COEF"], where=f"{where} section 'COEF'").reshape(3, atom_rows).T
    resi = decode_ints(container.sections["RESI"], where=f"{where} section 'RESI'").reshape(3, res_rows).T
    codes = []
    a = r = 0
    support_of = dict(zip(atom_ids.tolist(), supports)) if supports is not None else {}
    for p in range(n_patches):
        k = int(counts[p])
        support = np.zeros(0, dtype=np.int64) if not atom[p] else \
            (np.arange(k, dtype=np.int64) if prefix else support_of[p])
        residual = None
        if rshift[p] > 0:
            residual = resi[r:r + int(sizes[p])]
            r += int(sizes[p])
        codes.append(PatchCode(p, "atoms" if atom[p] else "none", support, coef[a:a + k],
                               m=(m_of[int(sizes[p])] or 0) if atom[p] else 0, coef_shift=int(cshift[p]),
                               residual_shift=int(rshift[p]) - 1, predictor=int(preds[p]), residual=residual))
        a += k
    return DecodedFile(header, pipeline, faces, n, labels, codes, step, frame, float(smoothing), where=where,
                       fingerprint=fingerprint, version=container.version, vertex_order=order, res_step=res_step)


def read_header(source) -> dict:
    """The JSON header of a compressed file (checked like the whole file)."""
    return read_container(source).header
