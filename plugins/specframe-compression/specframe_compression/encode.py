"""Mesh compression by sparse approximation of the vertex coordinates, patch by patch (chapter 3),
with rate–distortion decisions per patch.

``compress(mesh, ratio)`` runs the method end to end:

1. the mesh is normalized to unit surface area (area-weighted centroid at the origin), the frame in
   which the method measures errors; the transform is stored so the decoder returns the original
   frame;
2. the connectivity is coded in traversal order and the vertices are renumbered in that order
   (:mod:`specframe_compression.format.faces`; ``keep_order=True`` keeps the input's order), so that
   the geometry below is coded in traversal order too;
3. each connected component is partitioned by METIS into patches of at most ``patch_size`` vertices
   (:mod:`specframe_compression.patches`);
4. on each patch the pipeline's dictionary is built from the patch's **graph** Laplacian (connectivity
   only, so the decoder rebuilds it) and the solver codes the three coordinate functions under the
   atom budget of eq. 3.3.8 (:mod:`specframe_compression.budget`); from that code, the Karni–Gotsman
   truncations and a residual layer (the quantized remainder predicted from neighbours) the
   patch's rate–distortion options are tabulated (:mod:`specframe_compression.rd`);
5. one Lagrange multiplier λ picks in every patch the option of least ``D + λR``; λ comes from
   the target: ``ratio`` (Γ) — the file is no larger than the pipeline's own code at Γ would be;
   ``bpv`` — the file's bits per vertex; ``max_error`` — every vertex within that distance of its
   original (the residual's grid is set by it, and the options of fewest bits are taken);
6. coefficients and residuals are quantized on grids shared by all patches (seams do not open);
   the reconstruction is the decoder's;
7. optionally (``smoothing="auto"``, the default; off under ``max_error``) a decoder-side smoothing
   filter with the strength chosen by the encoder (:mod:`specframe_compression.smoothing`).

The result, :class:`~specframe_compression.model.CompressedMesh`, holds the reconstruction (in the
file's vertex order), the report (real file size by part, errors, timings) and writes the file of
:mod:`specframe_compression.format.codec`.

Conventions: errors are measured on the unit-area mesh (:mod:`specframe.mesh.metrics`); ``bpv`` = bits per
vertex of the file (geometry: everything but the connectivity section; connectivity: that section).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from specframe.errors import ParameterError
from specframe.mesh import Mesh
from specframe.mesh.metrics import error_report
from specframe_compression.budget import ACCOUNTING_BITS, check_ratio, code_bits
from specframe_compression.format.codec import encode, section_sizes
from specframe_compression.format.entropy import encode_ints
from specframe_compression.format.faces import encode_connectivity
from specframe_compression.format.labels import encode_labels
from specframe_compression.format.quantize import DEFAULT_BITS, check_bits, quantization_step
from specframe_compression.model import CompressedMesh, Frame, short_float
from specframe_compression.parallel import map_patches
from specframe_compression.patch_coding import Targets, analyse_patch, finish_patch
from specframe_compression.patches import DEFAULT_PATCH_SIZE, MAX_PATCH_SIZE, partition, patches
from specframe_compression.pipeline import DEFAULT_DICTIONARY_PARAMS, DEFAULT_SOLVER_PARAMS, Pipeline
from specframe_compression.rd import LAMBDA_RANGE, RESIDUAL_FINER, cheapest, solve_lambda
from specframe_compression.report import build_report
from specframe_compression.smoothing import check_smoothing, choose_smoothing, smooth

#: Bits of the header and section records a bits-per-vertex target reserves at first (deflated JSON
#: header and section records, about 250 bytes); the passes below correct it by the real size.
_HEADER_BITS = 8 * 250
#: Rate-control passes of a ``bpv`` target (decide, write, compare the real size, decide again).
_RATE_PASSES = 6


def check_target(value, name: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ParameterError(f"{name} must be a positive number, got {value!r}")
    return float(value)


def resolve_pipeline(pipeline, dictionary, solver, dictionary_params, solver_params) -> Pipeline:
    """The pipeline ``compress`` uses: the given one, else the names (default: the best measured)."""
    if pipeline is None:
        params = dictionary_params if dictionary_params is not None or dictionary is not None \
            else DEFAULT_DICTIONARY_PARAMS
        sparams = solver_params if solver_params is not None or solver is not None else DEFAULT_SOLVER_PARAMS
        pipeline = Pipeline(dictionary or "sgw_mhb", solver or "sormp", dict(params or {}), dict(sparams or {}))
    pipeline.make_dictionary(), pipeline.make_solver()  # resolve names and parameters before any work
    return pipeline


def compress(mesh: Mesh, ratio: float = 0.2, *, bpv: float | None = None, max_error: float | None = None,
             keep_order: bool = False, dictionary: str | None = None, solver: str | None = None,
             dictionary_params: dict | None = None, solver_params: dict | None = None,
             pipeline: Pipeline | None = None, patch_size: int = DEFAULT_PATCH_SIZE, bits: int = DEFAULT_BITS,
             smoothing: "float | str" = "auto", rate_distortion: bool = True, jobs: int = 1,
             progress: bool = False, hausdorff: bool = True) -> CompressedMesh:
    """Compress ``mesh`` (see the module docstring): :func:`analyse`, then :meth:`Analysis.encode`.

    Parameters
    ----------
    mesh : Mesh
    ratio : float in (0, 1]
        Γ of eq. 3.3.8 (0.2 = 20 %): every patch's atom budget (the pipeline's largest code), and
        (without ``bpv``/``max_error``) the rate: the file is at most as large as the pipeline's own
        code at Γ.
    bpv : float, optional
        Target bits per vertex of the whole file (connectivity included); the report has the real size.
    max_error : float, optional
        Every vertex of the reconstruction within this Euclidean distance of its original, on the
        unit-area mesh (the frame of every error in the report); the smoothing filter is off.
    keep_order : bool
        Keep the input's vertex and face order (costlier connectivity); default: traversal order.
    dictionary, solver : str
        Registry names (default ``sgw_mhb`` with ``n_scales=6, lower=1.0`` when no dictionary is
        named, and ``sormp``), with ``dictionary_params``/``solver_params``; or a whole ``pipeline``
        (:data:`~specframe_compression.pipeline.NAMED_PIPELINES`).
    patch_size : int
        Most vertices per patch (METIS); at most :data:`MAX_PATCH_SIZE`.
    bits : int
        Coefficient grid: step ``Δ = d / 2^bits`` (``d`` the unit-area bounding-box diagonal); the
        residual grids are ``Δ/16 · 2^j``, ``j = 0..12`` (options), except under ``max_error``.
    smoothing : "auto" or float in [0, 1]
        Strength α of the decoder-side smoothing filter (0 = off).
    rate_distortion : bool
        False: every patch stores the pipeline's own code at its Γ budget on the grid Δ (the method
        as published, e.g. for Table 3.1 at equal Γ); no per-patch choice, no residual; only ``ratio``.
    jobs : int
        Local processes coding patches in parallel (each with one patch in memory at a time).
    progress : bool
        A progress bar over patches on stderr.
    hausdorff : bool
        Compute the Hausdorff distance for the report (NaN when False).
    """
    bpv = check_target(bpv, "bpv")
    if bpv is not None and max_error is not None:
        raise ParameterError("give one target: bpv (the file's size) or max_error (every vertex's error), not both")
    if not rate_distortion and bpv is not None:
        raise ParameterError("a bpv target needs the rate-distortion choice (rate_distortion=True); without it the "
                             "ratio alone sets each patch's code")
    analysis = analyse(mesh, ratio, max_error=max_error, keep_order=keep_order,
                       pipeline=resolve_pipeline(pipeline, dictionary, solver, dictionary_params, solver_params),
                       patch_size=patch_size, bits=bits, smoothing=smoothing, rate_distortion=rate_distortion,
                       jobs=jobs, progress=progress)
    return analysis.encode(bpv=bpv, hausdorff=hausdorff)


@dataclass
class Analysis:
    """Everything the encoder computes before it decides (the expensive part): the connectivity in
    its order, the patches and each patch's rate–distortion options. :meth:`encode` then writes a
    file for any ``bpv`` target (or the ratio's rate) in a fraction of the time, so a
    rate–distortion curve costs one analysis."""

    mesh: Mesh
    frame: Frame
    pipeline: Pipeline
    ratio: float
    bits: int
    step: float
    patch_size: int
    labels: np.ndarray
    parts: list
    tables: list
    unit: np.ndarray
    conn: object
    targets: Targets
    smoothing: "float | str"
    max_error: float | None
    stages: dict = field(default_factory=dict)
    seconds: float = 0.0

    def encode(self, *, bpv: float | None = None, hausdorff: bool = True) -> CompressedMesh:
        """The compressed file for a ``bpv`` target (default: the analysis' ratio or max_error)."""
        bpv = check_target(bpv, "bpv")
        if bpv is not None and (self.max_error is not None or not self.targets.rate_distortion):
            raise ParameterError("a bpv target needs an analysis with the rate-distortion choice and no max_error")
        t0 = time.perf_counter()
        stages = dict(self.stages)
        n, faces, tables = self.mesh.n_vertices, self.conn.faces, self.tables
        if self.max_error is not None:
            target = f"max_error={self.max_error:g}"
        elif bpv is not None:
            target = f"bpv={bpv:g}"
        else:
            target = f"ratio={self.ratio:g}" + ("" if self.targets.rate_distortion else " (method only)")
        t = time.perf_counter()
        lam = float("nan")
        budget = 0.0
        if self.max_error is not None or not self.targets.rate_distortion:
            choice = cheapest(tables)  # under max_error every option bounds the error; without RD there is one
        elif bpv is not None:
            fixed = 8.0 * (len(self.conn.data) + len(encode_ints(encode_labels(self.labels, faces)))
                           + 12 * len(self.parts)) + _HEADER_BITS
            budget = bpv * n - fixed
            lam, choice = solve_lambda(tables, budget)
        else:
            budget = sum(tb.reference[1] if np.isfinite(tb.reference[1]) else float(tb.R.min()) for tb in tables)
            lam, choice = solve_lambda(tables, budget)
        stages["decide"] = time.perf_counter() - t
        best = None
        under, over = None, None  # (budget, real bits) pairs that met / missed a bpv target
        for attempt in range(_RATE_PASSES):
            t = time.perf_counter()
            result = self._finish(choice, target)
            result.lagrange = lam
            stages["smoothing"] = stages.get("smoothing", 0.0) + result.seconds_smoothing
            stages["write"] = stages.get("write", 0.0) + time.perf_counter() - t - result.seconds_smoothing
            if bpv is None:
                best = result
                break
            # the rate model is an estimate: steer the geometry budget by what the file really took
            # (secant steps, then bisection between a budget that met the target and one that missed it)
            goal, real = bpv * n, 8.0 * len(result.data)
            if real <= goal:
                if best is None or len(result.data) > len(best.data) or 8.0 * len(best.data) > goal:
                    best = result
                under = (budget, real) if under is None or budget > under[0] else under
                if real > 0.97 * goal or lam <= LAMBDA_RANGE[0]:
                    break
            else:
                over = (budget, real) if over is None or budget < over[0] else over
                if best is None:
                    best = result
                if lam >= LAMBDA_RANGE[1]:
                    break  # even the cheapest choice misses: the connectivity and header alone exceed it
            t = time.perf_counter()
            budget = 0.5 * (under[0] + over[0]) if under is not None and over is not None \
                else budget - (real - 0.985 * goal)
            lam, choice = solve_lambda(tables, budget)
            stages["decide"] += time.perf_counter() - t
        result = best
        seconds = self.seconds + time.perf_counter() - t0
        t = time.perf_counter()
        errors = error_report(self.unit, result.unit_reconstruction, faces, hausdorff=hausdorff)
        stages["metrics"] = time.perf_counter() - t
        prefix = self.pipeline.prefix_support()
        # eq. 3.3.8 of the atoms (a patch without atoms counts as its raw coordinates); the residuals are
        # outside the method's accounting (their real bits are in the report)
        accounted = sum(code_bits(c.q.shape[0], c.m, prefix=prefix) if c.base == "atoms"
                        else 3 * p.n_vertices * ACCOUNTING_BITS for c, p in zip(result.codes, self.parts)) \
            / (3.0 * n * ACCOUNTING_BITS)
        result.report = build_report(result, section_sizes(result.data), errors, accounted=float(accounted),
                                     lam=result.lagrange, seconds=seconds, stages=stages, tables=tables)
        return result

    def _finish(self, choice, target: str) -> CompressedMesh:
        """The chosen codes, the reconstruction (smoothed), the file's bytes."""
        unit, faces, targets = self.unit, self.conn.faces, self.targets
        codes = [finish_patch(p, unit[p.vertices], tb, int(c), targets)
                 for p, tb, c in zip(self.parts, self.tables, choice)]
        recon = np.empty_like(unit)
        for p, code in zip(self.parts, codes):
            recon[p.vertices] = code.reconstruction
        t = time.perf_counter()
        alpha = choose_smoothing(unit, recon, faces) if self.smoothing == "auto" else self.smoothing
        recon = smooth(recon, faces, alpha)
        result = CompressedMesh(self.mesh, self.frame, self.pipeline, self.ratio, self.bits, self.step,
                                int(self.patch_size), self.labels, codes, alpha, unit, recon, connectivity=self.conn,
                                res_step=targets.res_step, target=target)
        result.seconds_smoothing = time.perf_counter() - t
        result.data = encode(result)
        return result


def analyse(mesh: Mesh, ratio: float = 0.2, *, max_error: float | None = None, keep_order: bool = False,
            pipeline: Pipeline | None = None, patch_size: int = DEFAULT_PATCH_SIZE, bits: int = DEFAULT_BITS,
            smoothing: "float | str" = "auto", rate_distortion: bool = True, jobs: int = 1,
            progress: bool = False) -> Analysis:
    """Steps 1–4 of the module docstring (parameters as :func:`compress`'s)."""
    ratio = check_ratio(ratio)
    bits = check_bits(bits)
    smoothing = check_smoothing(smoothing)
    max_error = check_target(max_error, "max_error")
    if not rate_distortion and max_error is not None:
        raise ParameterError("a max_error target needs the rate-distortion choice (rate_distortion=True)")
    if not isinstance(mesh, Mesh):
        raise ParameterError(f"compress needs a specframe.Mesh, got {type(mesh).__name__}")
    pipeline = resolve_pipeline(pipeline, None, None, None, None)
    stages: dict[str, float] = {}
    t0 = time.perf_counter()
    frame = Frame.of(mesh)
    conn = encode_connectivity(mesh.faces, mesh.n_vertices, keep_order=bool(keep_order))
    unit = frame.forward(mesh.vertices)[conn.order]
    faces = conn.faces
    stages["connectivity"] = time.perf_counter() - t0
    t = time.perf_counter()
    step = short_float(quantization_step(unit, bits))
    labels = partition(faces, mesh.n_vertices, patch_size)
    largest = int(np.bincount(labels).max())
    if largest > MAX_PATCH_SIZE:
        raise ParameterError(f"patch_size={patch_size} gives a patch of {largest} vertices, above MAX_PATCH_SIZE = "
                             f"{MAX_PATCH_SIZE}, the largest patch a decoder rebuilds (its dictionary needs a dense "
                             f"eigenbasis of n_p² doubles): use patch_size ≤ {MAX_PATCH_SIZE} (the method's is "
                             f"1000)")
    parts = patches(faces, labels)
    stages["partition"] = time.perf_counter() - t
    if max_error is not None:
        targets = Targets(step, short_float(2.0 * max_error / math.sqrt(3.0) * (1 - 1e-8)), ratio, res_shifts=(0,),
                          residual_only=True)
        smoothing = 0.0
    else:
        targets = Targets(step, short_float(step / 2 ** RESIDUAL_FINER), ratio,
                          rate_distortion=bool(rate_distortion))
    t = time.perf_counter()
    args = [(p, unit[p.vertices], pipeline, targets) for p in parts]
    tables = map_patches(analyse_patch, args, jobs=jobs, progress=progress, desc="compress")
    stages["code"] = time.perf_counter() - t
    return Analysis(mesh, frame, pipeline, ratio, bits, step, int(patch_size), labels, parts, tables, unit, conn,
                    targets, smoothing, max_error, stages, time.perf_counter() - t0)
