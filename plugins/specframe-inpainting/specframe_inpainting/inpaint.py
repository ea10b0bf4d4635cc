"""Surface inpainting (chapter 4): recover missing geometry from the known vertices.

``inpaint(mesh, known)`` estimates the coordinates of the unknown vertices (``known`` is an ``(n,)``
bool mask, True = the position is trusted) by one of:

* ``"joint"`` (the default) — one objective for the coefficients in a dictionary built from the
  connectivity (default ``mhb``): data fit on the known rows + a frequency-weighted l1 penalty + a
  Laplacian energy, solved together by coordinate descent, plus the thin-plate interpolation of what
  it leaves unexplained; ``λ₁``, ``λ₂`` (and whether the dictionary is used at all) chosen by
  cross-validation on held-back known vertices (:mod:`specframe_inpainting.joint`);
* ``"sparse"`` — the method of the dissertation (section 4.4.2): the coefficients of the whole shape
  in a dictionary built from the **connectivity** (default ``mhb``, the first ``fraction`` = 30 % of
  the graph Laplacian's eigenvectors, at most 2000 unless sized, section 4.4.4: "20 % to 50 %") are estimated from the known rows
  only by a solver (default ``l1``: the penalized form of eq. 4.4.5 with the scaled-lasso default for
  λ, or ``mode="constrained"`` for eq. 4.4.4; or any registered solver — ``omp``, ``somp``, …), and
  the unknown vertices get ``Φ α̂`` (eq. 4.4.3);
* ``"sparse_smooth"`` — the sparse estimate plus a thin-plate interpolation of what it leaves
  unexplained on the known rows: ``x̂ = Φα̂ + TP(x′ − (Φα̂)_K)``, a prior combining sparsity (the
  global structure, in the dictionary) and smoothness (the local detail, by the bi-Laplacian);
* ``"lsm"`` / ``"harmonic"`` / ``"thin_plate"`` — the geometry-regularized baselines of
  :mod:`specframe_inpainting.baselines` (least-squares meshes, harmonic and bi-Laplacian interpolation).

The input positions of unknown vertices are meaningless and never used: every operator is built
from the connectivity (the dictionaries on a copy of the mesh whose positions are all zero, so the
eigenbasis is also cached by connectivity alone), and the fits use the known rows only. A dictionary
that depends on the vertex positions (e.g. ``laplacian="cotangent"``) is refused.

``mode``: ``"global"`` (one dictionary of the whole mesh), ``"local"`` (one per damaged region, its
own patch and Laplacian: :mod:`specframe_inpainting.local`) or ``"auto"`` (local for the dictionary
methods above :data:`specframe_inpainting.local.GLOBAL_MAX_VERTICES` used vertices).

Every connected component of the mesh must hold a known vertex (else nothing can estimate it): one
check, :func:`specframe_inpainting.baselines.check_anchored`, refuses such a request for every method,
before any dictionary is built or any system solved, naming the component and the fix.

The metric of the method (section 4.5.1) is the RMSE over the unknown vertices after scaling the
*true* mesh into the unit cube (its longest bounding-box side is 1): ``sqrt(mean ‖x_i − x̂_i‖²)``
over unknown ``i`` (the Euclidean norm per vertex; ``rmse_per_coordinate`` divides it by √3).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from specframe.errors import ParameterError
from specframe.mesh import Mesh
from specframe.mesh.topology import referenced
from specframe.plugin.params import did_you_mean

#: The inpainting methods, by name.
METHODS = ("joint", "sparse", "sparse_smooth", "lsm", "harmonic", "thin_plate")
#: The default method (the best measured: docs/benchmarks.md#inpainting).
DEFAULT_METHOD = "joint"
#: The methods that build a dictionary (the others are sparse linear systems of the whole mesh).
DICTIONARY_METHODS = ("joint", "sparse", "sparse_smooth")
#: The largest dense dictionary (bytes) the joint method materializes.
JOINT_MAX_BYTES = 2 * 2**30
#: Default size of the MHB dictionary as a fraction of the vertices (the method: 20–50 %) ...
DEFAULT_FRACTION = 0.3
#: ... and at most this many eigenvectors unless a size is given (the method used 1000–4000: an
#: ``n × k`` basis of a 35k-vertex scan at 30 % would be 2.8 GB).
DEFAULT_MAX_EIGENVECTORS = 2000
#: Constraint weight of the least-squares-meshes baseline.
LSM_WEIGHT = 1000.0


@dataclass
class InpaintReport:
    """Counts, timings and (when the truth is known) errors of one inpainting."""

    method: str
    n_vertices: int
    n_unknown: int
    n_known: int
    dictionary: str = ""
    solver: str = ""
    n_atoms: int = 0
    n_selected: int = 0
    rmse: float = float("nan")
    rmse_per_coordinate: float = float("nan")
    max_error: float = float("nan")
    seconds: float = 0.0
    seconds_by_stage: dict[str, float] = field(default_factory=dict)
    mode: str = "global"
    n_patches: int = 0
    choices: list = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def __str__(self) -> str:
        lines = [f"method             {self.method}"
                 + (f" ({self.solver} on {self.dictionary}, {self.n_atoms} atoms, {self.n_selected} used)"
                    if self.dictionary else ""),
                 f"vertices           {self.n_vertices:,}: {self.n_unknown:,} unknown, {self.n_known:,} known"]
        if np.isfinite(self.rmse):
            lines.append(f"RMSE (unit cube)   {self.rmse:.4e} over the unknown vertices "
                         f"({self.rmse_per_coordinate:.4e} per coordinate; max {self.max_error:.4e})")
        if self.mode == "local":
            lines.append(f"mode               local: {self.n_patches} patches")
        for c in self.choices[:5]:
            lines.append(f"cross-validation   {c}")
        lines.append(f"seconds            {self.seconds:.2f} ("
                     + ", ".join(f"{k} {v:.2f}" for k, v in self.seconds_by_stage.items()) + ")")
        return "\n".join(lines)


@dataclass
class InpaintResult:
    """The estimate ``vertices (n, 3)`` (known rows as given, unknown rows estimated), the mask, the
    sparse code (for the sparse methods) and the report."""

    mesh: Mesh
    known: np.ndarray
    vertices: np.ndarray
    report: InpaintReport
    code: Any = None

    @property
    def result_mesh(self) -> Mesh:
        """The mesh with the estimated positions."""
        return Mesh(self.vertices, self.mesh.faces, source=self.mesh.source)

    def errors(self, truth: np.ndarray) -> np.ndarray:
        """Per-vertex error ``‖x − x̂‖`` against ``truth (n, 3)`` in the truth's unit-cube frame (0 on known rows)."""
        return np.linalg.norm(self.vertices - truth, axis=1) / unit_cube_side(truth)


def unit_cube_side(V: np.ndarray) -> float:
    """The longest bounding-box side of ``V`` (scaling by its inverse puts the mesh in the unit cube)."""
    side = float(np.max(V.max(axis=0) - V.min(axis=0)))
    return side if side > 0 else 1.0


def rmse_unknown(truth: np.ndarray, estimate: np.ndarray, unknown: np.ndarray) -> tuple[float, float]:
    """``(RMSE, max error)`` over the unknown vertices, in the truth's unit-cube frame."""
    if not unknown.any():
        return 0.0, 0.0
    d = np.linalg.norm(estimate[unknown] - truth[unknown], axis=1) / unit_cube_side(truth)
    return float(np.sqrt(np.mean(d * d))), float(d.max())


def check_known(known, n: int) -> np.ndarray:
    """``known`` as an ``(n,)`` bool mask (also accepts indices of the known vertices)."""
    arr = np.asarray(known)
    if arr.dtype == bool:
        if arr.shape != (n,):
            raise ParameterError(f"the known mask must have shape (n,) = ({n},), got {arr.shape}")
        mask = arr.copy()
    else:
        if arr.ndim != 1 or not np.issubdtype(arr.dtype, np.integer):
            raise ParameterError("known must be an (n,) bool mask or a 1-D array of vertex indices, "
                                 f"got shape {arr.shape} and dtype {arr.dtype}")
        if arr.size and (arr.min() < 0 or arr.max() >= n):
            raise ParameterError(f"known vertex indices must be in 0..{n - 1}, got {arr.min()}..{arr.max()}")
        mask = np.zeros(n, dtype=bool)
        mask[arr] = True
    if not mask.any():
        raise ParameterError(f"no vertex is known (all {n} vertices are unknown): there is nothing to estimate the "
                             "shape from: mark at least one vertex of every component as known")
    return mask


def _dictionary(mesh: Mesh, dictionary: str, dictionary_params: dict, cache, stages: dict):
    """``(atoms, used, shape)``: the dictionary built on the used vertices' connectivity (positions zero)."""
    from specframe.plugin import registry
    from specframe.spectral.shape import Shape

    params = dict(dictionary_params)
    used = referenced(mesh.faces, mesh.n_vertices)  # an unknown vertex no face uses: refused by check_anchored
    if dictionary in ("mhb", "sgw_mhb") and not {"fraction", "n_eigenvectors"} & set(params):
        params["n_eigenvectors"] = max(1, min(DEFAULT_MAX_EIGENVECTORS, int(round(DEFAULT_FRACTION * used.sum()))))
    dic = registry.create("dictionary", dictionary, **params)
    if not dic.get_tags().get("connectivity_only", False):
        raise ParameterError(f"dictionary {dictionary!r} with {params} depends on the vertex positions, but the "
                             "positions of unknown vertices are meaningless: use a connectivity-only dictionary "
                             "(for the spectral dictionaries laplacian='graph', the default)")
    # Vertices no face uses carry no connectivity: each would be a zero eigenvalue of the graph
    # Laplacian taking an atom of the dictionary. The dictionary lives on the used vertices only.
    index = np.cumsum(used) - 1
    faces = index[np.asarray(mesh.faces)]
    t0 = time.perf_counter()
    shape = Shape(Mesh(np.zeros((int(used.sum()), 3)), faces), cache=cache)
    atoms = dic.build(shape)
    stages["decomposition"] = stages.get("decomposition", 0.0) + time.perf_counter() - t0
    return atoms, used, faces


def _sparse(mesh: Mesh, known: np.ndarray, Y: np.ndarray, *, dictionary: str, dictionary_params: dict,
            solver: str, solver_params: dict, channels: str, cache, stages: dict):
    """``(Φα̂ (n, 3), code, dictionary size)`` fitted on the known rows."""
    from specframe.plugin import registry
    from specframe._util.threads import limited_blas

    sparams = dict(solver_params)
    solver_cls = registry.get("solver", solver)
    if channels == "joint":
        if _accepts(solver_cls, "joint"):
            sparams.setdefault("joint", True)
        elif not solver_cls.get_tags().get("simultaneous", False):
            raise ParameterError(f"channels='joint' needs a solver with one support for x, y, z; {solver!r} codes "
                                 "each channel on its own (use somp, smp, sormp, or l1)")
    sol = registry.create("solver", solver, **sparams)
    # The library's BLAS policy (one thread unless configured): the solvers' many (n × k)-by-(k × 3)
    # products are memory bound.
    with limited_blas():
        atoms, used, _ = _dictionary(mesh, dictionary, dictionary_params, cache, stages)
        t1 = time.perf_counter()
        rows = np.flatnonzero(known[used])
        code = sol.solve(atoms, Y[used], rows=rows)
        cols = atoms.atoms(code.support) if hasattr(atoms, "atoms") else np.asarray(atoms)[:, code.support]
        estimate = Y.copy()
        estimate[used] = cols @ code.coefficients
        stages["solve"] = time.perf_counter() - t1
    return estimate, code, int(atoms.shape[1])


def _joint(mesh: Mesh, known: np.ndarray, Y: np.ndarray, *, dictionary: str, dictionary_params: dict,
           joint_params: dict, cache, stages: dict):
    """``(estimate (n, 3), JointChoice, dictionary size)`` of the joint objective (:mod:`.joint`)."""
    from specframe._util.threads import limited_blas

    with limited_blas():  # one BLAS thread unless configured: the machine's cores may be shared
        return _joint_fit(mesh, known, Y, dictionary, dictionary_params, joint_params, cache, stages)


def _joint_fit(mesh, known, Y, dictionary, dictionary_params, joint_params, cache, stages):
    from specframe.spectral.laplacian import graph_laplacian
    from specframe_inpainting.joint import joint_estimate

    atoms, used, faces = _dictionary(mesh, dictionary, dictionary_params, cache, stages)
    t1 = time.perf_counter()
    n_used, m = int(used.sum()), int(atoms.shape[1])
    if hasattr(atoms, "vectors"):
        Phi, freq = np.asarray(atoms.vectors), np.asarray(atoms.eigenvalues)
    else:
        if 8 * n_used * m > JOINT_MAX_BYTES:
            raise ParameterError(f"method 'joint': the dictionary {dictionary!r} has {m} atoms on {n_used} vertices "
                                 f"({8 * n_used * m / 2**30:.1f} GiB dense): use mode='local' or a smaller dictionary")
        Phi = atoms.atoms(np.arange(m))
        W = graph_laplacian(faces, n_used).stiffness
        freq = np.einsum("ij,ij->j", Phi, W @ Phi) / np.maximum(np.einsum("ij,ij->j", Phi, Phi), 1e-300)
    k_used = known[used]
    X, choice = joint_estimate(faces, n_used, k_used, Y[used][k_used], Phi, freq, **joint_params)
    estimate = Y.copy()
    estimate[used] = X
    stages["solve"] = stages.get("solve", 0.0) + time.perf_counter() - t1
    return estimate, choice, m


def _accepts(cls, name: str) -> bool:
    import inspect

    try:
        return name in inspect.signature(cls.__init__).parameters
    except (TypeError, ValueError):
        return False


def inpaint(mesh: Mesh, known, *, method: str = DEFAULT_METHOD, dictionary: str = "mhb",
            dictionary_params: dict | None = None, solver: str = "l1", solver_params: dict | None = None,
            channels: str = "separate", lsm_weight: float = LSM_WEIGHT, truth: np.ndarray | None = None,
            cache=None, mode: str = "auto", joint_params: dict | None = None, patch_params: dict | None = None,
            progress=None) -> InpaintResult:
    """Estimate the unknown vertices of ``mesh`` (see the module docstring).

    Parameters
    ----------
    mesh : Mesh
        Its unknown rows may hold anything (they are never read).
    known : (n,) bool mask or indices of the known vertices
    method : one of :data:`METHODS` (default :data:`DEFAULT_METHOD`)
    dictionary, dictionary_params, solver, solver_params :
        The dictionary methods' pipeline (registry names); ``mhb`` gets ``fraction=0.3`` unless sized.
        ``solver`` is the ``sparse`` methods' (``joint`` solves its own objective by coordinate descent).
    channels : "separate" or "joint"
        x, y, z coded each on its own, or with one shared support (``l1(joint=True)``: the group
        lasso; or a simultaneous solver).
    lsm_weight : float
        Constraint weight ``w`` of least-squares meshes (``min ‖Lx‖² + w²‖Px − x′‖²``).
    truth : (n, 3), optional
        The true positions: the report then has the RMSE over the unknown vertices.
    cache : as for :class:`~specframe.spectral.shape.Shape` (``False``: no disk cache for the eigenbasis).
    mode : "auto", "global" or "local" (module doc).
    joint_params : dict
        Options of :func:`specframe_inpainting.joint.joint_estimate` (``lambda2``, ``ratio``,
        ``weight_power``, ``reweight``, ``folds``, ``holdout``, ``seed``).
    patch_params : dict
        ``ring`` and ``max_patch`` of :func:`specframe_inpainting.local.damage_patches`.
    progress : callable(done, total), optional
        Called after each patch (local mode) or once (global mode).
    """
    from specframe_inpainting import baselines
    from specframe_inpainting.local import GLOBAL_MAX_VERTICES, MODES

    if method not in METHODS:
        raise ParameterError(f"unknown inpainting method {method!r}; choose one of {', '.join(METHODS)}"
                             + did_you_mean(method, METHODS))
    if channels not in ("separate", "joint"):
        raise ParameterError(f"channels must be 'separate' or 'joint', got {channels!r}")
    if mode not in MODES:
        raise ParameterError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    n = mesh.n_vertices
    known = check_known(known, n)
    unknown = ~known
    if truth is not None:  # checked before any work
        truth = np.asarray(truth, dtype=np.float64)
        if truth.shape != (n, 3):
            raise ParameterError(f"truth must have shape (n, 3) = ({n}, 3), got {truth.shape}")
    start = time.perf_counter()
    stages: dict[str, float] = {}
    V = np.asarray(mesh.vertices, dtype=np.float64)
    Y = np.where(known[:, None], V, 0.0)  # the unknown rows are never read: zeros here
    if not np.all(np.isfinite(Y)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(Y), axis=1))[0])
        raise ParameterError(f"known vertex {bad} has a non-finite position; mark it unknown or fix the mesh")
    report = InpaintReport(method, n, int(unknown.sum()), int(known.sum()))
    code = None
    estimate = Y.copy()
    options = dict(dictionary=dictionary, dictionary_params=dictionary_params or {}, solver=solver,
                   solver_params=solver_params or {}, channels=channels, lsm_weight=lsm_weight, cache=cache,
                   joint_params=joint_params or {})
    if unknown.any():
        # One check for every method, before any solve: a component without a known vertex has
        # nothing to be estimated from (the baselines' systems are singular there; the sparse fit
        # would put it anywhere, e.g. at the origin).
        baselines.check_anchored(mesh.faces, n, known)
        local = mode == "local" or (mode == "auto" and method in DICTIONARY_METHODS
                                    and int(referenced(mesh.faces, n).sum()) > GLOBAL_MAX_VERTICES)
        if local:
            report.mode = "local"
            code = _local(mesh, known, Y, estimate, method, options, patch_params or {}, report, stages, progress)
        else:
            code = _global(mesh, known, Y, estimate, method, options, report, stages)
            if progress is not None:
                progress(1, 1)
    report.seconds = time.perf_counter() - start
    report.seconds_by_stage = stages
    if truth is not None:
        report.rmse, report.max_error = rmse_unknown(truth, estimate, unknown)
        report.rmse_per_coordinate = report.rmse / np.sqrt(3.0)
    return InpaintResult(mesh, known, estimate, report, code)


def _global(mesh, known, Y, estimate, method, o, report, stages):
    """One method on the whole mesh: writes the unknown rows of ``estimate``; returns the sparse code."""
    from specframe_inpainting import baselines

    n, unknown, code = mesh.n_vertices, ~known, None
    if method == "joint":
        fit, choice, m = _joint(mesh, known, Y, dictionary=o["dictionary"], dictionary_params=o["dictionary_params"],
                                joint_params=o["joint_params"], cache=o["cache"], stages=stages)
        report.dictionary, report.solver, report.n_atoms = o["dictionary"], "cd", m
        report.n_selected = choice.n_selected
        report.choices.append(_describe_choice(choice))
        estimate[unknown] = fit[unknown]
    elif method in ("sparse", "sparse_smooth"):
        fit, code, m = _sparse(mesh, known, Y, dictionary=o["dictionary"], dictionary_params=o["dictionary_params"],
                               solver=o["solver"], solver_params=o["solver_params"], channels=o["channels"],
                               cache=o["cache"], stages=stages)
        report.dictionary, report.solver, report.n_atoms = o["dictionary"], o["solver"], m
        report.n_selected = int(np.asarray(code.support).size)
        if method == "sparse_smooth":
            t = time.perf_counter()
            residual = np.where(known[:, None], Y - fit, 0.0)
            fit = fit + baselines.thin_plate_interpolation(mesh.faces, n, known, residual)
            stages["smoothing"] = time.perf_counter() - t
        estimate[unknown] = fit[unknown]
    else:
        t = time.perf_counter()
        if method == "lsm":
            full = baselines.least_squares_mesh(mesh.faces, n, known, Y, weight=o["lsm_weight"])
        elif method == "harmonic":
            full = baselines.harmonic_interpolation(mesh.faces, n, known, Y)
        else:
            full = baselines.thin_plate_interpolation(mesh.faces, n, known, Y)
        estimate[unknown] = full[unknown]
        stages["solve"] = stages.get("solve", 0.0) + time.perf_counter() - t
    return code


def _describe_choice(choice) -> str:
    if choice.lambda2 is None:
        what = "harmonic" if choice.baseline == "harmonic" else "thin-plate"
        return f"{what} only (the dictionary did not lower the held-back error)"
    return f"lambda2 {choice.lambda2:g}, l1 ratio {choice.ratio:g}, {choice.n_selected} atoms used"


def _local(mesh, known, Y, estimate, method, o, patch_params, report, stages, progress):
    """The method on each damage patch (:mod:`.local`): writes the patches' own unknown rows."""
    from specframe_inpainting.local import damage_patches

    t = time.perf_counter()
    patches = damage_patches(mesh.faces, mesh.n_vertices, known, **patch_params)
    stages["patches"] = time.perf_counter() - t
    report.n_patches = len(patches)
    for i, patch in enumerate(patches):
        sub_known = known[patch.vertices]
        sub = Mesh(Y[patch.vertices], patch.faces)
        sub_report = InpaintReport(method, sub.n_vertices, int((~sub_known).sum()), int(sub_known.sum()))
        sub_estimate = Y[patch.vertices].copy()
        _global(sub, sub_known, Y[patch.vertices], sub_estimate, method, o, sub_report, stages)
        rows = patch.vertices[patch.own]
        estimate[rows] = sub_estimate[patch.own]
        report.dictionary, report.solver = sub_report.dictionary, sub_report.solver
        report.n_atoms += sub_report.n_atoms
        report.n_selected += sub_report.n_selected
        report.choices.extend(sub_report.choices)
        if progress is not None:
            progress(i + 1, len(patches))
    return None


@dataclass
class FilledMesh:
    """Holes filled and their inserted vertices estimated: ``mesh`` (original vertices first, then the
    inserted ones), ``fill`` (the :class:`~specframe_inpainting.holes.FillResult`: holes filled, left open,
    failed, checks) and ``estimate`` (the :class:`InpaintReport` of the inserted vertices, or None)."""

    mesh: Mesh
    fill: Any
    estimate: InpaintReport | None

    def to_dict(self) -> dict[str, Any]:
        out = dict(self.fill.to_dict())
        if self.estimate is not None:
            out["estimate"] = self.estimate.to_dict()
        return out


#: The hole-filling methods of :func:`fill_and_inpaint`: ``fair`` and ``cgal`` place the inserted vertices
#: themselves, the others are :data:`METHODS` run on the filled mesh.
FILL_METHODS = ("fair", "cgal") + METHODS
#: The default of :func:`fill_and_inpaint` and ``specframe fill-holes`` (the best measured on cut disks).
DEFAULT_FILL_METHOD = "fair"
#: Rounds of the cotangent fairing: each recomputes the cotangent weights on the previous round's patch.
FAIR_ROUNDS = 3


def fill_and_inpaint(mesh: Mesh, *, method: str = DEFAULT_FILL_METHOD, max_edges: int | None = None,
                     keep_longest: bool = False, **inpaint_options) -> FilledMesh:
    """Algorithm 2 of the method: find the holes, triangulate and refine them (Liepa), then estimate
    the inserted vertices with every original vertex known.

    ``method``:

    * ``"fair"`` (default) — cotangent bi-Laplacian fairing of Liepa's refined patches
      (Botsch & Kobbelt's ``Δ²x = 0`` at the inserted vertices, ``Δ = M⁻¹W`` the cotangent Laplacian):
      the weights are those of the refined patch (the inserted vertices' positions from the refinement,
      an initial surface, not unknown data), recomputed on the result :data:`FAIR_ROUNDS` times
      (:func:`specframe_inpainting.baselines.thin_plate_interpolation` with ``laplacian="cotangent"``);
    * ``"cgal"`` — CGAL's ``triangulate_refine_and_fair_hole``, which places them itself;
    * one of :data:`METHODS` (``"joint"``, ``"sparse"``, ``"thin_plate"``, …) — :func:`inpaint` of the
      inserted vertices; the dictionary methods default to ``mode="local"`` here (one patch per hole:
      the cost grows with the holes, not with the mesh).

    ``inpaint_options`` go to :func:`inpaint` (dictionary, solver, mode, progress, ...).
    """
    from specframe_inpainting.holes import fill_holes

    if method not in FILL_METHODS:
        raise ParameterError(f"unknown hole-filling method {method!r}; choose one of {', '.join(FILL_METHODS)}"
                             + did_you_mean(method, FILL_METHODS))
    filled = fill_holes(mesh, method="cgal" if method == "cgal" else "liepa", max_edges=max_edges,
                        keep_longest=keep_longest, fair=method == "cgal")
    progress = inpaint_options.get("progress")
    if method == "cgal" or not filled.new_vertices.any():
        if progress is not None:
            progress(1, 1)
        return FilledMesh(filled.mesh, filled, None)
    if method == "fair":
        return _fair(filled, progress)
    if method in DICTIONARY_METHODS:  # each hole is a damaged region: its own patch and dictionary
        inpaint_options.setdefault("mode", "local")
    result = inpaint(filled.mesh, ~filled.new_vertices, method=method, **inpaint_options)
    return FilledMesh(result.result_mesh, filled, result.report)


def _fair(filled, progress) -> FilledMesh:
    from specframe_inpainting.baselines import thin_plate_interpolation

    t0 = time.perf_counter()
    m, new = filled.mesh, filled.new_vertices
    X = np.asarray(m.vertices, dtype=np.float64)
    for step in range(FAIR_ROUNDS):
        X = thin_plate_interpolation(m.faces, m.n_vertices, ~new, X, laplacian="cotangent", positions_hint=X)
        if progress is not None:
            progress(step + 1, FAIR_ROUNDS)
    report = InpaintReport("fair", m.n_vertices, int(new.sum()), int((~new).sum()))
    report.seconds = time.perf_counter() - t0
    report.seconds_by_stage = {"solve": report.seconds}
    return FilledMesh(Mesh(X, m.faces, source=m.source), filled, report)
