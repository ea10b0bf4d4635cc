"""``zoomout``: functional maps refined by ZoomOut (Ovsjanikov et al. 2012; Melzi et al. 2019).

Two engines compute the same pipeline on specframe's eigenbases (cotangent Laplacian of the unit-area
shape, cached in HDF5, so every matcher here works on the same operator and a second run reads them):

* ``engine="specframe"`` (default): :mod:`.fmap` (the descriptors and the fit, as one linear solve of the
  quadratic energy) and :mod:`.refine` (ZoomOut, nearest neighbours in the spectral embedding);
* ``engine="pyfm"``: the ``pyfmaps`` package (``pip install pyfmaps``, or ``pip install
  "specframe-matching[zoomout]"``), today's standard, the peer: the tests check that both engines fit the
  same functional map and refine it to the same vertex map.

Pipeline: WKS descriptors (``n_descriptors``), a ``k_init × k_init`` functional map fitted with the
descriptor, Laplacian-commutativity and descriptor-commutativity terms (optionally the orientation term
of Ren et al. 2018, ``w_orient``, which tells a shape from its mirror image), then ZoomOut from ``k_init``
to ``k_init + step × iterations`` eigenfunctions (``step`` at a time), and the point-to-point map by nearest
neighbours in the spectral embedding. Shapes with fewer than six non-zero eigenpairs (a few vertices) have no room for a
functional map and are mapped by nearest heat kernel signature instead. Two combinations a user would try:

* ``guide="hkt"`` (or any registered matcher): that matcher's pairs are landmarks of the descriptor
  term (pyFM's landmark descriptors) — features of the method guiding the functional map (a user's own
  pairs go in ``landmarks``);
* ``initial="hierarchical"`` (or any matcher with a dense map): skip the fit and refine that map by ZoomOut.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from specframe.errors import ParameterError
from specframe.plugin.interfaces import Correspondence, Matcher
from specframe.plugin.params import check_float, check_int

from .pairs import check_pairs, checked_pairs
from .spectral import HeatKernels

#: ``"specframe"``: the fit and ZoomOut of :mod:`.fmap` and :mod:`.refine`; ``"pyfm"``: pyFM's (the peer).
ENGINES = ("specframe", "pyfm")
INSTALL_HINT = 'functional maps need pyFM: pip install pyfmaps   (or pip install "specframe-matching[zoomout]")'


def _pyfm():
    try:
        from pyFM.functional import FunctionalMapping
        from pyFM.mesh import TriMesh
    except ImportError:
        raise ParameterError(f"zoomout with engine='pyfm' is not available: {INSTALL_HINT}; "
                             "engine='specframe' (the default) needs nothing more") from None
    return FunctionalMapping, TriMesh


def _trimesh(kernels: HeatKernels, TriMesh):
    """A pyFM TriMesh of the unit-area shape carrying specframe's eigenbasis and operators."""
    shape = kernels.shape
    mesh = TriMesh(np.asarray(shape.vertices), np.asarray(shape.faces))
    mats = shape.laplacian("cotangent")
    mesh.stiffness = sp.csc_matrix(mats.stiffness)
    mesh.mass = sp.diags(np.asarray(mats.mass)).tocsc()
    mesh.eigenvalues = np.asarray(kernels.values)
    mesh.eigenvectors = np.asarray(kernels.vectors)
    return mesh


class ZoomOutMatcher(Matcher):
    """Functional maps + ZoomOut (see the module doc).

    Parameters
    ----------
    n_eigenvectors : int, default 150
        Eigenpairs computed (ZoomOut ends at ``k_init + step × iterations``; must not exceed it).
    k_init : int, default 30
        Size of the fitted functional map.
    iterations : int, default 70
        ZoomOut steps (``step`` eigenfunctions each: the map ends at ``k_init + step × iterations``).
    step : int, default 1
        Eigenfunctions added per ZoomOut step (Melzi et al.'s step size; 1 is the published default).
    n_descriptors : int, default 100
        WKS energies, of which every ``descriptor_step``-th (default 5) enters the energy (pyFM's
        ``subsample_step``).
    w_descr, w_lap, w_dcomm, w_orient : float, default 1, 0.01, 0.1, 0
        pyFM's energy weights; ``w_orient > 0`` adds the orientation-preserving term.
    landmarks : array (p, 2) of (vertex of A, vertex of B), or None
        Known pairs, landmarks of the descriptor term.
    guide : str or None
        A matcher whose pairs become landmarks (e.g. ``"hkt"``).
    initial : str or None
        A matcher whose dense map is refined instead of fitting one (e.g. ``"hierarchical"``).
    subsample : int, default 2000
        A pair with a mesh of more than 4 × ``subsample`` vertices runs ZoomOut's iterations on this many
        farthest points of each (as Melzi et al. do), the final map on every vertex; 0: never
        (docs/benchmarks.md#matching has the seconds on a 15k-vertex pair).
    engine : {"specframe", "pyfm"}, default "specframe"
        Whose fit and ZoomOut run (module doc); ``"pyfm"`` needs the ``pyfmaps`` package.
    unflip : bool, default False
        The flip guard: when the map keeps the orientation on less than half of A's area (a left/right
        symmetric flip, :func:`~specframe_matching.evaluation.orientation`), match again without
        ``guide``, ``landmarks`` and ``initial`` and with the orientation term (``w_orient`` at least 1),
        and keep the better-oriented of the two maps. Landmarks (a guide's or a user's) on a symmetric
        shape can pull the fit into the mirror map, which ZoomOut then refines faithfully; the
        orientation term tells a shape from its mirror image. On by default in ``specframe match``.
    """

    name = "zoomout"
    summary = "functional maps refined by ZoomOut, optionally from landmarks or an initial map"

    def __init__(self, n_eigenvectors: int = 150, k_init: int = 30, iterations: int = 70, step: int = 1,
                 n_descriptors: int = 100, descriptor_step: int = 5, w_descr: float = 1.0, w_lap: float = 0.01, w_dcomm: float = 0.1,
                 w_orient: float = 0.0, landmarks=None, guide: str | None = None, initial: str | None = None,
                 subsample: int = 2000, engine: str = "specframe", unflip: bool = False):
        check_int("n_eigenvectors", n_eigenvectors, low=4, owner=self.name)
        check_int("k_init", k_init, low=2, owner=self.name)
        check_int("iterations", iterations, low=0, owner=self.name)
        check_int("step", step, low=1, owner=self.name)
        check_int("n_descriptors", n_descriptors, low=2, owner=self.name)
        check_int("descriptor_step", descriptor_step, low=1, owner=self.name)
        check_int("subsample", subsample, low=0, owner=self.name)
        if engine not in ENGINES:
            raise ParameterError(f"zoomout: engine must be one of {', '.join(map(repr, ENGINES))}, got {engine!r}")
        if not isinstance(unflip, (bool, np.bool_)):
            raise ParameterError(f"zoomout: unflip must be true or false, got {unflip!r}")
        self.subsample, self.engine, self.unflip = subsample, engine, bool(unflip)
        for key, value in (("w_descr", w_descr), ("w_lap", w_lap), ("w_dcomm", w_dcomm), ("w_orient", w_orient)):
            check_float(key, value, low=0.0, owner=self.name)
        if k_init + step * iterations > n_eigenvectors:
            raise ParameterError(f"zoomout: k_init + step × iterations ({k_init} + {step} × {iterations}) exceeds "
                                 f"n_eigenvectors ({n_eigenvectors}); raise n_eigenvectors or lower iterations")
        for key, value in (("guide", guide), ("initial", initial)):
            if value is not None and (not isinstance(value, str) or not value):
                raise ParameterError(f"zoomout: {key} must be a matcher's name (e.g. 'hkt') or None, got {value!r}")
        check_pairs(landmarks, "landmarks", owner=self.name)
        if (landmarks is not None or guide is not None) and initial is not None:
            raise ParameterError("zoomout: give landmarks or guide (to steer the fit) or initial (a map to refine), "
                                 "not both")
        self.n_eigenvectors, self.k_init, self.iterations, self.step = n_eigenvectors, k_init, iterations, step
        self.descriptor_step = descriptor_step
        self.n_descriptors, self.w_descr, self.w_lap, self.w_dcomm = n_descriptors, w_descr, w_lap, w_dcomm
        self.w_orient, self.landmarks, self.guide, self.initial = w_orient, landmarks, guide, initial

    def match(self, shape_a, shape_b) -> Correspondence:
        from specframe._util.threads import limited_blas, limited_openmp

        with limited_openmp(), limited_blas():
            return self._match(shape_a, shape_b)

    def _match(self, shape_a, shape_b) -> Correspondence:
        # the guide first: its (larger) eigenbases are computed once and ours are read from them
        guided = self._guided(shape_a, shape_b) if self.guide is not None else None
        ka = HeatKernels.of(shape_a, self.n_eigenvectors)
        kb = HeatKernels.of(shape_b, self.n_eigenvectors)
        if min(ka.values.size - ka.n_zero, kb.values.size - kb.n_zero) < MIN_SPECTRUM:
            return _signature_nearest(ka, kb)
        k_end = min(self.k_init + self.step * self.iterations, ka.values.size, kb.values.size)
        k0 = min(self.k_init, k_end)
        start = None
        if self.initial is not None:
            start = np.asarray(_dense_of(self.initial, shape_a, shape_b), dtype=np.int64)
        subsampled = bool(self.subsample) and max(shape_a.n_vertices, shape_b.n_vertices) > SUBSAMPLE_ABOVE * self.subsample
        run = self._native if self.engine == "specframe" else self._pyfm_engine
        marks = None if start is not None else self._landmarks(shape_a, shape_b, guided)
        dense = np.asarray(run(ka, kb, marks, k0, k_end, start, subsampled), dtype=np.int64)
        if self.unflip:
            dense = self._unflipped(shape_a, shape_b, dense)
        source = np.arange(dense.size, dtype=np.int64)
        return Correspondence(source, dense.copy(), None, dense)

    def _unflipped(self, shape_a, shape_b, dense: np.ndarray) -> np.ndarray:
        """``dense``, or the orientation-aware unguided map when ``dense`` is a symmetric flip (``unflip``)."""
        from .evaluation import FLIP_BELOW, orientation

        kept = orientation(shape_a.mesh, shape_b.mesh, dense)
        if not kept < FLIP_BELOW:                          # faithful (or NaN: nothing to judge)
            return dense
        params = {**self.get_params(), "guide": None, "landmarks": None, "initial": None,
                  "w_orient": max(self.w_orient, 1.0), "unflip": False}
        other = np.asarray(type(self)(**params)._match(shape_a, shape_b).dense, dtype=np.int64)
        return other if orientation(shape_a.mesh, shape_b.mesh, other) > kept else dense

    def _native(self, ka, kb, marks, k0, k_end, start, subsampled):
        """The specframe engine (:mod:`.fmap`, :mod:`.refine`): the vertex map A → B."""
        from .fmap import Descriptors, Spectrum, fit
        from .refine import farthest_points, functional_map, vertex_map, zoomout

        sa, sb = Spectrum.of(ka), Spectrum.of(kb)
        sub_a = sub_b = None
        if subsampled and k_end > k0:
            sub_a, sub_b = farthest_points(sa.vertices, self.subsample), farthest_points(sb.vertices, self.subsample)
        if start is None:
            lm_a, lm_b = (None, None) if marks is None else (marks[:, 0], marks[:, 1])
            k_descr = min(k_end, DESCRIPTOR_EIGENVECTORS)
            da = Descriptors(sa, k_descr, self.n_descriptors, self.descriptor_step, lm_a)
            db = Descriptors(sb, k_descr, self.n_descriptors, self.descriptor_step, lm_b)
            C = fit(sa, sb, da, db, k0, w_descr=self.w_descr, w_lap=self.w_lap, w_dcomm=self.w_dcomm,
                    w_orient=self.w_orient)
            if k_end == k0:
                return vertex_map(C, sa.vectors, sb.vectors)
            if sub_a is None:
                start = vertex_map(C, sa.vectors, sb.vectors)
            else:                    # ZoomOut's first step (the fitted map's own k0 projection) on the samples
                phi_a, phi_b = sa.vectors[sub_a], sb.vectors[sub_b]
                C = functional_map(vertex_map(C, phi_a, phi_b), phi_a[:, :k0], phi_b[:, :k0], None)
        elif k_end == k0:
            return start
        if start is not None:
            C = functional_map(start, sa.vectors[:, :k0], sb.vectors[:, :k0], sa.mass)
        if sub_a is not None:
            C = zoomout(C, sa.vectors[sub_a], sb.vectors[sub_b], k_end, step=self.step)
        else:
            C = zoomout(C, sa.vectors, sb.vectors, k_end, mass_a=sa.mass, step=self.step)
        return vertex_map(C, sa.vectors, sb.vectors)

    def _pyfm_engine(self, ka, kb, marks, k0, k_end, start, subsampled):
        """The pyFM engine (the peer): the vertex map A → B."""
        FunctionalMapping, TriMesh = _pyfm()
        from pyFM.refine.zoomout import mesh_zoomout_refine_p2p

        from .refine import farthest_points

        # pyFM maps mesh2 → mesh1 (p2p_21): mesh1 = B, mesh2 = A gives the image in B of every vertex of A
        mesh_b, mesh_a = _trimesh(kb, TriMesh), _trimesh(ka, TriMesh)
        if start is not None:
            p2p = start
        else:
            model = FunctionalMapping(mesh_b, mesh_a)
            model.preprocess(n_descr=self.n_descriptors, descr_type="WKS",
                             landmarks=None if marks is None else marks[:, ::-1].copy(),
                             subsample_step=self.descriptor_step,
                             k_process=min(mesh_a.eigenvalues.size, mesh_b.eigenvalues.size),
                             k_descr=min(k_end, DESCRIPTOR_EIGENVECTORS))
            model.fit(K=(k0, k0), w_descr=self.w_descr, w_lap=self.w_lap, w_dcomm=self.w_dcomm,
                      w_orient=self.w_orient)
            p2p = np.asarray(model.get_p2p(), dtype=np.int64)
        if k_end > k0:
            nit = max(1, (k_end - k0) // self.step)          # pyFM has no shorter last step
            if subsampled:
                from pyFM.spectral import mesh_FM_to_p2p

                sub = (farthest_points(kb.shape.vertices, self.subsample), farthest_points(ka.shape.vertices, self.subsample))
                fm = mesh_zoomout_refine_p2p(p2p, mesh_b, mesh_a, k0, nit=nit, step=self.step, subsample=sub)
                p2p = mesh_FM_to_p2p(fm, mesh_b, mesh_a)
            else:
                _, p2p = mesh_zoomout_refine_p2p(p2p, mesh_b, mesh_a, k0, nit=nit, step=self.step, return_p2p=True)
        return p2p

    def _guided(self, shape_a, shape_b):
        from specframe.plugin.registry import resolve

        corr = resolve("matcher", self.guide).match(shape_a, shape_b)
        return np.stack([corr.source, corr.target], axis=1).astype(np.int64)

    def _landmarks(self, shape_a, shape_b, guided):
        """``(p, 2)`` landmark pairs (column 0 on A, column 1 on B, sorted, unique): the given ones and the
        guide's ``guided``; or None."""
        pairs = []
        if self.landmarks is not None:
            pairs.append(checked_pairs(self.landmarks, shape_a.n_vertices, shape_b.n_vertices))
        if guided is not None:
            pairs.append(guided)
        pairs = [p for p in pairs if len(p)]
        if not pairs:
            return None
        return np.unique(np.vstack(pairs), axis=0)


#: Eigenfunctions the WKS descriptors use at most (pyFM's default ``k_descr``).
DESCRIPTOR_EIGENVECTORS = 128


#: Fewer non-zero eigenpairs than this on either shape (a mesh of a handful of vertices) leave no room for a
#: functional map (pyFM's WKS needs a spread of eigenvalues): such pairs are mapped by nearest HKS instead.
MIN_SPECTRUM = 6


def _signature_nearest(ka: HeatKernels, kb: HeatKernels) -> Correspondence:
    """Each vertex of A onto the vertex of B with the nearest heat kernel signature (log-scaled, at common
    unit-area times): the fallback for shapes too small for a functional map."""
    from scipy.spatial import cKDTree

    lo = max(ka.time_range()[0], kb.time_range()[0])
    hi = max(lo * 1.0001, min(ka.time_range()[1], kb.time_range()[1]))
    times = np.geomspace(lo, hi, 8)
    sa, sb = np.log(ka.signature(times)), np.log(kb.signature(times))
    _, dense = cKDTree(sb).query(sa)
    dense = np.asarray(dense, dtype=np.int64)
    return Correspondence(np.arange(dense.size, dtype=np.int64), dense.copy(), None, dense)


#: ZoomOut subsamples only meshes of more than this many times ``subsample`` vertices.
SUBSAMPLE_ABOVE = 4


def _dense_of(name: str, shape_a, shape_b) -> np.ndarray:
    """The dense map of matcher ``name`` from A to B (a matcher without one is refused)."""
    from specframe.plugin.registry import resolve

    corr = resolve("matcher", name).match(shape_a, shape_b)
    if corr.dense is None:
        raise ParameterError(f"zoomout: initial={name!r} gives no dense map to refine; use a dense matcher "
                             f"(e.g. 'hierarchical'), or guide={name!r} to use its pairs as landmarks")
    dense = np.asarray(corr.dense, dtype=np.int64)
    if (dense < 0).any():                        # unmapped vertices: their nearest mapped neighbour's image
        mapped = np.flatnonzero(dense >= 0)
        from scipy.spatial import cKDTree

        lost = np.flatnonzero(dense < 0)
        _, nearest = cKDTree(shape_a.vertices[mapped]).query(shape_a.vertices[lost])
        dense[lost] = dense[mapped[nearest]]
    return dense
