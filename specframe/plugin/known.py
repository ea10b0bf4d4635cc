"""The plugins of specframe's own distributions: which one to install for a missing name.

When a name is not installed, the registry looks it up here to say ``pip install DISTRIBUTION``
instead of only listing what is available. A third-party plugin needs no entry: its users know
where it comes from.
"""

from __future__ import annotations

#: ``kind -> {name: distribution}`` for every plugin the specframe project publishes.
KNOWN_PLUGINS: dict[str, dict[str, str]] = {
    "laplacian": {
        "graph": "specframe",
        "cotangent": "specframe",
        "robust": "specframe-robust",
    },
    "dictionary": {name: "specframe-spectral" for name in ("mhb", "sgw", "sgw_mhb")},
    "solver": {name: "specframe-pursuit" for name in (
        "mp", "omp", "smp", "somp", "ormp", "sormp", "l1", "cd", "truncation", "sklearn_omp", "sklearn_lasso_lars")},
    "signal": {name: "specframe-signals" for name in (
        "hks", "wks", "mean_curvature", "gaussian_curvature", "biharmonic_distance", "heat_kernel",
        "diffusion_distance")},
    "descriptor": {name: "specframe-features" for name in (
        "sgw_region", "d2", "conformal_factor", "sdf", "patch_spectrum")},
    "shape_descriptor": {name: "specframe-retrieval" for name in (
        "bow", "ss_bow", "fss_bow", "bofg", "si_hks", "shapedna", "d2")},
    "matcher": {name: "specframe-matching" for name in ("hkt", "hierarchical", "zoomout")},
    "task": {
        "compression": "specframe-compression",
        "inpainting": "specframe-inpainting",
        "detection": "specframe-features",
        "correspondence": "specframe-matching",
        "retrieval": "specframe-retrieval",
    },
}


def distribution_of(kind: str, name: str) -> str | None:
    """The distribution that provides the built-in plugin ``name`` of ``kind``, or ``None``."""
    return KNOWN_PLUGINS.get(kind, {}).get(name)
