"""The :class:`~specframe_compression.model.CompressionReport` of a compression: sizes by part, modes,
errors, timings."""

from __future__ import annotations

import numpy as np

from specframe_compression.model import CompressionReport

_ORDER = ("connectivity", "labels", "modes", "supports", "coefficients", "residual", "fingerprint", "header")


def build_report(result, sizes: dict[str, int], errors, *, accounted: float, lam: float, seconds: float,
                 stages: dict[str, float], tables) -> CompressionReport:
    """The report of ``result`` (a :class:`~specframe_compression.model.CompressedMesh` whose ``data``
    is written): ``sizes`` from :func:`~specframe_compression.format.codec.section_sizes`, ``errors``
    from :func:`specframe.mesh.metrics.error_report`; the worker stage times are summed over patches
    (``patch:…``, process seconds, not wall time)."""
    codes = result.codes
    n = int(result.unit_original.shape[0])
    data = result.data
    modes = {"atoms": 0, "atoms+residual": 0, "residual": 0}
    bases = {"pipeline": 0, "kg": 0}
    for c in codes:
        modes[c.mode] += 1
        if c.base == "atoms":
            bases["kg" if c.label.startswith("kg") else "pipeline"] += 1
    for tb in tables:
        for k, v in tb.stages.items():
            stages[f"patch:{k}"] = stages.get(f"patch:{k}", 0.0) + float(v)
    section_bytes = {k: int(sizes.get(k, 0)) for k in _ORDER}
    per_vertex = np.linalg.norm(result.unit_original - result.unit_reconstruction, axis=1)
    no_atoms = [c for c in codes if c.base == "none"]
    conn = result.connectivity
    return CompressionReport(
        pipeline=result.pipeline.label, ratio=result.ratio, accounted_ratio=accounted, smoothing=result.smoothing,
        n_vertices=n, n_faces=int(result.faces.shape[0]), n_patches=len(codes), raw_patches=len(no_atoms),
        n_atoms=int(sum(c.q.shape[0] for c in codes if c.base == "atoms")), bits=result.bits,
        file_bytes=len(data), geometry_bytes=len(data) - section_bytes["connectivity"],
        connectivity_bytes=section_bytes["connectivity"],
        geometry_bpv=8.0 * (len(data) - section_bytes["connectivity"]) / n,
        connectivity_bpv=8.0 * section_bytes["connectivity"] / n, bpv=8.0 * len(data) / n,
        geometric_error=errors.geometric, differential_error=errors.differential, combined_error=errors.combined,
        rms_error=errors.rms, hausdorff_distance=errors.hausdorff, seconds=seconds, seconds_by_stage=stages,
        raw_reasons=[f"patch {c.index}: {c.reason}" for c in no_atoms if c.reason],
        section_bytes=section_bytes, section_bpv={k: 8.0 * v / n for k, v in section_bytes.items()},
        modes=modes, bases=bases, vertex_order=conn.vertex_order, connectivity_method=conn.method,
        target=result.target, lagrange=float(lam), max_vertex_error=float(per_vertex.max(initial=0.0)),
    )
