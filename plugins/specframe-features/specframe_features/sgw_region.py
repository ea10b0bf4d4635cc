"""``sgw_region``: the multi-scale, multi-level region descriptor of the method (eq. 5.4.9).

For a region of scope ``S`` around a centre, ``L = n_bands`` dense contours at levels ``S·j/L`` cut it
into bands ``b_j = {i : S(j−1)/L < D(c, i) ≤ S j/L}`` (the centre is in ``b_1``). A row is

``[ W_{t_1}^{b_1} … W_{t_1}^{b_L}, …, W_{t_J}^{b_1} … W_{t_J}^{b_L} | p^{c_1} … p^{c_L} | ds^{c_1} … ds^{c_L} ]``

* ``W_t^b = Σ_{i ∈ b} w_i |W_f(t, i)|`` (eq. 5.4.7) with the wavelet magnitudes of
  :mod:`specframe_features.wavelets`; ``w_i`` is the vertex's area (``weighting="area"``, the default:
  the same surface gives the same sum at any resolution) or 1 (``"count"``, the method's literal sum);
* ``p^c`` the perimeter of contour ``c`` (all its components);
* ``ds^c`` the distribution (``bins`` bins, ``trim`` trimmed at each end, eq. 5.4.8) of the distances from
  the contour's points to their barycentre.

Perimeters are in units of the shape's √area (``lengths="sqrt_area"``, the default: intrinsic, so that
two poses of a shape, whose unit boxes differ — the camel-gallop poses' unit-box areas span 0.54 to 1.12 —
give the same perimeters) or of the unit box (``"box"``, the method's). The rows hold the three parts **unweighted**; eq. 5.4.9's weights
``ω_s`` and ``ω_p`` are applied by :meth:`SGWRegion.distance` (and :meth:`SGWRegion.weighted`): given,
or set automatically (``None``) so that each part's mean over the rows compared equals the mean of
the distance-distribution part (the method: "based on the mean scale of each part").
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from specframe.errors import ParameterError
from specframe.plugin.params import check_choice, check_float, check_int
from specframe.plugin.tags import Tags

from . import contours as ct
from .field import BiharmonicField
from .metrics import METRICS, covariance_precision, distance, mahalanobis
from .neighbourhoods import LocalBlock, Neighbourhoods
from .regions import DEFAULTS, RegionDescriptor
from .wavelets import SPECTRA, wavelet_magnitudes

WEIGHTINGS = ("area", "count")
LENGTHS = ("sqrt_area", "box")
#: Parameters of a signal named without ``signal_params``: HKS at 8 log-spaced times (the region rows
#: hold ``J`` band sums per channel; its default 100 times would make them 100·J long).
SIGNAL_DEFAULTS: dict[str, dict] = {"hks": {"n_times": 8}}


@dataclass(frozen=True)
class _Prepared:
    by_vertex: np.ndarray       # (n, R): w_i |W_f(t, i)|, vertex-major (a block's columns are its rows)
    corners: np.ndarray         # (f, 3, 3)
    edge_weights: np.ndarray    # (f, 3): contours.edge_multiplicity of the faces


class SGWRegion(RegionDescriptor):
    """The SGW region descriptor (eq. 5.4.9; see the module doc).

    Parameters
    ----------
    signal : str or Signal, default "hks"
        Any registered signal (``mean_curvature``, the method's default, ``gaussian_curvature``, ...),
        computed on the unit-box shape. Each channel of the signal gives ``J`` wavelet rows.
    signal_params : dict, optional
        Parameters of a signal given by name; default :data:`SIGNAL_DEFAULTS` (``hks``: 8 times,
        log-spaced over its range, so 8·J wavelet rows rather than its 100 times' 100·J).
    n_scales : int, default 5
        ``J``, the wavelet scales.
    lower, upper : float, default 2, 40
        Scales from ``upper/λ*`` to ``lower/λ*``.
    spectrum : {"eigenbasis", "full"}, default "eigenbasis"
        ``"full"``: the method's wavelets over the whole spectrum, ``λ* = λmax``; ``"eigenbasis"``:
        band-limited to the region field's ``n_eigenvectors`` eigenpairs, ``λ* = λ_m`` (the same surface
        gives the same rows at any resolution; see :mod:`specframe_features.wavelets`).
    radius : float in (0, 1), default 0.25
        The region's scope as a fraction of the centre's largest biharmonic distance.
    n_bands : int, default 8
        ``L``; the commands set it to ``round(S/0.025)`` from the query's scope ``S``.
    bins : int, default 10
    trim : float in [0, 0.5), default 0.05
    omega_s, omega_p : float or None, default None (automatic)
    metric : {"l1", "l2", "chi2", "covariance"}, default "l1"
    weighting : {"area", "count"}, default "area"
    lengths : {"sqrt_area", "box"}, default "sqrt_area"
        The unit of the contour perimeters: the shape's √area (isometry-invariant) or the unit box's.
    n_eigenvectors : int, default 300
    laplacian : str, default "cotangent"
    """

    name = "sgw_region"
    summary = "SGW region descriptor: wavelet band sums, contour perimeters and distance distributions (eq. 5.4.9)"

    def __specframe_tags__(self) -> Tags:
        return replace(super().__specframe_tags__(), isometry_invariant=True)

    def __init__(self, signal="hks", n_scales: int = 5, lower: float = 2.0, upper: float = 40.0,
                 radius: float = DEFAULTS["radius"], n_bands: int = 8, bins: int = 10, trim: float = 0.05,
                 omega_s: float | None = None, omega_p: float | None = None, metric: str = "l1",
                 weighting: str = "area", n_eigenvectors: int = DEFAULTS["n_eigenvectors"],
                 laplacian="cotangent", spectrum: str = "eigenbasis", signal_params: dict | None = None,
                 lengths: str = "sqrt_area", scaling: bool = False):
        self._set_region(radius, n_eigenvectors, laplacian)
        check_int("n_scales", n_scales, low=1, high=32, owner=self.name)
        check_float("lower", lower, low=0.0, low_open=True, owner=self.name)
        check_float("upper", upper, low=lower, owner=self.name)
        check_int("n_bands", n_bands, low=1, high=400, owner=self.name)
        check_int("bins", bins, low=1, high=1000, owner=self.name)
        check_float("trim", trim, low=0.0, high=0.5, high_open=True, owner=self.name)
        check_float("omega_s", omega_s, low=0.0, allow_none=True, owner=self.name)
        check_float("omega_p", omega_p, low=0.0, allow_none=True, owner=self.name)
        check_choice("metric", metric, METRICS, owner=self.name)
        check_choice("weighting", weighting, WEIGHTINGS, owner=self.name)
        check_choice("spectrum", spectrum, SPECTRA, owner=self.name)
        check_choice("lengths", lengths, LENGTHS, owner=self.name)
        if signal_params is not None and not isinstance(signal_params, dict):
            raise ParameterError(f"sgw_region: signal_params must be a dict of the signal's parameters, got "
                                 f"{type(signal_params).__name__}")
        if not isinstance(scaling, (bool, np.bool_)):
            raise ParameterError(f"sgw_region: scaling must be true or false, got {scaling!r}")
        self.spectrum, self.signal_params, self.lengths, self.scaling = spectrum, signal_params, lengths, bool(scaling)
        self.signal, self.n_scales, self.lower, self.upper = signal, n_scales, lower, upper
        self.n_bands, self.bins, self.trim = n_bands, bins, trim
        self.omega_s, self.omega_p, self.metric, self.weighting = omega_s, omega_p, metric, weighting

    # --- rows -------------------------------------------------------------------------------

    def _prepare(self, field: BiharmonicField) -> _Prepared:
        shape = field.shape
        mags = wavelet_magnitudes(shape, self.signal, self.signal_parameters(), self.n_scales, self.lower, self.upper, self.laplacian,
                                  self.spectrum, self.n_eigenvectors, self.scaling)
        if self.weighting == "area":
            mags = mags * shape.laplacian(self.laplacian).mass[None, :]
        corners = shape.vertices[shape.faces]
        if self.lengths == "sqrt_area":
            corners = corners / np.sqrt(shape.mesh.area)
        return _Prepared(np.ascontiguousarray(mags.T), corners, ct.edge_multiplicity(shape.faces))

    def signal_parameters(self) -> dict | None:
        """The parameters the named signal is created with (none for a ready Signal object)."""
        if not isinstance(self.signal, str):
            return self.signal_params
        return self.signal_params if self.signal_params is not None else SIGNAL_DEFAULTS.get(self.signal)

    def _dimension(self, field: BiharmonicField, prepared: _Prepared) -> int:
        return self.n_bands * (prepared.by_vertex.shape[1] + 1 + self.bins)

    #: Regions per vectorized block of nearby centres (their distances: ``block_rows ×`` the block's vertex
    #: union; larger blocks have larger unions, smaller ones more per-block overhead).
    block_rows = 32
    local_rows = True

    def _describe_block(self, field: BiharmonicField, prepared: _Prepared, centres: np.ndarray,
                        distances: np.ndarray, scopes: np.ndarray) -> np.ndarray:
        return self._rows(prepared.by_vertex.T, prepared.corners, field.shape.faces, prepared.edge_weights,
                          distances, scopes)

    def _describe_local(self, field: BiharmonicField, prepared: _Prepared, block: LocalBlock) -> np.ndarray:
        ids, faces = Neighbourhoods.of(field).local_faces(block.columns)
        return self._rows(prepared.by_vertex[block.columns].T, prepared.corners[ids], faces,
                          prepared.edge_weights[ids], block.distances, block.scopes)

    def _rows(self, magnitudes: np.ndarray, corners: np.ndarray, faces: np.ndarray, edge_weights: np.ndarray,
              distances: np.ndarray, scopes: np.ndarray) -> np.ndarray:
        """Rows ``(B, d)`` from ``distances (B, u)`` on some vertices, their ``magnitudes (R, u)`` and the
        ``faces (f, 3)`` among them (every face with a corner inside a region), ``corners (f, 3, 3)`` and the
        whole mesh's :func:`~specframe_features.contours.edge_multiplicity` of those faces."""
        L = self.n_bands
        sums = ct.band_sums(distances, scopes, L, magnitudes)                       # (B, R, L)
        perimeters, spreads = ct.band_contour_statistics(corners, faces, distances, scopes, L, self.bins, self.trim,
                                                         edge_weights)
        B = distances.shape[0]
        return np.hstack([sums.reshape(B, -1), perimeters, spreads.reshape(B, -1)])

    # --- distances --------------------------------------------------------------------------

    def _parts(self, rows: np.ndarray) -> tuple[slice, slice, slice]:
        L = self.n_bands
        d = rows.shape[1]
        n_sgw = d - L * (1 + self.bins)
        if n_sgw < L or n_sgw % (L * (self.n_scales + self.scaling)):
            raise ParameterError(f"sgw_region rows of length {d} do not fit n_bands={L}, n_scales={self.n_scales}, "
                                 f"scaling={self.scaling}, bins={self.bins}; "
                                 "compare rows made by the same descriptor settings")
        return slice(0, n_sgw), slice(n_sgw, n_sgw + L), slice(n_sgw + L, d)

    def weights(self, *row_sets: np.ndarray) -> tuple[float, float]:
        """``(ω_s, ω_p)``: as given, or set from the parts' mean magnitudes over ``row_sets``."""
        rows = np.vstack([np.atleast_2d(r) for r in row_sets])
        s, p, ds = self._parts(rows)
        ref = float(np.abs(rows[:, ds]).mean()) or 1.0
        auto = [ref / m if m > 0 else 1.0 for m in (float(np.abs(rows[:, s]).mean()), float(np.abs(rows[:, p]).mean()))]
        return (self.omega_s if self.omega_s is not None else auto[0],
                self.omega_p if self.omega_p is not None else auto[1])

    def weighted(self, rows: np.ndarray, weights: tuple[float, float] | None = None) -> np.ndarray:
        """``rows`` with eq. 5.4.9's weights applied (``weights`` default: :meth:`weights` of ``rows``)."""
        rows = np.array(np.atleast_2d(rows), dtype=np.float64)
        w_s, w_p = weights if weights is not None else self.weights(rows)
        s, p, _ = self._parts(rows)
        rows[:, s] *= w_s
        rows[:, p] *= w_p
        return rows

    def distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        w = self.weights(a, b)
        return distance(self.metric, self.weighted(a, w), self.weighted(b, w))

    def scorer(self, query_row: np.ndarray, rows: np.ndarray):
        """Scores of new rows against ``query_row`` with the weights (and, for ``covariance``, the
        covariance) of ``query_row`` and ``rows`` frozen: comparable with ``distance(query_row, rows)``."""
        q = np.atleast_2d(np.asarray(query_row, dtype=np.float64))
        w = self.weights(q, rows)
        wq = self.weighted(q, w)
        if self.metric == "covariance":
            precision = covariance_precision(np.vstack([wq, self.weighted(rows, w)]))
            return lambda new: mahalanobis(wq, self.weighted(new, w), precision)[0]
        return lambda new: distance(self.metric, wq, self.weighted(new, w))[0]
