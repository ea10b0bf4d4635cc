"""The results of compression: the unit-area :class:`Frame`, the :class:`PatchCode` of each patch,
the :class:`CompressionReport` and the :class:`CompressedMesh` that :func:`~specframe_compression.compress` returns.

Conventions: errors are measured on the unit-area mesh (:mod:`specframe.mesh.metrics`); ``bpv`` = bits per
vertex of the file (geometry: everything but the connectivity section; connectivity: that section).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from specframe.errors import CodecError, ParameterError
from specframe.mesh import Mesh
from specframe_compression.pipeline import Pipeline


def short_float(x: float) -> float:
    """``x`` rounded to 9 significant digits (so the header's JSON writes it in at most ~15 characters)."""
    return float(f"{float(x):.9g}")


@dataclass(frozen=True)
class Frame:
    """``V_unit = (V − centroid) · scale``: the unit-area frame of the method."""

    centroid: tuple[float, float, float]
    scale: float

    @classmethod
    def of(cls, mesh: Mesh) -> "Frame":
        areas = mesh.face_areas
        total = float(areas.sum())
        if not total > 0:
            raise ParameterError(f"{mesh!r} has zero surface area: it cannot be normalized to unit area for compression")
        centroid = (areas[:, None] * mesh.vertices[mesh.faces].mean(axis=1)).sum(0) / total
        # 9 significant digits: a short header, and any frame serves as long as both sides use it
        return cls(tuple(short_float(c) for c in centroid), short_float(1.0 / np.sqrt(total)))

    def forward(self, V: np.ndarray) -> np.ndarray:
        return (np.asarray(V, dtype=np.float64) - np.asarray(self.centroid)) * self.scale

    def inverse(self, U: np.ndarray) -> np.ndarray:
        return np.asarray(U, dtype=np.float64) / self.scale + np.asarray(self.centroid)


@dataclass
class PatchCode:
    """The code of one patch: a base and an optional residual.

    ``base``: ``"atoms"`` (``support (k,)`` ascending atom indices, ``q (k, 3)`` quantized
    coefficients on the grid ``Δ·2^coef_shift``) or ``"none"`` (nothing: ``support``/``q`` empty).
    ``residual_shift``: −1 for no residual, else the residual ``residual (n_p, 3)`` holds the
    prediction symbols (``predictor``, :mod:`specframe_compression.format.prediction`) of the
    quantized remainder on the grid ``Δ_r·2^residual_shift``. ``m``: dictionary size (0 if none was
    built); ``reconstruction (n_p, 3)`` the decoder's unit-area coordinates; ``reason`` why a patch
    has no atoms to choose from; ``label`` which candidate the base was; ``bits`` the estimated
    bits of its supports, coefficients and residual.
    """

    index: int
    base: str
    support: np.ndarray
    q: np.ndarray
    m: int = 0
    coef_shift: int = 0
    residual_shift: int = -1
    predictor: int = 0
    residual: np.ndarray | None = None
    reconstruction: np.ndarray | None = None
    reason: str = ""
    seconds: float = 0.0
    label: str = ""
    bits: dict = field(default_factory=dict)

    @property
    def mode(self) -> str:
        """``"atoms"``, ``"atoms+residual"`` or ``"residual"`` (coordinates predicted from neighbours)."""
        if self.base == "none":
            return "residual"
        return "atoms+residual" if self.residual_shift >= 0 else "atoms"


@dataclass
class CompressionReport:
    """What a compression achieved (all errors on the unit-area mesh; see :mod:`specframe.mesh.metrics`).

    ``section_bytes``: the file's bytes by part — ``connectivity``, ``labels``, ``modes``,
    ``supports``, ``coefficients``, ``residual``, ``fingerprint`` and ``header`` (signature, JSON
    header, section records) — summing to ``file_bytes``; ``section_bpv`` the same in bits per vertex.
    ``modes``: how many patches use each mode (``atoms``, ``atoms+residual``, ``residual``) and
    ``bases``: how many took their base from the pipeline's code or from Karni–Gotsman's.
    ``vertex_order``: ``"traversal"`` or ``"input"``; ``target`` what was asked (``ratio=…``,
    ``bpv=…``, ``max_error=…``); ``lagrange`` the λ of the choice (NaN under ``max_error``);
    ``max_vertex_error`` the largest ``‖v − v′‖``.
    """

    pipeline: str
    ratio: float
    accounted_ratio: float
    smoothing: float
    n_vertices: int
    n_faces: int
    n_patches: int
    raw_patches: int
    n_atoms: int
    bits: int
    file_bytes: int
    geometry_bytes: int
    connectivity_bytes: int
    geometry_bpv: float
    connectivity_bpv: float
    bpv: float
    geometric_error: float
    differential_error: float
    combined_error: float
    rms_error: float
    hausdorff_distance: float
    seconds: float
    seconds_by_stage: dict[str, float] = field(default_factory=dict)
    raw_reasons: list[str] = field(default_factory=list)
    section_bytes: dict[str, int] = field(default_factory=dict)
    section_bpv: dict[str, float] = field(default_factory=dict)
    modes: dict[str, int] = field(default_factory=dict)
    bases: dict[str, int] = field(default_factory=dict)
    vertex_order: str = "traversal"
    connectivity_method: str = ""
    target: str = ""
    lagrange: float = float("nan")
    max_vertex_error: float = float("nan")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def __str__(self) -> str:
        parts = ", ".join(f"{k} {v:.2f}" for k, v in self.section_bpv.items() if v > 0)
        lines = [
            f"pipeline           {self.pipeline} (target {self.target}; λ = {self.lagrange:.3g})",
            f"vertices / faces   {self.n_vertices:,} / {self.n_faces:,} in {self.n_patches} patches "
            f"({self.vertex_order} order, {self.connectivity_method})",
            "modes              " + ", ".join(f"{k} {v}" for k, v in self.modes.items() if v)
            + ("; bases " + ", ".join(f"{k} {v}" for k, v in self.bases.items() if v) if self.bases else ""),
            f"ratio              {self.ratio:.3f} target, {self.accounted_ratio:.3f} by eq. 3.3.8 "
            f"({self.n_atoms:,} atoms); smoothing filter α = {self.smoothing:g}",
            f"file               {self.file_bytes:,} bytes: {self.bpv:.2f} bpv = {self.geometry_bpv:.2f} geometry "
            f"+ {self.connectivity_bpv:.2f} connectivity ({self.bits}-bit grid)",
            f"bpv by part        {parts}",
            f"errors (unit area) geometric {self.geometric_error:.3e}, differential {self.differential_error:.3e}, "
            f"combined {self.combined_error:.3e}, RMS {self.rms_error:.3e}, max {self.max_vertex_error:.3e}, "
            f"Hausdorff {self.hausdorff_distance:.3e}",
            f"seconds            {self.seconds:.2f} ("
            + ", ".join(f"{k} {v:.2f}" for k, v in self.seconds_by_stage.items()) + ")",
        ]
        return "\n".join(lines)


@dataclass
class CompressedMesh:
    """A compressed mesh: codes, reconstruction and report; ``save(path)`` writes the file.

    Attributes: ``mesh`` (the input), ``frame`` (unit-area transform), ``pipeline``, ``ratio``,
    ``bits``, ``step`` (Δ), ``patch_size``, ``labels (n,)``, ``codes`` (one :class:`PatchCode` per
    patch), ``smoothing`` (α of the decoder's filter), ``unit_original``/``unit_reconstruction``
    ``(n, 3)`` (unit-area frame, after the filter), ``report``, ``data`` (the file's bytes),
    ``connectivity`` (:class:`~specframe_compression.format.faces.Connectivity`), ``res_step`` (Δ_r),
    ``target``.

    Everything per vertex is in the **file's vertex order**: ``vertex_order[i]`` is the input vertex
    that is vertex ``i`` of the file, of ``unit_original``/``unit_reconstruction`` and of the
    decoded mesh (the identity with ``keep_order=True``); ``faces`` are the coded faces in that order.
    """

    mesh: Mesh
    frame: Frame
    pipeline: Pipeline
    ratio: float
    bits: int
    step: float
    patch_size: int
    labels: np.ndarray
    codes: list[PatchCode]
    smoothing: float
    unit_original: np.ndarray
    unit_reconstruction: np.ndarray
    report: CompressionReport | None = None
    data: bytes = b""
    connectivity: Any = None
    res_step: float = 0.0
    target: str = ""

    @property
    def vertex_order(self) -> np.ndarray:
        """``(n,)``: file vertex ``i`` is input vertex ``vertex_order[i]``."""
        return self.connectivity.order

    @property
    def faces(self) -> np.ndarray:
        """The faces ``(f, 3)`` as coded, in the file's vertex labels."""
        return self.connectivity.faces

    @property
    def reconstruction(self) -> Mesh:
        """The decoded mesh in the input's frame, in the file's vertex order (what ``decompress`` returns)."""
        return Mesh(self.frame.inverse(self.unit_reconstruction), self.faces, source=self.mesh.source)

    def reconstruction_in_input_order(self) -> np.ndarray:
        """The decoded vertices ``(n, 3)`` (input frame) in the input's vertex order."""
        out = np.empty_like(self.unit_reconstruction)
        out[self.vertex_order] = self.frame.inverse(self.unit_reconstruction)
        return out

    @property
    def errors(self) -> np.ndarray:
        """Per-vertex error ``‖v − v′‖`` on the unit-area mesh, ``(n,)``."""
        from specframe.mesh.metrics import per_vertex_error

        return per_vertex_error(self.unit_original, self.unit_reconstruction)

    def to_bytes(self) -> bytes:
        """The bytes of the ``.sfc`` file (:mod:`specframe_compression.format.codec`)."""
        return self.data

    def save(self, path) -> int:
        """Write the compressed file (atomically); returns its size in bytes."""
        from specframe._util.atomic import write_bytes

        return write_bytes(path, self.data, error=CodecError, what="compressed file")
