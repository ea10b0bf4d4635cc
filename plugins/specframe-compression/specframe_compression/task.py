"""The study task ``compression`` (``specframe compare``; chapter 3).

A :class:`~specframe.plugin.interfaces.Task` plugin, registered through the plugin's entry points
(group ``specframe.tasks``). Its ``__init__`` parameters are what a study fixes or sweeps;
:meth:`CompressionTask.run` takes one mesh, one pipeline and a seed and returns the metrics of
:func:`specframe_compression.compress`.
"""

from __future__ import annotations

from typing import Any

from specframe.plugin.interfaces import Curve, Task, TaskResult
from specframe.plugin.params import check_bool, check_int
from specframe_compression.budget import check_ratio
from specframe_compression.encode import compress
from specframe_compression.format.quantize import DEFAULT_BITS, check_bits
from specframe_compression.patches import DEFAULT_PATCH_SIZE
from specframe_compression.pipeline import Pipeline
from specframe_compression.smoothing import check_smoothing

COMPRESSION_METRICS = ("combined_error", "geometric_error", "differential_error", "rms_error",
                       "hausdorff_distance", "bpv", "geometry_bpv", "connectivity_bpv", "accounted_ratio",
                       "n_atoms", "raw_patches", "n_patches")


class CompressionTask(Task):
    """Compress a mesh at a target ratio and measure errors and bits (``specframe compress``).

    Parameters
    ----------
    ratio : float in (0, 1]
        Target ratio Γ of eq. 3.3.8.
    patch_size : int
        Most vertices per METIS patch.
    bits : int
        Quantization grid (step = unit-area bounding-box diagonal / 2^bits).
    smoothing : "auto" or float in [0, 1]
        The decoder's smoothing filter; 0 = the method as published.
    hausdorff : bool
        Measure the Hausdorff distance (NaN when False).
    bpv, max_error : float, optional
        Targets instead of the ratio's rate (:func:`specframe_compression.compress`).
    keep_order : bool
        Keep the input's vertex order (default: traversal order).
    """

    name = "compression"
    summary = "compress by sparse coding of the coordinates in patches; errors (unit area) and bits per vertex"
    metrics = COMPRESSION_METRICS
    default_metrics = ("combined_error", "geometric_error", "rms_error", "bpv", "accounted_ratio")
    lower_is_better = ("combined_error", "geometric_error", "differential_error", "rms_error",
                       "hausdorff_distance", "bpv", "geometry_bpv")
    curves = (
        Curve("bpv", "combined_error", logy=True, title="rate–distortion: combined error against total bits per vertex"),
        Curve("ratio", "geometric_error", logy=True, title="geometric error against the target ratio Γ"),
    )

    def __init__(self, ratio: float = 0.2, patch_size: int = DEFAULT_PATCH_SIZE, bits: int = DEFAULT_BITS,
                 smoothing: "float | str" = "auto", hausdorff: bool = True, bpv: float | None = None,
                 max_error: float | None = None, keep_order: bool = False):
        from specframe_compression.encode import check_target

        check_ratio(ratio)
        check_int("patch_size", patch_size, low=4, owner=self.name)
        check_bits(bits)
        check_smoothing(smoothing)
        check_bool("hausdorff", hausdorff, owner=self.name)
        check_bool("keep_order", keep_order, owner=self.name)
        check_target(bpv, "bpv"), check_target(max_error, "max_error")
        self.bpv, self.max_error, self.keep_order = bpv, max_error, keep_order
        self.ratio = ratio
        self.patch_size = patch_size
        self.bits = bits
        self.smoothing = smoothing
        self.hausdorff = hausdorff

    def check_pipeline(self, *, dictionary=None, solver=None, dictionary_params=None, solver_params=None) -> None:
        """The decoder rebuilds the dictionary from connectivity: :meth:`Pipeline.make_dictionary` checks it."""
        pipeline = Pipeline(dictionary or "sgw_mhb", solver or "sormp", dict(dictionary_params or {}),
                            dict(solver_params or {}))
        pipeline.make_dictionary(), pipeline.make_solver()

    def run(self, mesh, *, dictionary=None, solver=None, dictionary_params=None, solver_params=None,
            seed: int = 0) -> TaskResult:
        result = compress(mesh, self.ratio, bpv=self.bpv, max_error=self.max_error, keep_order=self.keep_order,
                          dictionary=dictionary, solver=solver, dictionary_params=dictionary_params,
                          solver_params=solver_params, patch_size=self.patch_size, bits=self.bits,
                          smoothing=self.smoothing, hausdorff=self.hausdorff)
        report = result.report
        data = report.to_dict()
        metrics = {k: float(data[k]) for k in COMPRESSION_METRICS}
        info: dict[str, Any] = {"pipeline": report.pipeline, "smoothing": report.smoothing,
                                "file_bytes": report.file_bytes, "section_bytes": report.section_bytes,
                                "modes": report.modes, "vertex_order": report.vertex_order}
        if report.raw_reasons:
            info["raw_patches"] = report.raw_reasons
        timings = {"seconds": float(report.seconds), **{k: float(v) for k, v in report.seconds_by_stage.items()}}
        return TaskResult(metrics, timings, info)
