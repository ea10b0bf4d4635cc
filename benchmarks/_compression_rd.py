"""The rate–distortion parts of ``benchmarks/compression.py``: the default codec against Google Draco and
Karni–Gotsman by the real size of the files, the study shapes at equal bits, the timing targets.

What is run (all errors on the unit-area mesh; bpv = 8 · file bytes / vertices):

* **specframe**: the default codec (``compress``'s defaults: ``sormp`` + ``sgw_mhb`` with 6 scales,
  per-patch rate–distortion choice, residual layer, traversal order), one analysis per mesh
  (:func:`specframe_compression.encode.analyse`, ``--jobs``) and one file per total-bpv target;
* **KG**: Karni–Gotsman (``KARNI_GOTSMAN``) as published (``rate_distortion=False``: the first Γn
  eigenvectors of each patch, nothing else) through the same file format, at Γ × bits;
* **Draco** (``benchmarks/_draco.py``): DracoPy, edgebreaker, level 7, quantization bits 6..16.
"""

from __future__ import annotations

import csv
import time

import numpy as np

from specframe_compression import KARNI_GOTSMAN, Frame, Pipeline, compress, decompress
from specframe_compression.encode import analyse
from specframe_compression.pipeline import DEFAULT_PIPELINE

from _common import md_table, plain_table  # noqa: E402  (benchmarks run as scripts)

DASH = "—"
BPV_TARGETS = (1.5, 2, 3, 4, 5, 6, 7, 8, 10, 12, 15, 20, 25, 30)
FAST_BPV_TARGETS = (2, 3, 4, 5, 6, 8, 10, 14, 20, 30)
KG_RATIOS, KG_BITS = (0.02, 0.05, 0.1, 0.2, 0.4), (8, 10, 12)
FAST_KG = ((0.05, 0.2), (8, 12))
DRACO_BITS = tuple(range(6, 17))
TOTAL_BUDGETS = (4, 6, 8, 12, 16, 20, 30)
STUDY_SHAPES = {"bumpy_sphere": "gen:bumpy_sphere:subdivisions=5",
                "torus": "gen:torus:major_sections=96,minor_sections=48", "cad_part": "gen:cad_part:subdivisions=4"}
STUDY_RATIOS = (0.1, 0.2, 0.3)
#: The study's sparse pipelines (examples/compression.toml) and the default.
STUDY_PIPELINES = {"S-MP/MHB": Pipeline("mhb", "smp"), "S-OMP/SGW": Pipeline("sgw", "somp"),
                   "S-OMP/SGW+MHB": Pipeline("sgw_mhb", "somp"), "default (S-ORMP/SGW+MHB 6)": DEFAULT_PIPELINE}
TIME_TARGETS = {"cow": 1.0, "horse": 30.0}


def show(title: str, header, rows) -> None:
    print(f"\n{title}\n{plain_table(header, rows)}\n", flush=True)


def pareto(points: list[dict], key: str) -> list[dict]:
    """The non-dominated points (lower error at lower rate ``key``), sorted by rate."""
    front, best = [], np.inf
    for p in sorted(points, key=lambda p: (p[key], p["error"])):
        if p["error"] < best:
            front.append(p)
            best = p["error"]
    return front


def best_under(points: list[dict], key: str, budget: float):
    ok = [p for p in points if p[key] <= budget]
    return min(ok, key=lambda p: p["error"]) if ok else None


def _point(report, what: str) -> dict:
    return {"error": report.geometric_error, "combined": report.combined_error, "total": report.bpv,
            "geom": report.geometry_bpv, "conn": report.connectivity_bpv, "what": what,
            "modes": dict(report.modes), "parts": dict(report.section_bpv)}


def specframe_points(mesh, targets, jobs: int, log) -> tuple[list[dict], float]:
    """The default codec at every total-bpv target (one analysis); and the analysis' seconds."""
    analysis = analyse(mesh, jobs=jobs)
    points = []
    for bpv in targets:
        rep = analysis.encode(bpv=bpv, hausdorff=False).report
        if points and abs(rep.bpv - points[-1]["total"]) < 1e-9:
            continue  # the target could not be met any better than the previous one
        points.append(_point(rep, f"bpv={bpv:g}"))
        log(f"  specframe bpv={bpv:<4g} → {rep.bpv:6.2f} bpv ({rep.connectivity_bpv:.2f} connectivity), geometric "
            f"{rep.geometric_error:.3e}, modes {rep.modes}, bases {rep.bases}")
    return points, analysis.seconds


def kg_points(mesh, ratios, bits_list, jobs: int, log) -> list[dict]:
    out = []
    for ratio in ratios:
        for bits in bits_list:
            rep = compress(mesh, ratio, pipeline=KARNI_GOTSMAN, bits=bits, rate_distortion=False, jobs=jobs,
                           hausdorff=False).report
            out.append(_point(rep, f"KG Γ={ratio:g} {bits}b"))
            log(f"  KG Γ={ratio:g} {bits}b → {rep.bpv:6.2f} bpv, geometric {rep.geometric_error:.3e}")
    return out


def draco_points(mesh) -> list[dict]:
    from _draco import draco_roundtrip

    unit = Frame.of(mesh).forward(mesh.vertices)
    out = []
    for bits in DRACO_BITS:
        d = draco_roundtrip(unit, np.asarray(mesh.faces), bits)
        err = float(np.linalg.norm(d["decoded"] - unit, axis=1).mean())
        out.append({"error": err, "geom": d["bpv_geometry"], "total": d["bpv_total"], "what": f"Draco {bits}b",
                    "conn": d["bpv_total"] - d["bpv_geometry"]})
    return out


def plot(name: str, n: int, series: dict, path, max_bpv: float = 32.0) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4), sharey=True)
    styles = {"specframe": ("C0", "o"), "KG": ("C2", "^"), "Draco": ("C3", "s")}
    for ax, key, xlabel in ((axes[0], "total", "total bits per vertex (file)"),
                            (axes[1], "geom", "geometry bits per vertex (file − connectivity)")):
        for label, pts in series.items():
            color, marker = styles[label]
            shown = [p for p in pts if p[key] <= max_bpv]
            ax.scatter([p[key] for p in shown], [p["error"] for p in shown], s=12, color=color, alpha=0.4)
            front = [p for p in pareto(pts, key) if p[key] <= max_bpv]
            if front:
                ax.plot([p[key] for p in front], [p["error"] for p in front], color=color, marker=marker, ms=4,
                        label=f"{label} (Pareto front)")
        ax.set_xlim(0, max_bpv)
        ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("geometric error (mean ‖v − v′‖, unit area)")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{name} (n = {n:,}): specframe (default) vs Karni–Gotsman (same file format) vs Draco")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _dominated(ours: list[dict], draco: list[dict], cap: float) -> list[tuple[dict, dict]]:
    """Our points at ≤ ``cap`` total bpv that some Draco point beats on both size and error."""
    out = []
    for p in ours:
        if p["total"] > cap:
            continue
        beaters = [d for d in draco if d["total"] <= p["total"] and d["error"] < p["error"]]
        if beaters:
            out.append((p, min(beaters, key=lambda d: d["error"])))
    return out


def _at_equal_bpv(ours: list[dict], draco: list[dict], cap: float) -> list[str]:
    """For our points at ≤ ``cap`` total bpv: Draco's best error at no more bits (vacuous when none)."""
    out = []
    for p in ours:
        if p["total"] > cap:
            continue
        d = best_under(draco, "total", p["total"])
        if d is None:
            out.append(f"{p['total']:.2f} bpv {p['error']:.2e} vs Draco none at ≤ {p['total']:.2f} (vacuous)")
        else:
            out.append(f"{p['total']:.2f} bpv {p['error']:.2e} vs Draco {d['error']:.2e} ({d['what']}, "
                       f"{d['total']:.2f}): {'lower' if p['error'] < d['error'] else 'HIGHER'}")
    return out


def versus_draco(meshes: dict, img, img_rel: str, jobs: int, fast: bool, log) -> tuple[str, list[str]]:
    targets = FAST_BPV_TARGETS if fast else BPV_TARGETS
    kg_r, kg_b = FAST_KG if fast else (KG_RATIOS, KG_BITS)
    md = ["### Rate–distortion by file size: specframe vs Karni–Gotsman vs Draco", "",
          "Geometric error (mean ‖v − v′‖, unit-area mesh) against the real bits per vertex of each file, total "
          "(left) and geometry only (right: the file minus its connectivity section; Draco's file minus a "
          "connectivity-only Draco file, `benchmarks/_draco.py`). **specframe**: the default codec (`sormp` + "
          "`sgw_mhb` with 6 scales, per-patch rate–distortion choice, residual layer, traversal order, smoothing "
          f"auto), one analysis per mesh and one file per `--bpv` target in {{{', '.join(map(str, targets))}}} "
          "and at each KG file's size; "
          "**KG**: Karni–Gotsman as published (`rate_distortion=False`) through the same file format at Γ × bits = "
          f"{{{', '.join(f'{r:g}' for r in kg_r)}}} × {{{', '.join(map(str, kg_b))}}}; **Draco**: DracoPy, "
          f"edgebreaker, level 7, quantization bits {DRACO_BITS[0]}..{DRACO_BITS[-1]}. Lines: Pareto fronts; "
          "CSVs beside the figures.", ""]
    verdicts, rows, seconds = [], [], {}
    dominated_all, equal_lines = {}, {}
    header = ["mesh"] + [f"{c} ≤ {b:g}" for b in TOTAL_BUDGETS for c in ("specframe", "KG", "Draco")]
    for name, mesh in meshes.items():
        log(f"{name} ({mesh.n_vertices:,} vertices)")
        kg = kg_points(mesh, kg_r, kg_b, jobs, log)
        # the grid of targets plus each KG file's own size: "never worse than KG at its own rate" is asked of
        # the codec directly (one analysis serves every target)
        ours, seconds[name] = specframe_points(mesh, sorted({*targets, *(round(p["total"], 4) for p in kg)}),
                                               jobs, log)
        draco = draco_points(mesh)
        log("  Draco " + ", ".join(f"{p['what'][6:]} {p['total']:.2f} bpv {p['error']:.2e}" for p in draco))
        png = img / f"rd-{name}.png"
        plot(name, mesh.n_vertices, {"specframe": ours, "KG": kg, "Draco": draco}, png)
        with (img / f"rd-{name}.csv").open("w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(["codec", "configuration", "total_bpv", "geometry_bpv", "connectivity_bpv", "geometric",
                        "combined"])
            for codec, pts in (("specframe", ours), ("kg", kg), ("draco", draco)):
                for p in pts:
                    w.writerow([codec, p["what"], f"{p['total']:.4f}", f"{p['geom']:.4f}", f"{p['conn']:.4f}",
                                f"{p['error']:.6e}", f"{p.get('combined', float('nan')):.6e}"])
        log(f"  wrote {png.name} and rd-{name}.csv")
        row = [name]
        for b in TOTAL_BUDGETS:
            for pts in (ours, kg, draco):
                p = best_under(pts, "total", b)
                row.append(DASH if p is None else f"{p['error']:.2e} ({p['total']:.1f})")
        rows.append(row)
        dominated_all[name] = _dominated(ours, draco, 8.0)
        equal_lines[name] = _at_equal_bpv(ours, draco, 6.0)
        worse_kg = [p for p in kg if (q := best_under(ours, "total", p["total"])) is None or q["error"] > p["error"]]
        conn = ours[-1]["conn"]
        draco_conn = np.median([d["conn"] for d in draco])
        verdicts.append(
            f"{name}: connectivity {conn:.2f} bpv (Draco {draco_conn:.2f}); specframe points at ≤ 8 total bpv "
            f"Pareto-dominated by Draco: {len(dominated_all[name])} of {sum(p['total'] <= 8 for p in ours)}"
            + (" (" + "; ".join(f"{p['total']:.2f} bpv {p['error']:.2e} by {d['what']} {d['total']:.2f} bpv "
                                f"{d['error']:.2e}" for p, d in dominated_all[name]) + ")"
               if dominated_all[name] else "")
            + "; at equal total bpv ≤ 6: " + ("; ".join(equal_lines[name]) or "no specframe point ≤ 6 bpv")
            + f"; KG files with no specframe file at most as large and as accurate (specframe asked for each KG "
              f"file's size): {len(worse_kg)} of {len(kg)}"
            + (" (" + "; ".join(f"{p['what']} {p['total']:.2f} bpv {p['error']:.2e}" for p in worse_kg) + ")"
               if worse_kg else "") + ".")
        md += [f"![rate–distortion, {name}]({img_rel}/rd-{name}.png) ([CSV]({img_rel}/rd-{name}.csv))", ""]
    show("Best geometric error at or below a total-bpv budget (its bpv)", header, rows)
    ok1 = all(not d for d in dominated_all.values())
    ok2 = all(lines and all("HIGHER" not in line for line in lines) for lines in equal_lines.values())
    summary = [f"No specframe point at ≤ 8 total bpv Pareto-dominated by Draco on any mesh: "
               f"{'met' if ok1 else 'missed'} ({', '.join(f'{k}: {len(v)}' for k, v in dominated_all.items())}).",
               f"Lower error than Draco at equal total bpv ≤ 6 on every mesh: {'met' if ok2 else 'missed'} "
               "(a comparison is vacuous where Draco has no file that small; see the lines above)."]
    for line in verdicts + summary:
        log(line)
    md += ["Best geometric error at or below a **total** bpv budget (no interpolation: the best point with bpv ≤ "
           "budget, its bpv in parentheses; — if none):", "", md_table(header, rows), ""]
    md += [f"* {v}" for v in verdicts] + [f"* **{s}**" for s in summary] + [""]
    return "\n".join(md), summary


def study_shapes(jobs: int, fast: bool, log) -> tuple[str, list[str]]:
    """examples/compression.toml's shapes: each sparse pipeline at KG's own file size (smoothing off, as the study)."""
    from specframe.plugin.hooks import load_mesh

    pipelines = {k: v for k, v in STUDY_PIPELINES.items() if not fast or k in ("S-OMP/SGW+MHB",
                                                                                "default (S-ORMP/SGW+MHB 6)")}
    header = ["shape", "n", "Γ (KG)", "KG bpv", "KG error"] + [f"{k} error" for k in pipelines]
    rows, misses = [], []
    for label, spec in STUDY_SHAPES.items():
        mesh = load_mesh(spec, False)
        kg = [compress(mesh, r, pipeline=KARNI_GOTSMAN, rate_distortion=False, smoothing=0.0, jobs=jobs,
                       hausdorff=False).report for r in STUDY_RATIOS]
        ours = {k: analyse(mesh, pipeline=p, smoothing=0.0, jobs=jobs) for k, p in pipelines.items()}
        for r, k in zip(STUDY_RATIOS, kg):
            row = [label, f"{mesh.n_vertices:,}", f"{r:g}", f"{k.bpv:.2f}", f"{k.geometric_error:.3e}"]
            for name, analysis in ours.items():
                rep = analysis.encode(bpv=k.bpv, hausdorff=False).report
                better = rep.geometric_error <= k.geometric_error and rep.bpv <= k.bpv
                row.append(f"{rep.geometric_error:.3e} ({rep.bpv:.2f} bpv){'' if better else ' ✗'}")
                if not better:
                    misses.append(f"{label} Γ={r:g} {name}")
            rows.append(row)
            log(" | ".join(row))
    show("Study shapes: each sparse pipeline's file at KG's size (geometric error)", header, rows)
    verdict = ("The sparse pipelines at or below KG at equal total bpv on every shape of examples/compression.toml: "
               + ("met." if not misses else f"missed in {len(misses)} cases ({', '.join(misses)})."))
    log(verdict)
    md = ["### The study shapes at equal file size", "",
          "The shapes of `examples/compression.toml` (smoothing off, as in the study). For each Γ of the study, KG as "
          "published writes a file; each sparse pipeline (rate–distortion choice on) is then asked for a file of the "
          "same total bpv (`--bpv`), and its geometric error is compared. ✗ marks a file worse than KG's.", "",
          md_table(header, rows), "", f"* **{verdict}**", ""]
    return "\n".join(md), [verdict]


def timing(meshes: dict, jobs: int, log) -> tuple[str, list[str]]:
    """The speed targets: the default codec at Γ = 20 % with ``--jobs``; decoding; where the time goes."""
    import subprocess

    load = subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout.strip()
    header = ["mesh", "n", "encode s (report.seconds)", "decode s", "encode / decode", "target", "status",
              "where the encoder's time goes (process seconds summed over patches)"]
    rows, notes = [], []
    for name in [m for m in TIME_TARGETS if m in meshes]:
        mesh = meshes[name]
        repeats = 3 if mesh.n_vertices < 10_000 else 2  # the best of the repeats: the least noisy on a shared machine
        results = [compress(mesh, 0.2, jobs=jobs, hausdorff=False) for _ in range(repeats)]
        result = min(results, key=lambda r: r.report.seconds)
        enc = result.report.seconds
        decs = []
        for _ in range(repeats):
            t = time.perf_counter()
            decompress(result.to_bytes(), jobs=jobs)
            decs.append(time.perf_counter() - t)
        dec = min(decs)
        target = TIME_TARGETS[name]
        status = "met" if enc <= target else f"missed ({enc / target:.2f}× the target)"
        ratio_ok = enc / dec >= 3
        stages = result.report.seconds_by_stage
        where = ", ".join(f"{k} {v:.2f}" for k, v in stages.items() if v >= 0.01)
        rows.append([name, f"{mesh.n_vertices:,}", f"{enc:.2f}" + (f" (best of {repeats})" if repeats > 1 else ""),
                     f"{dec:.2f}", f"{enc / dec:.1f}×", f"≤ {target:g} s, decode ≥ 3× faster",
                     status + ("" if ratio_ok else "; decode ratio missed"), where])
        notes.append(f"{name} at Γ = 20 %, --jobs {jobs}: encode {enc:.2f} s (target ≤ {target:g} s: {status}), "
                     f"decode {dec:.2f} s ({enc / dec:.1f}× faster; target ≥ 3×: {'met' if ratio_ok else 'missed'}).")
        log(notes[-1] + f" [{load}]")
    show(f"Timing (--jobs {jobs})", header, rows)
    md = ["### Speed", "",
          f"The default codec at Γ = 20 % (`compress(mesh, 0.2, jobs={jobs})`; report.seconds: connectivity, "
          "partition, analysis, decision, file writing; metrics excluded) and `decompress(..., jobs=N)`; "
          f"`uptime` at the time: `{load}`.", "", md_table(header, rows), ""]
    md += [f"* {n}" for n in notes] + [""]
    return "\n".join(md), notes
