"""Benchmark: surface inpainting (chapter 4) — Table 4.1, RMSE curves, damaged regions, hole filling.

    python benchmarks/inpainting.py [--quick] [--markdown docs/benchmarks.md] [--threads 1]
                                    [--bunny-eigenvectors 300]

1. **Table 4.1 of the method**: bunny-small, cow, fandisk, homer and the horse decimated to about 8,400
   vertices (``trimesh``'s ``simplify_quadric_decimation(face_count=16800)``: quadric edge collapse by
   fast-simplification) at 20 % and 50 % random missing vertices (``random_unknown``), seeds 0, 1, 2
   averaged: ``joint`` (the default: the joint objective with cross-validated parameters, local patches
   above 5,000 vertices), ``sparse`` (the method: l1 on the MHB, 30 % of n eigenvectors capped at 2000),
   ``sparse_smooth`` and the baselines ``lsm`` (w = 1000), ``harmonic`` and ``thin_plate``; the
   decomposition seconds (first call per connectivity: the eigenbasis is computed), the l1 solve seconds,
   the default's whole call (target on horse-8.4k: ≤ 20 s); the dissertation's numbers next to ours; then
   the lasso on the cow's MHB by FISTA (``l1``) and by coordinate descent (``cd``), same objective.
2. **RMSE against the missing ratio** 10 … 60 % on cow and fandisk (seed 0):
   ``docs/img/inpainting/rmse-<mesh>.png`` and ``.csv``.
3. **Contiguous damaged regions** on fandisk and rocker-arm: geodesic balls of radius 3, 6, 10 % of the
   bounding-box diagonal around the sharpest vertex (largest angle between the normals of two faces
   sharing one of its edges) and around a flat one (smallest such angle, farthest from the sharp
   features); RMSE over the region.
4. **Hole filling**: geodesic disks of radius 3, 6, 10 % of the diagonal cut out of cow, fandisk and
   bunny-small and filled by Liepa + ``joint`` (what ``specframe fill-holes`` does), Liepa + ``sparse``,
   Liepa + ``sparse_smooth``, Liepa + ``thin_plate``, Liepa's flat patch alone and CGAL
   (``fill_holes(method="cgal", fair=True)``); RMS distance of the inserted vertices to the original
   surface in the unit-cube frame, and seconds. Then the real holes of ``stanford-bunny.obj``
   (``max_edges=500``; the default Liepa + joint, timed whole; Liepa + sparse with ``--bunny-sparse``, on
   ``--bunny-eigenvectors`` = 300 eigenvectors by default).

All RMSEs are those of :mod:`specframe_inpainting.inpaint`: the truth is scaled into the unit cube (longest
bounding-box side 1) and the RMSE is ``sqrt(mean over unknown vertices of ‖x − x̂‖²)`` (per vertex,
Euclidean; ``rmse_per_coordinate`` = that / √3).

The eigenbasis of a connectivity is computed once: every ``inpaint`` call gets the same in-memory
cache (a dict; ``cache=`` accepts any object with ``load``/``store``), so the first call on a
connectivity computes the basis exactly as with ``cache=False`` (its ``decomposition`` stage is the
reported decomposition time) and later calls on the same connectivity (other seeds, ratios, regions)
reuse it. No disk cache is read or written.

``sparse_smooth`` is ``Φα̂ + thin_plate(residual on the known rows)`` with the *same* α̂ as ``sparse``
(the l1 solver is deterministic), so it is computed here from the ``sparse`` result's code instead of
solving the l1 problem a second time; the run checks this against one direct
``inpaint(method="sparse_smooth")`` call and prints the largest difference.

Prints plain-text tables and the Markdown section "## Inpainting"; with ``--markdown PATH`` writes that
section into PATH (replacing an earlier copy). ``--quick``: cow and fandisk, seed 0, fewer ratios, radii
and holes (a smoke run); its figures and CSVs go to ``/tmp/specframe-bench-inpainting-quick`` unless
``--markdown`` or ``--out`` is given, so that it does not overwrite the full run's. ``--threads``: BLAS
threads (default 1).
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import shlex
import sys
import time
import warnings
from datetime import datetime, timezone
from pathlib import Path
from types import SimpleNamespace

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import MESHES, ROOT, cpu_model, md_table, plain_table, publish_section  # noqa: E402  (benchmarks run as scripts)

SECTION = "## Inpainting"
IMG = ROOT / "docs" / "img" / "inpainting"
#: Where ``--quick`` (without ``--markdown``) writes its figures and CSVs, so that a smoke run does not
#: overwrite those of the full run that the docs link to.
QUICK_IMG = Path("/tmp/specframe-bench-inpainting-quick")
IMG_REL = "img/inpainting"
DASH = "—"
#: Errors below this (unit cube) are round-off: such methods tie (e.g. a hole in a plane).
EXACT = 1e-12

TABLE_MESHES = ("bunny-small", "cow", "fandisk", "homer", "horse-8.4k")
RATIOS = (0.2, 0.5)
SEEDS = (0, 1, 2)
CURVE_MESHES = ("cow", "fandisk")
CURVE_RATIOS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6)
REGION_MESHES = ("fandisk", "rocker-arm")
RADII = (0.03, 0.06, 0.10)
HOLE_MESHES = (("cow", "flat"), ("fandisk", "flat"), ("fandisk", "sharp"), ("bunny-small", "flat"))
HORSE_FACES = 16800
#: Dictionary size of Liepa + sparse on the 36k-vertex Stanford bunny (the default 2000 is too slow here).
BUNNY_EIGENVECTORS = 300
HORSE_TARGET_S = 20.0
LSM_W = 1000.0

#: The methods of Table 4.1, in column order: key -> (label, inpaint kwargs); sparse_smooth is derived.
TABLE_METHODS = {
    "joint": ("joint (default)", {"method": "joint"}),
    "sparse": ("sparse (l1)", {"method": "sparse", "mode": "global"}),
    "sparse_smooth": ("sparse_smooth", None),
    "lsm": ("lsm (w=1000)", {"method": "lsm", "lsm_weight": LSM_W}),
    "harmonic": ("harmonic", {"method": "harmonic"}),
    "thin_plate": ("thin_plate", {"method": "thin_plate"}),
}
CURVE_METHODS = ("joint", "lsm", "thin_plate", "harmonic")
REGION_METHODS = ("joint", "thin_plate", "lsm", "harmonic")
#: ``--with-sparse``: the dissertation's ``sparse`` and ``sparse_smooth`` in the regions and hole tables too
#: (their l1 fits on the whole mesh are most of the run's time; Table 4.1 always has them).
REGION_METHODS_SPARSE = ("joint", "sparse", "sparse_smooth", "thin_plate", "lsm", "harmonic")
#: The default method's target against least-squares meshes on random missing vertices.
JOINT_TARGET = 0.95

#: Table 4.1 of the dissertation: our mesh -> (their mesh, eigenvectors, decomposition s,
#: {ratio: (error, l1 s)}).
PAPER = {
    "bunny-small": ("bunny 2.5k", 1000, 19.6, {0.2: (1.9e-2, 2.8), 0.5: (2.2e-2, 2.1)}),
    "horse-8.4k": ("horse 8.4k", 4000, 1015.4, {0.2: (8.6e-3, 19.7), 0.5: (1.0e-2, 59.0)}),
    "fandisk": ("fandisk 6.5k", 3000, 445.2, {0.2: (8.8e-3, 17.4), 0.5: (1.2e-2, 33.9)}),
}


def log(msg: str) -> None:
    print(msg, flush=True)


# --------------------------------------------------------------------------------------------
# formatting
# --------------------------------------------------------------------------------------------


def fmt_e(x) -> str:
    return DASH if x is None or not np.isfinite(x) else f"{x:.2e}"


def fmt_s(x) -> str:
    return DASH if x is None or not np.isfinite(x) else (f"{x:.2f}" if x < 100 else f"{x:.0f}")




def show(title: str, header, rows) -> None:
    log(f"\n{title}\n{plain_table(header, rows)}\n")


def mark_best(values: dict, plain: bool) -> dict:
    """Formatted RMSEs, the smallest marked (``*`` in plain text, bold in Markdown)."""
    finite = {k: v for k, v in values.items() if v is not None and np.isfinite(v)}
    best = min(finite.values()) if finite else None
    out = {}
    for k, v in values.items():
        s = fmt_e(v)
        if best is not None and v is not None and np.isfinite(v) and (
                fmt_e(v) == fmt_e(best) or (best < EXACT and v < EXACT)):
            s = f"{s}*" if plain else f"**{s}**"
        out[k] = s
    return out


def _shown(path: Path) -> str:
    try:
        return str(path.relative_to(ROOT))
    except ValueError:
        return str(path)


def write_csv(path: Path, header, rows) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    log(f"wrote {_shown(path)}")


# --------------------------------------------------------------------------------------------
# the shared machinery
# --------------------------------------------------------------------------------------------


class MemoryCache:
    """An in-memory stand-in for :class:`specframe.spectral.cache.ArrayCache` (``load``/``store`` only)."""

    def __init__(self):
        self.entries: dict = {}

    def load(self, key, validate=None):
        entry = self.entries.get(key)
        if entry is not None and validate is not None and validate(entry):
            return None  # what the disk cache does with an entry its validator rejects: recompute
        return entry

    def store(self, key, arrays, attrs=None) -> bool:
        self.entries[key] = SimpleNamespace(arrays=dict(arrays), attrs=dict(attrs or {}))
        return True

    def clear(self) -> None:
        self.entries.clear()


class Bench:
    """``inpaint`` with one in-memory eigenbasis cache; remembers the first decomposition per connectivity."""

    def __init__(self):
        from specframe_inpainting import inpaint as mod

        self.mod = mod
        self.cache = MemoryCache()
        self.decomposition: dict[str, float] = {}
        self.calls = 0
        self.tp_choices = 0
        self.joint_fits = 0

    @staticmethod
    def connectivity(mesh) -> str:
        from specframe import Mesh

        return Mesh(np.zeros((mesh.n_vertices, 3)), mesh.faces).digest

    def inpaint(self, mesh, known, truth, **kwargs):
        key = self.connectivity(mesh)
        res = self.mod.inpaint(mesh, known, truth=truth, cache=self.cache, **kwargs)
        self.calls += 1
        self.joint_fits += len(res.report.choices)
        self.tp_choices += sum(" only (the dictionary" in c for c in res.report.choices)
        dec = res.report.seconds_by_stage.get("decomposition")
        if dec is not None and key not in self.decomposition:
            self.decomposition[key] = dec
        return res

    def atoms(self, mesh):
        """The default MHB dictionary of ``mesh`` (from the in-memory cache when its basis is there)."""
        from specframe import Mesh
        from specframe.plugin import registry
        from specframe.spectral.shape import Shape

        n = mesh.n_vertices
        k = max(1, min(self.mod.DEFAULT_MAX_EIGENVECTORS, int(round(self.mod.DEFAULT_FRACTION * n))))
        return registry.create("dictionary", "mhb", n_eigenvectors=k).build(
            Shape(Mesh(np.zeros((n, 3)), mesh.faces), cache=self.cache))

    def oracle(self, mesh) -> float:
        """RMSE (unit cube, all vertices) of the least-squares fit of the true shape in the whole dictionary:
        what the best coefficients — all vertices known, no sparsity — leave."""
        atoms = self.atoms(mesh)
        k = atoms.shape[1]
        Phi = atoms.atoms(np.arange(k)) if hasattr(atoms, "atoms") else np.asarray(atoms)
        Phi = np.asarray(Phi)
        V = np.asarray(mesh.vertices, dtype=np.float64)
        coef, *_ = np.linalg.lstsq(Phi, V, rcond=None)
        return self.mod.rmse_unknown(V, Phi @ coef, np.ones(len(V), dtype=bool))[0]

    def sparse_smooth_from(self, mesh, known, truth, res):
        """``sparse_smooth`` from the code of a ``sparse`` result (the estimate (n, 3), RMSE, smoothing s)."""
        from specframe_inpainting import baselines

        t0 = time.perf_counter()
        n = mesh.n_vertices
        atoms = self.atoms(mesh)
        code = res.code
        cols = atoms.atoms(code.support) if hasattr(atoms, "atoms") else np.asarray(atoms)[:, code.support]
        fit = cols @ code.coefficients
        V = np.asarray(mesh.vertices, dtype=np.float64)
        Y = np.where(known[:, None], V, 0.0)
        residual = np.where(known[:, None], Y - fit, 0.0)
        full = fit + baselines.thin_plate_interpolation(mesh.faces, n, known, residual)
        est = Y.copy()
        est[~known] = full[~known]
        rmse = self.mod.rmse_unknown(truth, est, ~known)[0] if truth is not None else float("nan")
        return est, rmse, time.perf_counter() - t0


def load_mesh(name: str):
    """A benchmark mesh by name; ``horse-8.4k`` is the horse decimated by quadric edge collapse."""
    from specframe import Mesh

    if name == "horse-8.4k":
        import trimesh

        tm = trimesh.load(MESHES / "horse.ply", process=False)
        dec = tm.simplify_quadric_decimation(face_count=HORSE_FACES)
        return Mesh(np.asarray(dec.vertices, dtype=np.float64), np.asarray(dec.faces, dtype=np.int64),
                    source="horse.ply decimated")
    candidates = [c for c in sorted(MESHES.glob(f"{name}.*")) if c.suffix.lower() in (".obj", ".ply", ".off")]
    if not candidates:
        raise SystemExit(f"mesh {name!r} not found in {MESHES}")
    return Mesh.load(candidates[0])


class Meshes(dict):
    def __missing__(self, name):
        mesh = load_mesh(name)
        self[name] = mesh
        log(f"loaded {name}: {mesh.n_vertices:,} vertices, {mesh.n_faces:,} faces")
        return mesh


def _non_manifold_edges(mesh) -> int:
    from specframe.mesh.topology import unique_edges

    return int((unique_edges(np.asarray(mesh.faces))[1] > 2).sum())


def n_eigenvectors(n: int) -> int:
    from specframe_inpainting.inpaint import DEFAULT_FRACTION, DEFAULT_MAX_EIGENVECTORS

    return max(1, min(DEFAULT_MAX_EIGENVECTORS, int(round(DEFAULT_FRACTION * n))))


def diagonal(V) -> float:
    V = np.asarray(V)
    return float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))


def all_methods(bench: Bench, mesh, known, methods, *, tag: str) -> dict:
    """``{method: {"rmse", "rmse_pc", "solve", "seconds", "atoms", "used", "estimate"}}`` for the named methods."""
    truth = np.asarray(mesh.vertices, dtype=np.float64)
    out = {}
    sparse_res = None
    for key in methods:
        if key == "sparse_smooth":
            continue
        label, kwargs = TABLE_METHODS[key]
        res = bench.inpaint(mesh, known, truth, **kwargs)
        rep = res.report
        out[key] = {"rmse": rep.rmse, "rmse_pc": rep.rmse_per_coordinate,
                    "solve": rep.seconds_by_stage.get("solve", float("nan")), "seconds": rep.seconds,
                    "decomposition": rep.seconds_by_stage.get("decomposition", float("nan")),
                    "atoms": rep.n_atoms, "used": rep.n_selected, "estimate": res.vertices}
        if key == "sparse":
            sparse_res = res
    if "sparse_smooth" in methods:
        if sparse_res is None:
            raise RuntimeError("sparse_smooth needs the sparse result")
        est, rmse, extra = bench.sparse_smooth_from(mesh, known, truth, sparse_res)
        s = out["sparse"]
        out["sparse_smooth"] = {"rmse": rmse, "rmse_pc": rmse / np.sqrt(3.0), "solve": s["solve"],
                                "seconds": s["seconds"] + extra, "decomposition": s["decomposition"],
                                "atoms": s["atoms"], "used": s["used"], "estimate": est}
    out = {k: out[k] for k in methods}
    log(f"  {tag}: " + ", ".join(f"{k} {fmt_e(v['rmse'])}" for k, v in out.items())
        + (f" (l1 solve {out['sparse']['solve']:.1f} s" if "sparse" in out else "")
        + (f", omp solve {out['omp']['solve']:.1f} s" if "omp" in out else "")
        + (")" if "sparse" in out else ""))
    return out


# --------------------------------------------------------------------------------------------
# 1. Table 4.1
# --------------------------------------------------------------------------------------------


def table_41(bench: Bench, meshes: Meshes, names, ratios, seeds, check_mesh: str):
    results: dict = {}   # (name, ratio, seed) -> methods dict
    info: dict = {}
    check_line = ""
    raw = []
    for name in names:
        mesh = meshes[name]
        n = mesh.n_vertices
        key = bench.connectivity(mesh)
        log(f"{name}: {n:,} vertices, {n_eigenvectors(n)} eigenvectors")
        for ratio in ratios:
            for seed in seeds:
                from specframe_inpainting.regions import random_unknown

                known = ~random_unknown(n, ratio, seed)
                r = all_methods(bench, mesh, known, tuple(TABLE_METHODS), tag=f"{name} {100 * ratio:.0f} % seed {seed}")
                results[(name, ratio, seed)] = r
                for m, v in r.items():
                    raw.append([name, n, ratio, seed, m, f"{v['rmse']:.6e}", f"{v['rmse_pc']:.6e}",
                                f"{v['solve']:.3f}", f"{v['seconds']:.3f}", v["atoms"], v["used"]])
                if name == check_mesh and not check_line:
                    truth = np.asarray(mesh.vertices)
                    direct = bench.inpaint(mesh, known, truth, method="sparse_smooth")
                    gap = float(np.abs(direct.vertices - r["sparse_smooth"]["estimate"]).max()) / \
                        bench.mod.unit_cube_side(truth)
                    check_line = (f"Check: `sparse_smooth` computed from the `sparse` code vs a direct "
                                  f"`inpaint(method=\"sparse_smooth\")` call on {name} at {100 * ratio:.0f} % "
                                  f"(seed {seed}): largest coordinate difference {gap:.1e} (unit cube); RMSE "
                                  f"{direct.report.rmse:.4e} vs {r['sparse_smooth']['rmse']:.4e}.")
                    log(check_line)
        info[name] = {"n": n, "k": n_eigenvectors(n), "decomposition": bench.decomposition.get(key, float("nan")),
                      "oracle": bench.oracle(mesh)}
        log(f"  {name}: best fit of the whole shape in the {n_eigenvectors(n)}-atom MHB (all vertices known): RMSE "
            f"{info[name]['oracle']:.2e}")
    write_csv(IMG / "table41.csv", ["mesh", "vertices", "missing_ratio", "seed", "method", "rmse",
                                    "rmse_per_coordinate", "solve_s", "seconds", "atoms", "atoms_used"], raw)

    def mean(name, ratio, method, field="rmse"):
        vals = [results[(name, ratio, s)][method][field] for s in seeds if (name, ratio, s) in results]
        return float(np.mean(vals)) if vals else float("nan")

    def spread(name, ratio, method):
        vals = [results[(name, ratio, s)][method]["rmse"] for s in seeds]
        return float(np.std(vals))

    header = ["mesh", "vertices", "eigenvectors", "decomposition s", "missing"] + \
        [TABLE_METHODS[m][0] for m in TABLE_METHODS] + ["MHB best fit", "joint / lsm", "joint s", "l1 solve s",
                                                        "sparse (l1) per coord.", "sparse total s (decomp. + l1)"]
    prow, mrow = [], []
    for name in names:
        d = info[name]
        for ratio in ratios:
            vals = {m: mean(name, ratio, m) for m in TABLE_METHODS}
            common = [name, f"{d['n']:,}", str(d["k"]), fmt_s(d["decomposition"]), f"{100 * ratio:.0f} %"]
            tail = [fmt_e(d["oracle"]), f"{mean(name, ratio, 'joint') / mean(name, ratio, 'lsm'):.3f}",
                    fmt_s(mean(name, ratio, "joint", "seconds")), fmt_s(mean(name, ratio, "sparse", "solve")),
                    fmt_e(mean(name, ratio, "sparse", "rmse_pc")),
                    fmt_s(d["decomposition"] + mean(name, ratio, "sparse", "solve"))]
            p, md = mark_best(vals, True), mark_best(vals, False)
            prow.append(common + [p[m] for m in TABLE_METHODS] + tail)
            mrow.append(common + [md[m] for m in TABLE_METHODS] + tail)
    show(f"Table 4.1 (RMSE over the unknown vertices, unit cube, per-vertex Euclidean; mean of seeds "
         f"{', '.join(map(str, seeds))}; * = best)", header, prow)

    # --- who wins, and the LSM target ---
    winners: dict[str, int] = {}
    ratios_l1, ratios_smooth, lines = [], [], []
    met = 0
    for name in names:
        for ratio in ratios:
            vals = {m: mean(name, ratio, m) for m in TABLE_METHODS}
            w = min(vals, key=vals.get)
            winners[w] = winners.get(w, 0) + 1
            q = vals["sparse"] / vals["lsm"]
            ratios_l1.append(q)
            ratios_smooth.append(vals["sparse_smooth"] / vals["lsm"])
            met += vals["sparse"] < vals["lsm"]
    total = len(ratios_l1)
    win_text = ", ".join(f"`{TABLE_METHODS[k][0]}` {v}" for k, v in sorted(winners.items(), key=lambda kv: -kv[1]))
    lines.append(f"Best method per (mesh, ratio) over {total} cases: {win_text}.")
    lines.append(f"`sparse` (l1, the dissertation's method) RMSE / `lsm` RMSE: mean {np.mean(ratios_l1):.2f}× "
                 f"(range {min(ratios_l1):.2f}–{max(ratios_l1):.2f}); `sparse_smooth` / `lsm`: mean "
                 f"{np.mean(ratios_smooth):.3f}× (range {min(ratios_smooth):.3f}–{max(ratios_smooth):.3f}).")
    orc = [mean(n_, r_, "sparse") / info[n_]["oracle"] for n_ in names for r_ in ratios]
    below = sum(info[n_]["oracle"] < mean(n_, r_, "lsm") for n_ in names for r_ in ratios)
    lines.append(f"The best fit of the whole shape in the same MHB (every vertex known) is below LSM's RMSE in {below} "
                 f"of {total} cases; the l1 estimate's RMSE is {np.mean(orc):.1f}× that best fit on average (range "
                 f"{min(orc):.1f}–{max(orc):.1f}). The best fit is not an estimate: it sees the unknown vertices.")
    jq = {(n_, r_): mean(n_, r_, "joint") / mean(n_, r_, "lsm") for n_ in names for r_ in ratios}
    both = [n_ for n_ in names if all(jq[(n_, r_)] <= JOINT_TARGET for r_ in ratios)]
    need = min(4, len(names))
    lines.append(f"Target \"the default (`joint`) at least {100 * (1 - JOINT_TARGET):.0f} % below LSM at "
                 + " and ".join(f"{100 * r_:.0f} %" for r_ in ratios) + f" on at least {need} of {len(names)} meshes\": "
                 + ("met" if len(both) >= need else "missed")
                 + f" ({len(both)} of {len(names)}); joint / lsm: "
                 + "; ".join(f"{n_} {100 * r_:.0f} % {jq[(n_, r_)]:.3f}" for n_ in names for r_ in ratios)
                 + f" (mean {np.mean(list(jq.values())):.3f}). Cross-validation chose an interpolation candidate (thin-plate "
                 f"or harmonic: no dictionary) in {bench.tp_choices} of {bench.joint_fits} joint fits (patches) in this table.")
    if met == total:
        lines.append(f"Target \"sparse below LSM\": met (the l1 sparse method is below LSM in all {total} cases).")
    else:
        lines.append(f"Target \"sparse below LSM\": {'missed' if met == 0 else 'met only in part'} — the l1 sparse "
                     f"method is below LSM in {met} of {total} cases; its RMSE is {np.mean(ratios_l1):.2f}× LSM's on "
                     "average. (`lsm` with w = 1000 and `thin_plate` agree to the digits shown: LSM tends to the "
                     "thin-plate interpolation as w → ∞, differing by O(1/w²).)")
    horse = []
    if "horse-8.4k" in names:
        d = info["horse-8.4k"]
        for ratio in ratios:
            tot = mean("horse-8.4k", ratio, "joint", "seconds")
            status = "met" if tot <= HORSE_TARGET_S else f"missed ({tot / HORSE_TARGET_S:.1f}× the target)"
            horse.append(f"horse-8.4k at {100 * ratio:.0f} %: the default pipeline (`joint`, local patches: "
                         f"eigenbases of the patches, cross-validation and fits, one `inpaint` call) {tot:.1f} s "
                         f"(mean of the seeds); target ≤ {HORSE_TARGET_S:g} s: {status}.")
            tot = d["decomposition"] + mean("horse-8.4k", ratio, "sparse", "solve")
            status = "met" if tot <= HORSE_TARGET_S else f"missed ({tot / HORSE_TARGET_S:.1f}× the target)"
            horse.append(f"horse-8.4k at {100 * ratio:.0f} %: sparse pipeline {d['decomposition']:.1f} s "
                         f"decomposition + {mean('horse-8.4k', ratio, 'sparse', 'solve'):.1f} s l1 = {tot:.1f} s; "
                         f"target ≤ {HORSE_TARGET_S:g} s (the dissertation: 1015.4 s + "
                         f"{PAPER['horse-8.4k'][3][ratio][1]} s): {status}.")
    else:
        horse.append("horse-8.4k: timing target not evaluated (not run with --quick).")
    for line in lines + horse:
        log(line)

    # --- the dissertation's numbers ---
    ph = ["ours", "theirs", "missing", "their error (eigenvectors)", "our sparse (l1), per vertex",
          "our sparse (l1), per coordinate", "our sparse_smooth", "our lsm", "their decomp. + l1 s",
          "our decomp. + l1 s"]
    prow2 = []
    for name, (theirs, k, dec, per) in PAPER.items():
        if name not in names:
            continue
        for ratio in ratios:
            err, l1s = per[ratio]
            prow2.append([f"{name} ({info[name]['n']:,}, {info[name]['k']} eigenvectors)", theirs,
                          f"{100 * ratio:.0f} %", f"{err:.1e} ({k})", fmt_e(mean(name, ratio, "sparse")),
                          fmt_e(mean(name, ratio, "sparse", "rmse_pc")), fmt_e(mean(name, ratio, "sparse_smooth")),
                          fmt_e(mean(name, ratio, "lsm")), f"{dec:g} + {l1s:g}",
                          f"{info[name]['decomposition']:.1f} + {mean(name, ratio, 'sparse', 'solve'):.1f}"])
    if prow2:
        show("Against the dissertation's Table 4.1", ph, prow2)
    spread_line = "" if len(seeds) < 2 else "Seed spread (standard deviation of the RMSE over the seeds, joint / lsm): " + "; ".join(
        f"{n_} {100 * r_:.0f} % {spread(n_, r_, 'joint'):.1e} / {spread(n_, r_, 'lsm'):.1e}" for n_ in names for r_ in ratios) + "."

    md = [
        "### Table 4.1: recovery of random missing vertices",
        "",
        f"Random missing vertices (`random_unknown(n, ratio, seed)`), seeds {', '.join(map(str, seeds))}, "
        "mean RMSE over the unknown vertices in the unit cube (per-vertex Euclidean norm; best in bold). "
        "`joint` is the default: the joint objective on the MHB (30 % of n, or of each patch's vertices, capped at "
        "2000) with λ₁, λ₂ cross-validated on held-back known vertices plus the thin-plate interpolation of its "
        "residual, on the whole mesh up to 5,000 vertices and on local patches above (fandisk, homer, horse-8.4k); "
        "joint s: its whole `inpaint` call (eigenbases included). "
        "`sparse (l1)` is the dissertation's method (l1 on the MHB, dictionary 30 % of n capped at 2000, "
        "default scaled-lasso λ); `sparse (omp)` the same dictionary with OMP; `sparse_smooth` adds the "
        "thin-plate interpolation of the l1 fit's residual; `lsm` least-squares meshes with w = 1000, "
        "`harmonic` and `thin_plate` uniform-Laplacian interpolation. MHB best fit: the RMSE over all vertices of "
        "the least-squares fit of the true shape in the whole dictionary (every vertex known, no sparsity) — "
        "a floor for any estimate made of these atoms alone. Decomposition s: the eigenbasis "
        "computation of the first call on each mesh (computed, not read from a cache); l1 solve s: mean "
        "`seconds_by_stage['solve']` of the l1 fits. "
        + ("horse-8.4k is `horse.ply` decimated with `trimesh.load(path, process=False)."
           f"simplify_quadric_decimation(face_count={HORSE_FACES})` (quadric edge collapse by "
           f"fast-simplification): {info['horse-8.4k']['n']:,} vertices, {meshes['horse-8.4k'].n_faces:,} faces, "
           f"{_non_manifold_edges(meshes['horse-8.4k'])} non-manifold edges (no boundary); the graph-Laplacian "
           "dictionary and the baselines need no manifold." if "horse-8.4k" in info else ""),
        "",
        md_table(header, mrow),
        "",
    ] + ([spread_line, ""] if spread_line else [])
    if prow2:
        md += ["Next to the dissertation's Table 4.1 (their bunny has 2.5k vertices, ours 1.8k: not the same mesh; "
               "their dictionaries are larger — 1000/4000/3000 eigenvectors — and their timings are on a quad-core "
               "2.4 GHz PC). Their RMSE is \"of the coordinates\"; if it is per coordinate, compare it with our "
               "per-coordinate column (ours per vertex / √3):", "", md_table(ph, prow2), ""]
    md += [f"* {line}" for line in lines + horse + ([check_line] if check_line else [])]
    md.append("")
    return results, info, "\n".join(md), lines + horse


def solver_timing(bench: Bench, meshes: Meshes, name: str = "cow", ratio: float = 0.2) -> tuple[str, list]:
    """The lasso on the MHB's known rows, one α, by FISTA (``l1``) and coordinate descent (``cd``)."""
    from specframe.plugin import registry
    from specframe_inpainting.regions import random_unknown

    mesh = meshes[name]
    atoms = bench.atoms(mesh)
    known = ~random_unknown(mesh.n_vertices, ratio, 0)
    rows = np.flatnonzero(known)
    Y = np.where(known[:, None], np.asarray(mesh.vertices), 0.0)
    A = atoms.atoms(np.arange(atoms.shape[1]))[rows]
    alpha = 1e-3 * float(np.abs(A.T @ Y[rows]).max())

    def objective(code):
        X = np.zeros((atoms.shape[1], 3))
        X[code.support] = code.coefficients
        return float(0.5 * np.sum((Y[rows] - A @ X) ** 2) + alpha * np.abs(X).sum())

    out = {}
    for label, solver, params in (("FISTA (l1, path of 20 α)", "l1", {"alpha": alpha}),
                                  ("FISTA (l1, path=1)", "l1", {"alpha": alpha, "path": 1}),
                                  ("coordinate descent (cd, celer)", "cd", {"alpha": alpha, "backend": "celer"}),
                                  ("coordinate descent (cd, scikit-learn)", "cd", {"alpha": alpha, "backend": "sklearn"})):
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            code = registry.create("solver", solver, **params).solve(atoms, Y, rows=rows)
        out[label] = (time.perf_counter() - t0, objective(code), int(np.asarray(code.support).size))
        log(f"  {label}: {out[label][0]:.2f} s, objective {out[label][1]:.6e}, {out[label][2]} atoms")
    best = min(v[1] for v in out.values())
    cd_s = out["coordinate descent (cd, celer)"][0]
    header = ["solver", "seconds", "objective", "objective − best (relative)", "atoms used", "seconds / cd (celer)"]
    rows_ = [[k, fmt_s(v[0]), f"{v[1]:.6e}", f"{(v[1] - best) / best:.1e}", str(v[2]), f"{v[0] / cd_s:.1f}"]
             for k, v in out.items()]
    show(f"The lasso on {name}'s MHB ({atoms.shape[1]} atoms, {rows.size} known rows, 3 channels), one α", header, rows_)
    ratio_fista = out["FISTA (l1, path of 20 α)"][0] / cd_s
    line = (f"Lasso on the {name} MHB ({atoms.shape[1]} atoms, {rows.size:,} known rows, x, y, z; α = 10⁻³ α_max, the "
            f"same objective ½‖y − Ax‖² + α‖x‖₁): coordinate descent (`cd`, celer) {cd_s:.2f} s against FISTA (`l1`) "
            f"{out['FISTA (l1, path of 20 α)'][0]:.2f} s along its default path ({ratio_fista:.1f}×) and "
            f"{out['FISTA (l1, path=1)'][0]:.2f} s at α directly; objectives in the table.")
    # the sparse method's own path: the scaled-lasso default α, which walks many small α values
    path = {}
    for label, params in (("FISTA (engine='fista', the default)", {}), ("coordinate descent (engine='cd')",
                                                                      {"engine": "cd"})):
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            code = registry.create("solver", "l1", **params).solve(atoms, Y, rows=rows)
        path[label] = (time.perf_counter() - t0, int(np.asarray(code.support).size))
        log(f"  l1 scaled-lasso default, {label}: {path[label][0]:.2f} s, {path[label][1]} atoms")
    (f_s, f_n), (c_s, c_n) = path.values()
    line2 = (f"`l1` with its scaled-lasso default α (what `sparse` runs: the path of 20 warm-started α down to the "
             f"noise rule), the same rows: FISTA {f_s:.2f} s ({f_n} atoms), coordinate descent (`engine='cd'`) "
             f"{c_s:.2f} s ({c_n} atoms) — {'faster' if c_s < f_s else 'not faster'} along that path, so "
             "`sparse` keeps FISTA as its engine.")
    md = ["### The lasso solvers on an explicit dictionary", "", md_table(header, rows_), "", f"* {line}",
          f"* {line2}", ""]
    return "\n".join(md), [line, line2]


# --------------------------------------------------------------------------------------------
# 2. Curves
# --------------------------------------------------------------------------------------------


def curves(bench: Bench, meshes: Meshes, names, ratios, table_results) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from specframe_inpainting.regions import random_unknown

    md = ["### RMSE against the missing ratio", ""]
    for name in names:
        mesh = meshes[name]
        n = mesh.n_vertices
        data = {}
        for ratio in ratios:
            r = table_results.get((name, ratio, 0))
            if r is None:
                r = all_methods(bench, mesh, ~random_unknown(n, ratio, 0), CURVE_METHODS,
                                tag=f"{name} {100 * ratio:.0f} % seed 0")
            data[ratio] = r
        rows = [[name, n, ratio, m, f"{data[ratio][m]['rmse']:.6e}", f"{data[ratio][m]['rmse_pc']:.6e}",
                 f"{data[ratio][m]['seconds']:.3f}"] for ratio in ratios for m in CURVE_METHODS]
        write_csv(IMG / f"rmse-{name}.csv", ["mesh", "vertices", "missing_ratio", "method", "rmse",
                                             "rmse_per_coordinate", "seconds"], rows)
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        styles = {"joint": "o-", "sparse": "o-", "sparse_smooth": "s-", "lsm": "^--", "thin_plate": "x:", "harmonic": "d-."}
        for m in CURVE_METHODS:
            ax.plot([100 * r for r in ratios], [data[r][m]["rmse"] for r in ratios], styles[m],
                    label=TABLE_METHODS[m][0])
        ax.set_xlabel("missing vertices (%)")
        ax.set_ylabel("RMSE over the missing vertices (unit cube)")
        ax.set_yscale("log")
        ax.set_title(f"{name} ({n:,} vertices, {n_eigenvectors(n)} eigenvectors), seed 0")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        fig.tight_layout()
        png = IMG / f"rmse-{name}.png"
        fig.savefig(png, dpi=110)
        plt.close(fig)
        log(f"wrote {_shown(png)}")
        header = ["method"] + [f"{100 * r:.0f} %" for r in ratios]
        trows = [[TABLE_METHODS[m][0]] + [fmt_e(data[r][m]["rmse"]) for r in ratios] for m in CURVE_METHODS]
        show(f"RMSE against the missing ratio, {name} (seed 0)", header, trows)
        md += [f"![RMSE against the missing ratio, {name}]({IMG_REL}/rmse-{name}.png)", "",
               f"{name} ({n:,} vertices), seed 0 (CSV: [{IMG_REL}/rmse-{name}.csv]({IMG_REL}/rmse-{name}.csv)):", "",
               md_table(header, trows), ""]
    return "\n".join(md)


# --------------------------------------------------------------------------------------------
# 3. Damaged regions
# --------------------------------------------------------------------------------------------


def vertex_sharpness(mesh) -> np.ndarray:
    """Per vertex: the largest angle (degrees) between the normals of the two faces of one of its edges."""
    V, F = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    fn = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300)
    e = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    face = np.tile(np.arange(len(F)), 3)
    order = np.lexsort((e[:, 1], e[:, 0]))
    e, face = e[order], face[order]
    same = np.all(e[1:] == e[:-1], axis=1)
    # manifold pairs: consecutive equal edges not part of a run of three or more
    run3 = np.zeros(len(same), dtype=bool)
    run3[1:] |= same[1:] & same[:-1]
    run3[:-1] |= same[1:] & same[:-1]
    pair = np.flatnonzero(same & ~run3)
    cosang = np.clip(np.sum(fn[face[pair]] * fn[face[pair + 1]], axis=1), -1.0, 1.0)
    ang = np.degrees(np.arccos(cosang))
    out = np.zeros(len(V))
    np.maximum.at(out, e[pair, 0], ang)
    np.maximum.at(out, e[pair, 1], ang)
    return out


def pick_centres(mesh) -> dict:
    """``{"sharp": v, "flat": v}`` and their sharpness (degrees)."""
    from scipy.spatial import cKDTree

    s = vertex_sharpness(mesh)
    V = np.asarray(mesh.vertices)
    sharp = int(np.argmax(s))
    features = np.flatnonzero(s >= 0.5 * s.max())
    low = np.flatnonzero(s <= s.min() + 1e-6)
    if len(low) < 10:
        low = np.argsort(s)[: max(10, len(s) // 100)]
    dist, _ = cKDTree(V[features]).query(V[low])
    flat = int(low[np.argmax(dist)])
    return {"sharp": (sharp, float(s[sharp])), "flat": (flat, float(s[flat])),
            "features": int(len(features)), "max": float(s.max())}


def regions(bench: Bench, meshes: Meshes, names, radii, methods=REGION_METHODS) -> str:
    from specframe_inpainting.regions import ball

    rows, csv_rows, notes, centre_lines = [], [], [], []
    to_best: dict[str, list[float]] = {}  # per method: its RMSE / the best smoothing baseline's, per region
    wins = {m: [] for m in ("joint", "sparse", "sparse_smooth") if m in methods}
    ratio_cols = [m for m in ("joint", "sparse", "sparse_smooth") if m in methods]
    for name in names:
        mesh = meshes[name]
        diag = diagonal(mesh.vertices)
        c = pick_centres(mesh)
        centre_lines.append(f"{name}: sharp centre vertex {c['sharp'][0]} ({c['sharp'][1]:.1f}°, the largest), flat "
                            f"centre vertex {c['flat'][0]} ({c['flat'][1]:.2f}°, farthest among the least sharp "
                            f"vertices from the {c['features']} vertices ≥ half the largest angle)")
        log(centre_lines[-1])
        for kind in ("sharp", "flat"):
            v = c[kind][0]
            for rad in radii:
                region = ball(mesh, v, rad * diag, metric="geodesic")
                r = all_methods(bench, mesh, ~region, methods,
                                tag=f"{name} {kind} r={100 * rad:.0f} % ({int(region.sum())} vertices)")
                vals = {m: r[m]["rmse"] for m in methods}
                best_smooth = min(vals["thin_plate"], vals["lsm"], vals["harmonic"])
                for m in wins:
                    wins[m].append((name, kind, rad, vals[m] <= best_smooth, vals[m] / best_smooth))
                for m in methods:
                    to_best.setdefault(m, []).append(vals[m] / best_smooth)
                fm = mark_best(vals, False)
                fp = mark_best(vals, True)
                base = [name, f"{kind} (v {v})", f"{100 * rad:.0f} %", f"{int(region.sum()):,}"]
                ratios_ = [f"{vals[m] / vals['thin_plate']:.3f}" for m in ratio_cols]
                rows.append((base + [fp[m] for m in methods] + ratios_, base + [fm[m] for m in methods] + ratios_))
                csv_rows += [[name, kind, v, rad, int(region.sum()), m, f"{vals[m]:.6e}", f"{r[m]['seconds']:.3f}"]
                             for m in methods]
    write_csv(IMG / "regions.csv", ["mesh", "centre", "vertex", "radius_fraction_of_diagonal", "region_vertices",
                                    "method", "rmse", "seconds"], csv_rows)
    header = ["mesh", "centre", "radius", "region vertices"] + [TABLE_METHODS[m][0] for m in methods] + \
        [f"{m} / thin_plate" for m in ratio_cols]
    show("Damaged regions (geodesic balls; RMSE over the region, unit cube; * = best)", header, [r[0] for r in rows])
    labels = {"joint": "`joint` (the default)", "sparse": "`sparse` (l1)", "sparse_smooth": "`sparse_smooth`"}
    for m, label in ((m, labels[m]) for m in wins):
        beat = [f"{a} {b} {100 * c:.0f} % ({q:.2f}×)" for a, b, c, ok, q in wins[m] if ok]
        lose = [f"{a} {b} {100 * c:.0f} % ({q:.2f}×)" for a, b, c, ok, q in wins[m] if not ok]
        if m == "joint":
            need = min(8, len(wins[m]))
            notes.append(f"Target \"the default at or below the best smoothing baseline in at least {need} of "
                         f"{len(wins[m])} regions\": {'met' if len(beat) >= need else 'missed'} ({len(beat)}).")
        notes.append(f"{label} is at or below the best smoothing baseline (thin_plate, lsm, harmonic) in {len(beat)} of "
                     f"{len(wins[m])} regions" + (f": {', '.join(beat)}" if beat else "")
                     + (f"; it does not in {', '.join(lose)}" if lose else "") + " (ratio = its RMSE / the best "
                     "smoothing baseline's).")
    notes.append("Mean over the regions of each method's RMSE / the best smoothing baseline's (1 = always the best "
                 "baseline): " + ", ".join(f"{TABLE_METHODS[m][0]} {np.mean(q):.3f}" for m, q in to_best.items()) + ".")
    for line in notes:
        log(line)
    md = ["### Contiguous damaged regions on CAD meshes", "",
          "The region is a geodesic ball (`ball(mesh, v, r, metric=\"geodesic\")`, heat method) of radius r = 3, 6, "
          "10 % of the bounding-box diagonal; all its vertices are unknown and re-estimated (the `repair` task). "
          "Centres: the vertex with the largest dihedral measure (max over its edges of the angle between the two "
          "faces' normals: a corner or sharp edge) and a flat one (the least sharp vertex farthest from the sharp "
          "features). " + "; ".join(centre_lines) + ". RMSE over the region's vertices in the unit cube; best in bold.",
          "", md_table(header, [r[1] for r in rows]), ""] + [f"* {line}" for line in notes] + [""]
    return "\n".join(md), notes


# --------------------------------------------------------------------------------------------
# 4. Hole filling
# --------------------------------------------------------------------------------------------


def split_non_manifold(mesh):
    """``(mesh, count)``: every non-manifold (bow-tie) vertex split into one vertex per fan of faces.

    The surface is unchanged; the extra copies are appended (ids ``n, n+1, …``). CGAL's halfedge
    structure cannot hold a bow-tie vertex (``cow.obj`` has one).
    """
    from specframe import Mesh
    from specframe.mesh.topology import non_manifold_vertices
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    F = np.array(mesh.faces, dtype=np.int64)
    V = np.asarray(mesh.vertices, dtype=np.float64)
    bad = non_manifold_vertices(F, len(V))
    extra = []
    for v in bad.tolist():
        faces = np.flatnonzero((F == v).any(axis=1))
        # link two faces of the fan when they share an edge through v
        other = [set(F[f].tolist()) - {v} for f in faces]
        rows, cols = [], []
        for a in range(len(faces)):
            for b in range(a + 1, len(faces)):
                if other[a] & other[b]:
                    rows.append(a)
                    cols.append(b)
        g = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(faces), len(faces)))
        count, labels = connected_components(g, directed=False)
        for c in range(1, count):
            new_id = len(V) + len(extra)
            extra.append(V[v])
            for f in faces[labels == c]:
                F[f][F[f] == v] = new_id
    if not extra:
        return mesh, 0
    return Mesh(np.vstack([V, np.array(extra)]), F, source=mesh.source), len(bad)


def cut_disk(mesh, centre: int, radius: float):
    """Remove the faces whose three vertices lie in the geodesic ball; drop the unreferenced vertices.

    Faces around a vertex left non-manifold (bow-tie) by the cut are removed as well (the count of
    removed faces includes them).

    Returns ``(cut mesh, kept (ids of the original vertices, in order: cut vertex i is original kept[i]),
    removed vertex ids, removed face count)``.
    """
    from specframe import Mesh
    from specframe_inpainting.regions import ball

    from specframe.mesh.topology import non_manifold_vertices

    inside = ball(mesh, centre, radius, metric="geodesic")
    F = np.asarray(mesh.faces)
    drop = inside[F].all(axis=1)
    # A jagged ball can leave a vertex whose remaining faces form two fans (a bow-tie): remove the
    # faces around such vertices too, until the cut mesh is manifold (CGAL needs it; a loop through a
    # vertex twice is not a disc either).
    before = non_manifold_vertices(F, mesh.n_vertices)  # (the cow has some already: leave those alone)
    while True:
        bad = np.setdiff1d(non_manifold_vertices(F[~drop], mesh.n_vertices), before)
        if len(bad) == 0:
            break
        hit = np.zeros(mesh.n_vertices, dtype=bool)
        hit[bad] = True
        drop |= hit[F].any(axis=1)
    F2 = F[~drop]
    used = np.zeros(mesh.n_vertices, dtype=bool)
    used[F2.ravel()] = True
    kept = np.flatnonzero(used)
    remap = np.full(mesh.n_vertices, -1, dtype=np.int64)
    remap[kept] = np.arange(len(kept))
    cut = Mesh(np.asarray(mesh.vertices)[kept], remap[F2], source=f"{mesh.source} with a hole")
    return cut, kept, np.flatnonzero(~used), int(drop.sum())


def hole_filling(bench: Bench, meshes: Meshes, names, radii, bunny_sparse: bool, bunny_eig: int,
                 with_sparse: bool = False):
    from specframe.mesh.metrics import point_surface_distance
    from specframe_inpainting.holes import fill_holes
    from specframe_inpainting.inpaint import unit_cube_side

    methods = ("liepa+fair", "liepa+joint") + (("liepa+sparse", "liepa+sparse_smooth") if with_sparse else ()) + \
        ("liepa+thin_plate", "liepa flat", "cgal fair")
    rows, csv_rows, centres = [], [], []
    splits: dict = {}
    summary: dict = {m: [] for m in methods}
    for name, kind in names:
        orig = meshes[name]
        V0, F0 = np.asarray(orig.vertices), np.asarray(orig.faces)
        side, diag = unit_cube_side(V0), diagonal(V0)
        mesh, split = split_non_manifold(orig)
        if split and name not in splits:
            splits[name] = split
            log(f"{name}: {split} non-manifold (bow-tie) vertex split into one vertex per fan first")
        c = pick_centres(orig)
        centre = c[kind][0]
        centres.append(f"{name} {kind}: vertex {centre} ({c[kind][1]:.1f}°)")
        for rad in radii:
            cut, kept, removed, nf = cut_disk(mesh, centre, rad * diag)
            loops = cut.boundary_loops()
            tag = f"{name} {kind} r={100 * rad:.0f} %"
            log(f"  {tag}: removed {nf} faces and {len(removed)} vertices, {len(loops)} boundary loop(s) "
                f"({', '.join(str(len(l)) for l in loops)} edges)")
            res = {}
            liepa = fill_holes(cut, method="liepa")
            new = liepa.new_vertices
            ok_l = liepa.checks.get("ok", False) and not liepa.failed
            flat = np.asarray(liepa.mesh.vertices)[new]
            res["liepa flat"] = (flat, liepa.seconds, int(new.sum()), ok_l)
            if new.any():
                truth = None
                sparse_dec = float("nan")
                if with_sparse:
                    r = bench.mod.inpaint(liepa.mesh, ~new, method="sparse", mode="global", cache=bench.cache)
                    bench.calls += 1
                    res["liepa+sparse"] = (np.asarray(r.vertices)[new], liepa.seconds + r.report.seconds, int(new.sum()),
                                           ok_l)
                    est, _, extra = bench.sparse_smooth_from(liepa.mesh, ~new, truth, r)
                    res["liepa+sparse_smooth"] = (est[new], liepa.seconds + r.report.seconds + extra, int(new.sum()), ok_l)
                    sparse_dec = r.report.seconds_by_stage.get("decomposition", float("nan"))
                fa = bench.mod._fair(liepa, None)
                res["liepa+fair"] = (np.asarray(fa.mesh.vertices)[new], liepa.seconds + fa.estimate.seconds, int(new.sum()), ok_l)
                j = bench.mod.inpaint(liepa.mesh, ~new, method="joint", mode="local", cache=bench.cache)
                bench.calls += 1
                res["liepa+joint"] = (np.asarray(j.vertices)[new], liepa.seconds + j.report.seconds, int(new.sum()), ok_l)
                t = bench.mod.inpaint(liepa.mesh, ~new, method="thin_plate", cache=bench.cache)
                res["liepa+thin_plate"] = (np.asarray(t.vertices)[new], liepa.seconds + t.report.seconds, int(new.sum()), ok_l)
            else:
                sparse_dec = float("nan")
            cg = fill_holes(cut, method="cgal", fair=True)
            ok_c = cg.checks.get("ok", False) and not cg.failed
            res["cgal fair"] = (np.asarray(cg.mesh.vertices)[cg.new_vertices], cg.seconds,
                                int(cg.new_vertices.sum()), ok_c)
            bench.cache.clear()  # a new connectivity per hole: nothing to reuse
            rms = {}
            for m in methods:
                if m not in res:  # no vertex inserted: a hole of the table, without an error
                    rms[m] = float("nan")
                    summary[m].append(rms[m])
                    continue
                P, secs, count, ok = res[m]
                d = point_surface_distance(P, V0, F0) / side if len(P) else np.zeros(0)
                rms[m] = float(np.sqrt(np.mean(d * d))) if len(d) else float("nan")
                mx = float(d.max()) if len(d) else float("nan")
                summary[m].append(rms[m])
                csv_rows.append([name, kind, centre, rad, len(removed), m, count, f"{rms[m]:.6e}", f"{mx:.6e}",
                                 f"{secs:.3f}", ok])
            log(f"  {tag}: " + ", ".join(f"{m} {fmt_e(rms[m])} ({fmt_s(res[m][1]) if m in res else DASH} s)"
                                         for m in methods))
            fp, fm = mark_best(rms, True), mark_best(rms, False)
            base = [name, f"{kind} (v {centre})", f"{100 * rad:.0f} %", f"{len(removed):,}", str(len(loops)),
                    f"{res['liepa flat'][2]} / {res['cgal fair'][2]}"]
            timed = [m for m in ("liepa+fair", "liepa+joint", "liepa+sparse", "liepa+thin_plate", "cgal fair")
                     if m in methods]
            secs = [fmt_s(res[m][1]) if m in res else DASH for m in timed]
            checks = ("ok" if res["liepa flat"][3] else "FAILED") + " / " + ("ok" if res["cgal fair"][3] else "FAILED")
            extra_cols = [fmt_s(sparse_dec)] if with_sparse else []
            rows.append((base + [fp[m] for m in methods] + secs + extra_cols + [checks],
                         base + [fm[m] for m in methods] + secs + extra_cols + [checks]))
    write_csv(IMG / "holes.csv", ["mesh", "centre", "vertex", "radius_fraction_of_diagonal", "removed_vertices", "method",
                                  "new_vertices", "rms_distance", "max_distance", "seconds", "checks_ok"], csv_rows)
    header = ["mesh", "centre", "radius", "removed vertices", "loops", "new vertices (Liepa / CGAL)"] + list(methods) + \
        [f"s: {m}" for m in ("liepa+fair", "liepa+joint", "liepa+sparse", "liepa+thin_plate", "cgal fair") if m in methods] + \
        (["sparse: of which decomposition s"] if with_sparse else []) + ["checks (Liepa / CGAL)"]
    show("Hole filling (RMS distance of the inserted vertices to the original surface, unit cube; * = best)",
         header, [r[0] for r in rows])
    means = {m: float(np.nanmean(v)) if v else float("nan") for m, v in summary.items()}
    best_counts: dict = {}
    for holes_rms in zip(*[summary[m] for m in methods]):
        vals = dict(zip(methods, holes_rms))
        finite = {k: v for k, v in vals.items() if np.isfinite(v)}
        if finite:
            w = min(finite, key=finite.get)
            exact = [k for k, v in finite.items() if v < EXACT]
            if len(exact) > 1:
                w = "exact to round-off: " + " = ".join(exact)
            best_counts[w] = best_counts.get(w, 0) + 1
    note = ("Mean RMS distance over the cut holes: " + ", ".join(f"{m} {fmt_e(v)}" for m, v in means.items())
            + "; closest to the original surface per hole: "
            + "; ".join(f"{m} {c}" for m, c in sorted(best_counts.items(), key=lambda kv: -kv[1])) + ".")
    pair = np.array([summary["liepa+fair"], summary["cgal fair"]], dtype=np.float64)
    both = np.all(np.isfinite(pair), axis=0)  # holes where both inserted vertices (the means above differ in holes)
    fair_m, cgal_m = (float(pair[0, both].mean()), float(pair[1, both].mean())) if both.any() else (np.nan, np.nan)
    target = "met" if fair_m <= cgal_m else "missed"
    note += (f" Target \"the default fill (Liepa + fair) at or below CGAL's triangulate_refine_and_fair_hole in mean "
             f"RMS distance\", over the {int(both.sum())} holes where both insert vertices (the means above average "
             f"each method over its own holes: CGAL inserts none in some): {target} ({fmt_e(fair_m)} against "
             f"{fmt_e(cgal_m)}; per hole, fair is the closer in "
             f"{int(np.sum(pair[0, both] < pair[1, both] - EXACT))} and CGAL in "
             f"{int(np.sum(pair[1, both] < pair[0, both] - EXACT))}, the others tie to round-off).")
    log(note)

    # --- the real holes of the Stanford bunny ---
    bunny_md, bunny_lines = stanford_bunny(bench, bunny_sparse, bunny_eig)
    md = ["### Hole filling", "",
          "Disks cut out of closed meshes: the faces whose three vertices lie in the geodesic ball of radius 3, 6, "
          "10 % of the bounding-box diagonal around a vertex of a smooth area (the flat centre of the regions "
          "section: the least sharp vertex farthest from the sharp features) and, on fandisk, also around its "
          f"sharpest vertex ({'; '.join(centres)}) are removed, with the faces around any vertex the cut leaves "
          "non-manifold (bow-tie), and the vertices no longer referenced are dropped (the cut mesh keeps the other "
          "original vertices in their order). "
          + "".join(f"{k}.obj has {v} non-manifold (bow-tie) vertex: CGAL's halfedge structure refuses it, so it is "
                    "split into one vertex per fan before cutting (same surface; the split copy is appended). "
                    for k, v in splits.items())
          + "A hole with no inserted vertex (a small loop triangulated as it is) "
          "has no error (—). Filled by: **Liepa+fair** — what `specframe fill-holes` does by default "
          "(`fill_and_inpaint(method=\"fair\")`): Liepa's triangulation and refinement, then the cotangent "
          "bi-Laplacian fairing of the inserted vertices, the weights those of the refined patch, recomputed on the "
          "result 3 times; **Liepa+joint** — the same patches, then `inpaint(method=\"joint\", mode=\"local\")` "
          "of the inserted vertices (one patch per hole, its own MHB and cross-validation); **Liepa+sparse** (with `--with-sparse`) — `fill_holes(method="
          "\"liepa\")` (triangulation and refinement, no fairing) then `inpaint(method=\"sparse\")` of the inserted "
          "vertices with all original vertices known (what `specframe fill-holes --method sparse` does; the "
          "eigenbasis of the filled mesh is computed for each hole, included in its seconds); **Liepa+sparse_smooth**; "
          "**Liepa+thin_plate**; **Liepa flat** — the refined patch before any fairing (the initial guess); "
          "**CGAL fair** — `fill_holes(method=\"cgal\", fair=True)` (CGAL's triangulate, refine and fair: "
          "cotangent bi-Laplacian). Error: RMS over the inserted vertices of `point_surface_distance(new, V_orig, "
          "F_orig)` (the distance to the original, uncut surface), in the unit-cube frame; best in bold. Seconds: "
          "fill + inpaint.", "",
          md_table(header, [r[1] for r in rows]), "", f"* {note}", ""]
    md += bunny_md
    return "\n".join(md), [note] + bunny_lines


def stanford_bunny(bench: Bench, with_sparse: bool, n_eig: int):
    from specframe import Mesh
    from specframe_inpainting.holes import fill_holes
    from specframe_inpainting.inpaint import unit_cube_side

    loaded = Mesh.load(MESHES / "stanford-bunny.obj")
    # The file has vertices no face uses. Each is an isolated vertex of the graph: a zero eigenvalue of
    # the Laplacian whose eigenvector is its indicator, so an MHB dictionary would spend one atom per
    # isolated vertex (and the eigensolver a degenerate null space) on nothing. Drop them first.
    used = np.zeros(loaded.n_vertices, dtype=bool)
    used[np.asarray(loaded.faces).ravel()] = True
    remap = np.cumsum(used) - 1
    mesh = Mesh(np.asarray(loaded.vertices)[used], remap[np.asarray(loaded.faces)], source=loaded.source)
    dropped = int((~used).sum())
    log(f"stanford-bunny: {loaded.n_vertices:,} vertices as loaded, {dropped:,} of them unreferenced and dropped: "
        f"{mesh.n_vertices:,} vertices, {mesh.n_faces:,} faces, {len(mesh.boundary_loops())} boundary loops")
    side = unit_cube_side(np.asarray(mesh.vertices))
    liepa = fill_holes(mesh, method="liepa", max_edges=500)
    cg = fill_holes(mesh, method="cgal", max_edges=500, fair=True)
    new = liepa.new_vertices
    outs = {}
    tp = bench.mod.inpaint(liepa.mesh, ~new, method="thin_plate", cache=bench.cache)
    outs["Liepa+thin_plate"] = (liepa.seconds + tp.report.seconds, np.asarray(tp.vertices)[new])
    t0 = time.perf_counter()
    default = bench.mod.fill_and_inpaint(mesh, max_edges=500)  # what specframe fill-holes does
    fair_s = time.perf_counter() - t0
    outs["Liepa+fair"] = (fair_s, np.asarray(default.mesh.vertices)[default.fill.new_vertices])
    t0 = time.perf_counter()
    joint = bench.mod.fill_and_inpaint(mesh, method="joint", max_edges=500, cache=bench.cache)
    joint_s = time.perf_counter() - t0
    bench.calls += 2
    outs["Liepa+joint"] = (joint_s, np.asarray(joint.mesh.vertices)[joint.fill.new_vertices])
    joint_detail = (f"{joint.estimate.n_patches} patches, decomposition "
                    f"{joint.estimate.seconds_by_stage.get('decomposition', float('nan')):.1f} s, fits "
                    f"{joint.estimate.seconds_by_stage.get('solve', float('nan')):.1f} s; "
                    f"{len(joint.fill.filled)} holes filled, checks {'ok' if joint.fill.checks.get('ok') else 'FAILED'}")
    if with_sparse:
        k = n_eig or n_eigenvectors(liepa.mesh.n_vertices)
        log(f"  Liepa + sparse on {liepa.mesh.n_vertices:,} vertices ({k} eigenvectors) ...")
        sp_ = bench.mod.inpaint(liepa.mesh, ~new, method="sparse", mode="global", cache=bench.cache,
                                dictionary_params={"n_eigenvectors": k})
        bench.calls += 1
        st = sp_.report.seconds_by_stage
        outs["Liepa+sparse"] = (liepa.seconds + sp_.report.seconds, np.asarray(sp_.vertices)[new])
        sparse_detail = (f"decomposition {st.get('decomposition', float('nan')):.1f} s + l1 {st.get('solve', float('nan')):.1f} s, "
                         f"{sp_.report.n_atoms} atoms, {sp_.report.n_selected} used"
                         + ("" if not n_eig else
                            f"; a reduced dictionary: the default, {n_eigenvectors(liepa.mesh.n_vertices)} eigenvectors "
                            f"of the {liepa.mesh.n_vertices:,}-vertex mesh, is out of this benchmark's time budget (a "
                            "try on the file as loaded, isolated vertices kept, had not finished after 11 minutes); "
                            "`--bunny-eigenvectors 0` runs it"))
    else:
        sparse_detail = "not run (`--bunny-sparse` runs it)"
    bench.cache.clear()
    header = ["method", "holes filled", "hole sizes (boundary edges)", "left open", "failed", "new vertices",
              "new faces", "checks", "seconds"]
    rows = []
    for label, fr, extra in (("Liepa (fill only)", liepa, None), ("CGAL fair", cg, None)):
        per = fr.to_dict()
        sizes = ", ".join(str(h["n_edges"]) + f" ({h['new_vertices']} new v)" for h in per["filled"])
        c = fr.checks
        checks = ("ok" if c.get("ok") else "FAILED") + (f" (boundary edges left {c.get('boundary_edges_left', 0)}, "
                                                         f"non-manifold {c.get('non_manifold_edges', 0)}, "
                                                         f"self-intersections {c.get('self_intersections', 0)})")
        rows.append([label, str(len(fr.filled)), sizes, ", ".join(str(h.n_edges) for h in fr.left_open) or "none",
                     "; ".join(f"{h.n_edges} edges: {why}" for h, why in fr.failed) or "none",
                     f"{int(fr.new_vertices.sum()):,}", f"{int(fr.new_faces.sum()):,}", checks, fmt_s(fr.seconds)])
    show("stanford-bunny.obj: the real holes (max_edges=500)", header, rows)
    lines = [f"Liepa+thin_plate: {outs['Liepa+thin_plate'][0]:.2f} s in all (fill + inpaint)."]
    dj = np.linalg.norm(outs["Liepa+joint"][1] - outs["Liepa+thin_plate"][1], axis=1) / side
    df = np.linalg.norm(outs["Liepa+fair"][1] - outs["Liepa+thin_plate"][1], axis=1) / side
    lines.append(f"Liepa+fair (the default `fill_and_inpaint(mesh, max_edges=500)`, as `specframe fill-holes`): "
                 f"{outs['Liepa+fair'][0]:.1f} s in all (fill + fairing, {len(default.fill.filled)} holes filled, checks "
                 f"{'ok' if default.fill.checks.get('ok') else 'FAILED'}); target ≤ 60 s: "
                 f"{'met' if outs['Liepa+fair'][0] <= 60 else 'missed'}; its inserted vertices differ from "
                 f"Liepa+thin_plate's by {np.sqrt(np.mean(df * df)):.2e} RMS (unit cube).")
    lines.append(f"Liepa+joint (`--method joint`, local patches on the 35k-vertex mesh): {outs['Liepa+joint'][0]:.1f} s "
                 f"in all ({joint_detail}); ≤ 60 s: {'met' if outs['Liepa+joint'][0] <= 60 else 'missed'}; its inserted "
                 f"vertices differ from Liepa+thin_plate's by {np.sqrt(np.mean(dj * dj)):.2e} RMS (unit cube).")
    if "Liepa+sparse" in outs:
        d = np.linalg.norm(outs["Liepa+sparse"][1] - outs["Liepa+thin_plate"][1], axis=1) / side
        lines.append(f"Liepa+sparse: {outs['Liepa+sparse'][0]:.1f} s in all ({sparse_detail}); its inserted vertices "
                     f"differ from Liepa+thin_plate's by {np.sqrt(np.mean(d * d)):.2e} RMS (max {d.max():.2e}, unit "
                     "cube; no ground truth for real holes).")
    else:
        lines.append(f"Liepa+sparse: {sparse_detail}.")
    for line in lines:
        log(line)
    md = [f"The real holes of `stanford-bunny.obj` ({loaded.n_vertices:,} vertices as loaded by `Mesh.load`, of which "
          f"{dropped:,} are used by no face and are dropped first — otherwise each isolated vertex is a zero "
          "eigenvalue of the graph Laplacian and takes one atom of the MHB dictionary; "
          f"{mesh.n_vertices:,} vertices, {mesh.n_faces:,} faces, {len(mesh.boundary_loops())} boundary loops), "
          "`max_edges=500`:", "",
          md_table(header, rows), ""] + [f"* {line}" for line in lines] + [""]
    return md, lines


# --------------------------------------------------------------------------------------------
# main
# --------------------------------------------------------------------------------------------


def _version(name: str) -> str:
    try:
        from importlib.metadata import version

        return version(name)
    except Exception:  # pragma: no cover
        return "?"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--markdown", metavar="PATH", help=f"write the section {SECTION!r} into PATH")
    ap.add_argument("--quick", action="store_true",
                    help="cow and fandisk, seed 0, fewer ratios, radii and holes (a smoke run)")
    ap.add_argument("--threads", type=int, default=1,
                    help="BLAS threads (default 1: on the shared, oversubscribed 2-core machine two OpenBLAS threads "
                         "made the eigenbasis and the l1 fits 4-6x slower)")
    ap.add_argument("--bunny-eigenvectors", type=int, default=BUNNY_EIGENVECTORS, metavar="K",
                    help=f"MHB size for Liepa + sparse on the Stanford bunny (default {BUNNY_EIGENVECTORS}; 0: the "
                         "inpaint default, 30 %% of n capped at 2000 — far too slow for the time budget here)")
    ap.add_argument("--with-sparse", action="store_true",
                    help="also run sparse and sparse_smooth in the regions and hole tables (Table 4.1 always has "
                         "them; several minutes more)")
    ap.add_argument("--bunny-sparse", action="store_true",
                    help="also fill the Stanford bunny's holes with Liepa + sparse (about 45 s more)")
    ap.add_argument("--out", type=Path, metavar="DIR",
                    help=f"folder of the figures and CSVs (default docs/img/inpainting; with --quick and no "
                         f"--markdown: {QUICK_IMG})")
    args = ap.parse_args(argv)
    global IMG
    IMG = args.out if args.out else (QUICK_IMG if args.quick and not args.markdown else IMG)
    from threadpoolctl import threadpool_info, threadpool_limits

    _limiter = threadpool_limits(limits=args.threads)  # noqa: F841  (kept for the whole run)
    blas = ", ".join(f"{i['internal_api']} {i['num_threads']} thread(s)" for i in threadpool_info()
                     if i.get("user_api") == "blas") or "?"
    command = "python benchmarks/inpainting.py" + "".join(
        f" {shlex.quote(a)}" for a in (argv if argv is not None else sys.argv[1:]))
    started = datetime.now(timezone.utc)
    t0 = time.perf_counter()
    if args.quick:
        cfg = dict(table=("cow", "fandisk"), seeds=(0,), ratios=RATIOS, curve=CURVE_MESHES, curve_ratios=(0.1, 0.2, 0.5),
                   regions=("fandisk",), radii=(0.03, 0.10), holes=(("cow", "flat"), ("fandisk", "sharp")),
                   hole_radii=(0.06,), bunny_sparse=False,
                   check="cow")
    else:
        cfg = dict(table=TABLE_MESHES, seeds=SEEDS, ratios=RATIOS, curve=CURVE_MESHES, curve_ratios=CURVE_RATIOS,
                   regions=REGION_MESHES, radii=RADII, holes=HOLE_MESHES, hole_radii=RADII, bunny_sparse=args.bunny_sparse,
                   check="bunny-small")
    IMG.mkdir(parents=True, exist_ok=True)
    bench = Bench()
    meshes = Meshes()
    stamps = {}

    log("\n== 1. Table 4.1 ==")
    results, info, md1, notes1 = table_41(bench, meshes, cfg["table"], cfg["ratios"], cfg["seeds"], cfg["check"])
    log("\n== 1b. lasso solvers ==")
    md1b, notes1b = solver_timing(bench, meshes)
    md1 = md1 + "\n" + md1b
    notes1 = notes1 + notes1b
    stamps["Table 4.1"] = time.perf_counter() - t0
    log(f"[{stamps['Table 4.1'] / 60:.1f} min]")
    log("\n== 2. RMSE against the missing ratio ==")
    md2 = curves(bench, meshes, cfg["curve"], cfg["curve_ratios"], results)
    stamps["curves"] = time.perf_counter() - t0
    log(f"[{stamps['curves'] / 60:.1f} min]")
    log("\n== 3. Damaged regions ==")
    md3, notes3 = regions(bench, meshes, cfg["regions"], cfg["radii"],
                          REGION_METHODS_SPARSE if args.with_sparse else REGION_METHODS)
    stamps["regions"] = time.perf_counter() - t0
    log(f"[{stamps['regions'] / 60:.1f} min]")
    bench.cache.clear()
    log("\n== 4. Hole filling ==")
    md4, notes4 = hole_filling(bench, meshes, cfg["holes"], cfg["hole_radii"], cfg["bunny_sparse"],
                               args.bunny_eigenvectors, with_sparse=args.with_sparse)
    stamps["holes"] = time.perf_counter() - t0
    minutes = stamps["holes"] / 60

    import scipy
    import trimesh

    import specframe

    head = (
        f"`{command}` — {started:%Y-%m-%d %H:%M} UTC; {cpu_model()}, {os.cpu_count()} cores (shared with other "
        f"jobs: timings are noisy); Python {platform.python_version()}, numpy {np.__version__}, scipy "
        f"{scipy.__version__}, specframe {specframe.__version__}, trimesh {trimesh.__version__}, "
        f"fast-simplification {_version('fast-simplification')}, cgal {_version('cgal')}; BLAS: {blas}. "
        f"{bench.calls} inpaint "
        f"calls, {minutes:.1f} min in all (Table 4.1 {stamps['Table 4.1'] / 60:.1f}, curves "
        f"{(stamps['curves'] - stamps['Table 4.1']) / 60:.1f}, regions {(stamps['regions'] - stamps['curves']) / 60:.1f}, "
        f"holes {(stamps['holes'] - stamps['regions']) / 60:.1f} min)"
        + (" (`--quick`: cow and fandisk, seed 0, fewer ratios and radii, two cut disks, no sparse fill of the "
           "Stanford bunny)" if args.quick else "")
        + ".\n\n"
        "RMSE: the truth scaled into the unit cube (longest bounding-box side 1), `sqrt(mean over the unknown "
        "vertices of ‖x − x̂‖²)` — the per-vertex Euclidean error (`report.rmse`); `rmse_per_coordinate` is it / √3. "
        "The eigenbasis of each connectivity is computed once per run (first call; an in-memory cache serves the "
        "other seeds, ratios and regions; no disk cache). `sparse_smooth` reuses the `sparse` code (same "
        "deterministic l1 fit) plus the thin-plate interpolation of its residual; this is checked against a direct "
        "call below. CSVs of every number: "
        + (f"[{IMG_REL}/]({IMG_REL}/)." if IMG == ROOT / "docs" / "img" / "inpainting" else
           f"`{IMG}` (this run's figures and CSVs are there, not in {IMG_REL}/).")
    )
    summary = ["### Summary", ""] + [f"* {line}" for line in notes1 + notes3 + notes4] + [""]
    text = "\n\n".join(s.strip("\n") for s in [SECTION, head, md1, md2, md3, md4, "\n".join(summary)] if s).rstrip() + "\n"
    publish_section(args.markdown, SECTION, text, log=lambda m: print(m, flush=True))
    log(f"done in {minutes:.1f} min")
    return 0


if __name__ == "__main__":
    sys.exit(main())
