"""``|W_f(t, i)|``: the spectral graph wavelet coefficients of a signal at J scales (eq. 5.4.4), per mesh.

``W_f(t, i) = Σ_l g(t λ_l) f̂(l) χ_l(i)`` with the kernel ``g`` of eq. 5.4.3 at scales log-spaced from
``t_1 = upper/λ*`` to ``t_J = lower/λ*`` (the method: 40 and 2), on the cotangent Laplacian of the unit-box
shape. Two spectra (``spectrum``):

* ``"full"`` — the method's: the sum runs over the **whole** spectrum and ``λ* = λmax``, evaluated by the
  core's Chebyshev filtering (:func:`specframe.spectral.filters.sgwt_analysis`). ``λmax`` grows as ``1/h²``
  with the edge length ``h``, so the bands sit at other frequencies of the surface on a coarser or
  re-triangulated copy, and the finest scales are where noise lives.
* ``"eigenbasis"`` — the sum runs over the first ``m`` eigenpairs (the region field's, ``m = 300``) and
  ``λ* = λ_m``: band-limited wavelets, exact through the basis, whose scales are fixed frequencies of the
  surface (``λ_m`` of the unit-box shape converges under refinement), so that the same surface gives the
  same coefficients at any resolution and triangulation, and noise above ``λ_m`` never enters.

A signal with several channels (``hks`` gives one per time) contributes ``J`` rows per channel. Kept in the
core's HDF5 cache.
"""

from __future__ import annotations

import numpy as np

from specframe.errors import ComputationError

from .cached import cached_arrays

SPECTRA = ("eigenbasis", "full")


def signal_values(shape, signal, signal_params: dict | None = None) -> np.ndarray:
    """``(n, c)`` finite values of the named (or given) Signal on ``shape``."""
    from specframe.plugin.registry import resolve

    component = resolve("signal", signal, **(signal_params or {}))
    f = np.asarray(component.compute(shape), dtype=np.float64)
    f = f[:, None] if f.ndim == 1 else f
    if f.ndim != 2 or f.shape[0] != shape.n_vertices or not np.all(np.isfinite(f)):
        raise ComputationError(f"the signal {component.name!r} returned {f.shape} values (finite: "
                               f"{bool(np.all(np.isfinite(f)))}); a region descriptor needs (n,) or (n, c) finite values")
    return f


def _band_limited(shape, f: np.ndarray, n_scales: int, lower: float, upper: float, laplacian,
                  n_eigenvectors: int):
    """``(J+1, n, c)`` SGW coefficients through the first ``n_eigenvectors`` eigenpairs, ``λ* = λ_m``."""
    from specframe.spectral.filters import sgwt_analysis
    from specframe_signals import spectral_data

    data = spectral_data(shape, n_eigenvectors, laplacian, True, who="sgw_region (spectrum='eigenbasis')")
    return sgwt_analysis(f, basis=data, method="exact", lambda_max=data.lambda_max, n_scales=n_scales,
                         lower=lower, upper=upper).values


def wavelet_magnitudes(shape, signal, signal_params: dict | None, n_scales: int, lower: float, upper: float,
                       laplacian, spectrum: str = "full", n_eigenvectors: int = 300,
                       scaling: bool = False) -> np.ndarray:
    """``(J·c, n)``: ``|W_f(t_j, i)|``, scale-major within each channel (cached per mesh); with ``scaling``,
    ``((J+1)·c, n)``: each channel's scaling-function coefficients ``|Σ_l h(λ_l) f̂(l) χ_l(i)|`` (Hammond et
    al.'s low-pass ``h``) first, then its ``J`` wavelet scales."""
    n = shape.n_vertices

    def compute() -> dict[str, np.ndarray]:
        from specframe.spectral.filters import sgwt_analysis

        f = signal_values(shape, signal, signal_params)
        if spectrum == "eigenbasis":
            values = _band_limited(shape, f, n_scales, lower, upper, laplacian, n_eigenvectors)
        else:
            values = sgwt_analysis(f, shape=shape, n_scales=n_scales, lower=lower, upper=upper,
                                   laplacian=laplacian).values
        values = np.asarray(values) if scaling else np.asarray(values)[1:]   # (J+1 or J, n, c)
        return {"magnitudes": np.ascontiguousarray(np.abs(values).transpose(2, 0, 1).reshape(-1, n))}

    params = {"signal": str(signal), "signal_params": {k: repr(v) for k, v in (signal_params or {}).items()},
              "n_scales": int(n_scales), "lower": float(lower), "upper": float(upper), "laplacian": str(laplacian)}
    if spectrum != "full":                                # keys of the method's spectrum stay as they were
        params.update(spectrum=str(spectrum), n_eigenvectors=int(n_eigenvectors))
    if scaling:
        params.update(scaling=True)
    return cached_arrays(shape, "sgw_magnitudes", params, compute, {"magnitudes": (None, n)})["magnitudes"]
