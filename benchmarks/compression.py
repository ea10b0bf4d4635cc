"""Benchmark: mesh compression (chapter 3) — Table 3.1, rate–distortion by file size against Draco and
Karni–Gotsman, the study shapes at equal bits, and the speed targets.

    python benchmarks/compression.py [--meshes cow fandisk homer rocker-arm horse] [--jobs 2]
                                     [--markdown docs/benchmarks.md] [--fast | --quick]

1. **Table 3.1 of the method** at Γ = 20 % and 40 % (``patch_size=1000``, ``bits=16`` so that
   quantization does not blur the comparison of approximation quality; every code as published,
   ``rate_distortion=False``): Karni–Gotsman patch-wise (:data:`~specframe_compression.pipeline.KARNI_GOTSMAN`),
   Karni–Gotsman on the whole mesh (one patch; only for n ≤ 7,000), and four variants of the method —
   (a) S-OMP + SGW+MHB as published (no smoothing), (b) the same with the decoder-side smoothing filter,
   (c) S-ORMP instead of S-OMP, (d) (c) with 6 SGW scales and ``lower=1.0``. Combined error (eq. 3.4.4),
   error reduction ``1 − e/e_KG``, ``report.seconds`` (one process).
2. **Rate–distortion by file size** (``_compression_rd.py``): the default codec at total-bpv targets
   1.5–30 against KG (same file format) and Draco (bits 6..16) on every mesh; Pareto fronts as
   ``docs/img/compression/rd-<mesh>.png`` (+ CSV); the Draco targets (no specframe point at ≤ 8 bpv
   Pareto-dominated, lower error at equal bpv ≤ 6).
3. **The study shapes** of ``examples/compression.toml``: each sparse pipeline asked for KG's file size.
4. **Speed**: the default codec at Γ = 20 % with ``--jobs`` on cow and horse, encode and decode.

``--fast`` (the run of about 15 minutes recorded in docs/benchmarks.md): Table 3.1 at Γ = 20 % on cow and
fandisk only, fewer bpv targets and KG points, two study pipelines. ``--quick``: a smoke run (cow and
fandisk, Table 3.1 at 20 %, the fast targets). Prints plain-text tables and the Markdown section
"## Compression"; with ``--markdown PATH`` writes that section into PATH (replacing an earlier copy).
"""

from __future__ import annotations

import argparse
import os
import platform
import shlex
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from specframe_compression import KARNI_GOTSMAN, Pipeline, compress

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import MESHES, ROOT, cpu_model, md_table, plain_table, publish_section  # noqa: E402  (benchmarks run as scripts)
import _compression_rd as rd  # noqa: E402

SECTION = "## Compression"
IMG = ROOT / "docs" / "img" / "compression"
IMG_REL = "img/compression"
ALL_MESHES = ["cow", "fandisk", "homer", "rocker-arm", "horse"]
PATCH_SIZE = 1000
TABLE_BITS = 16
WHOLE_MAX = 7000            # whole-mesh KG only up to this many vertices
TABLE_RATIOS = (0.2, 0.4)
REDUCTION_TARGET = 0.12


# --------------------------------------------------------------------------------------------
# running compress, with a cache of identical configurations
# --------------------------------------------------------------------------------------------

#: The variants of Table 3.1: key -> (label, pipeline, smoothing)
VARIANTS = {
    "a": ("somp+sgw_mhb", Pipeline("sgw_mhb", "somp"), 0.0),
    "b": ("somp+sgw_mhb + filter", Pipeline("sgw_mhb", "somp"), "auto"),
    "c": ("sormp+sgw_mhb + filter", Pipeline("sgw_mhb", "sormp"), "auto"),
    "d": ("sormp+sgw_mhb 6 scales, lower 1 + filter",
          Pipeline("sgw_mhb", "sormp", {"n_scales": 6, "lower": 1.0}), "auto"),
}
def _pipeline_key(p) -> tuple:
    return (p.dictionary, p.solver, tuple(sorted(p.dictionary_params.items())),
            tuple(sorted(p.solver_params.items())))


class Runner:
    """Runs ``compress`` with progress lines; identical configurations are run once (errors do not
    depend on the number of processes), unless ``fresh`` (timings)."""

    def __init__(self, meshes: dict):
        self.meshes = meshes
        self.cache: dict = {}
        self.count = 0
        self.started = time.perf_counter()

    def run(self, name: str, ratio: float, pipeline, smoothing, *, bits: int, patch_size: int = PATCH_SIZE,
            jobs: int = 1, fresh: bool = False, tag: str = "") -> dict:
        key = (name, _pipeline_key(pipeline), float(ratio), int(bits), str(smoothing), int(patch_size))
        if not fresh and key in self.cache:
            return self.cache[key]
        mesh = self.meshes[name]
        result = compress(mesh, ratio, pipeline=pipeline, patch_size=patch_size, bits=bits, smoothing=smoothing,
                          rate_distortion=False, jobs=jobs, progress=False, hausdorff=False)
        rep = result.report
        row = {f: getattr(rep, f) for f in (
            "combined_error", "geometric_error", "differential_error", "rms_error", "file_bytes", "geometry_bpv",
            "connectivity_bpv", "bpv", "seconds", "accounted_ratio", "n_patches", "raw_patches", "smoothing",
            "n_vertices")}
        row["jobs"] = jobs
        self.count += 1
        elapsed = time.perf_counter() - self.started
        raw = f", {rep.raw_patches} raw patches" if rep.raw_patches else ""
        print(f"[{self.count:3d} | {elapsed / 60:5.1f} min] {name:<10} Γ={ratio:<4g} {pipeline.label:<13}"
              f"{' ' + str(dict(pipeline.dictionary_params)) if pipeline.dictionary_params else ''} "
              f"smoothing={smoothing!s:<4} (α={rep.smoothing:g}) bits={bits} patch={patch_size} jobs={jobs}{tag}: "
              f"combined {rep.combined_error:.4e}, geometric {rep.geometric_error:.3e}, {rep.bpv:.2f} bpv "
              f"({rep.geometry_bpv:.2f} geometry), {rep.n_patches} patches{raw}, {rep.seconds:.2f} s", flush=True)
        if not fresh:
            self.cache[key] = row
        return row


# --------------------------------------------------------------------------------------------
# formatting
# --------------------------------------------------------------------------------------------

DASH = "—"


def fmt_e(x) -> str:
    return DASH if x is None or not np.isfinite(x) else f"{x:.3e}"


def fmt_pct(x) -> str:
    return DASH if x is None or not np.isfinite(x) else f"{100 * x:+.1f} %"


def fmt_s(x) -> str:
    return DASH if x is None or not np.isfinite(x) else (f"{x:.2f}" if x < 100 else f"{x:.0f}")


def reduction(e, ref):
    if e is None or ref is None or not np.isfinite(ref) or ref <= 0:
        return None
    return 1.0 - e / ref




def show(title: str, header, rows) -> None:
    print(f"\n{title}\n{plain_table(header, rows)}\n", flush=True)


# --------------------------------------------------------------------------------------------
# 1. Table 3.1
# --------------------------------------------------------------------------------------------


def table_31(runner: Runner, meshes: list[str], ratios, jobs: int, whole_max: int) -> tuple[str, list[str]]:
    results = {}
    for name in meshes:
        n = runner.meshes[name].n_vertices
        for ratio in ratios:
            r = {"n": n, "kg": runner.run(name, ratio, KARNI_GOTSMAN, 0.0, bits=TABLE_BITS)}
            r["whole"] = (runner.run(name, ratio, KARNI_GOTSMAN, 0.0, bits=TABLE_BITS, patch_size=n, tag=" (whole mesh)")
                          if n <= whole_max else None)
            for key, (_, pipe, smoothing) in VARIANTS.items():
                r[key] = runner.run(name, ratio, pipe, smoothing, bits=TABLE_BITS)
            results[(name, ratio)] = r

    header = ["mesh", "Γ", "n", "KG", "KG s", "KG whole", "KG whole s"]
    for key in VARIANTS:
        header += [f"({key})", f"({key}) vs KG", f"({key}) vs whole", f"({key}) s"]
    rows = []
    for (name, ratio), r in results.items():
        kg = r["kg"]["combined_error"]
        whole = r["whole"]["combined_error"] if r["whole"] else None
        row = [name, f"{100 * ratio:.0f} %", f"{r['n']:,}", fmt_e(kg), fmt_s(r["kg"]["seconds"]), fmt_e(whole),
               fmt_s(r["whole"]["seconds"]) if r["whole"] else DASH]
        for key in VARIANTS:
            e = r[key]["combined_error"]
            row += [fmt_e(e), fmt_pct(reduction(e, kg)), fmt_pct(reduction(e, whole)), fmt_s(r[key]["seconds"])]
        rows.append(row)
    show("Table 3.1 (combined error, eq. 3.4.4, unit-area mesh; patch size 1000, 16 bits; seconds single-process)",
         header, rows)

    # smoothing strengths chosen
    alphas = [[name, f"{100 * ratio:.0f} %"] + [f"{r[k]['smoothing']:g}" for k in ("b", "c", "d")]
              for (name, ratio), r in results.items()]

    # --- the error-reduction target ---
    notes = []
    target_meshes = [m for m in ("cow", "fandisk") if (m, 0.2) in results]
    meeting, details = [], []
    for key, (label, _, _) in VARIANTS.items():
        worst = None
        parts = []
        for m in target_meshes:
            r = results[(m, 0.2)]
            e = r[key]["combined_error"]
            refs = [("KG", r["kg"]["combined_error"])]
            if r["whole"]:
                refs.append(("whole-mesh KG", r["whole"]["combined_error"]))
            for ref_name, ref in refs:
                red = reduction(e, ref)
                parts.append(f"{m} vs {ref_name} {100 * red:+.1f} %")
                worst = red if worst is None else min(worst, red)
        ok = bool(target_meshes) and worst is not None and worst >= REDUCTION_TARGET
        if ok:
            meeting.append(f"({key})")
        details.append(f"({key}) {label}: " + ", ".join(parts) + (
            " — meets" if ok else f" — misses (worst {100 * worst:+.1f} %, {100 * (REDUCTION_TARGET - worst):.1f} "
                                  f"points short)" if worst is not None else ""))
    missing_whole = [m for m in target_meshes if not results[(m, 0.2)]["whole"]]
    if target_meshes:
        line = (f"Error-reduction target (≥ {100 * REDUCTION_TARGET:.0f} % lower combined error than both patch-wise and "
                f"whole-mesh KG on {' and '.join(target_meshes)} at Γ = 20 %): "
                + (f"met by {', '.join(meeting)}." if meeting else "met by no variant.")
                + (f" (Whole-mesh KG not run for {', '.join(missing_whole)} here, so only patch-wise KG is compared "
                   "there.)" if missing_whole else ""))
        notes.append(line)
        notes += [f"  {d}" for d in details]
    else:
        notes.append("Error-reduction target: not evaluated (cow/fandisk not in --meshes).")

    tnotes: list[str] = []
    print("\n".join(notes), flush=True)

    md = [
        "### Table 3.1: Karni–Gotsman vs the method",
        "",
        "Combined error (eq. 3.4.4, ½(geometric + differential), on the unit-area mesh) at Γ = "
        + " and ".join(f"{100 * r:.0f} %" for r in ratios)
        + f". Patches of at most {PATCH_SIZE} vertices (METIS); coefficients on a {TABLE_BITS}-bit grid, fine "
        "enough that quantization does not blur the comparison of approximation quality. **KG**: Karni–Gotsman "
        "(`KARNI_GOTSMAN`: the first eigenvectors of each patch's graph Laplacian), patch-wise; **KG whole**: "
        f"the same on the whole mesh as one patch (only for n ≤ {whole_max:,}: above, the whole-mesh dense "
        "eigenbasis is too slow; — otherwise). Variants: **(a)** `somp`+`sgw_mhb` as published (no smoothing); "
        "**(b)** (a) with the decoder-side smoothing filter (`smoothing=\"auto\"`); **(c)** `sormp` "
        "(order-recursive matching pursuit) + `sgw_mhb`, filter on; **(d)** (c) with `dictionary_params="
        "{\"n_scales\": 6, \"lower\": 1.0}`. \"vs KG\" / \"vs whole\" is the error reduction 1 − e/e_KG. "
        "Seconds: `report.seconds` (partition, dictionaries, pursuit, filter choice and file writing) in one process. "
        "Every code here is the method's as published (`rate_distortion=False`: the pipeline's code at the Γ budget "
        "on the grid, no per-patch choice, no residual), in the format-2.0 file (traversal order).",
        "",
        "The decomposition of the gain can be read from the table: (a) vs KG = dictionary + solver of the method, "
        "(b) − (a) = smoothing filter, (c) − (b) = ORMP instead of OMP, (d) − (c) = more scales.",
        "",
        md_table(header, rows),
        "",
        "Smoothing strength α chosen by the encoder: "
        + "; ".join(f"{a[0]} {a[1]}: (b) {a[2]}, (c) {a[3]}, (d) {a[4]}" for a in alphas) + ".",
        "",
    ]
    md += ["Targets:", ""]
    md += [f"* {notes[0]}"] + [f"  * {d.strip()}" for d in notes[1:]] + [f"* {t}" for t in tnotes]
    md.append("")
    return "\n".join(md), notes + tnotes


# --------------------------------------------------------------------------------------------
# main
# --------------------------------------------------------------------------------------------


def load_meshes(names: list[str]) -> dict:
    from specframe import Mesh

    out = {}
    for name in names:
        candidates = sorted(MESHES.glob(f"{name}.*"))
        candidates = [c for c in candidates if c.suffix.lower() in (".obj", ".ply", ".off", ".stl")]
        if not candidates:
            raise SystemExit(f"mesh {name!r} not found in {MESHES}")
        out[name] = Mesh.load(candidates[0])
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--meshes", nargs="+", default=ALL_MESHES)
    ap.add_argument("--jobs", type=int, default=2, help="processes for the rate–distortion, study and timing runs")
    ap.add_argument("--markdown", metavar="PATH", help=f"write the section {SECTION!r} into PATH")
    ap.add_argument("--fast", action="store_true", help="the ~15-minute run: Table 3.1 at 20 %% on cow and fandisk, "
                                                        "fewer rate points")
    ap.add_argument("--quick", action="store_true", help="cow and fandisk only (a smoke run)")
    args = ap.parse_args(argv)
    command = "python benchmarks/compression.py" + "".join(
        f" {shlex.quote(a)}" for a in (argv if argv is not None else sys.argv[1:]))
    started = datetime.now(timezone.utc)
    t0 = time.perf_counter()
    meshes = [m for m in args.meshes if m in ("cow", "fandisk")] if args.quick else list(args.meshes)
    if args.quick and not meshes:
        meshes = ["cow", "fandisk"]
    short = args.fast or args.quick
    table_ratios = (0.2,) if short else TABLE_RATIOS
    table_meshes = [m for m in meshes if m in ("cow", "fandisk")] if short else meshes
    whole_max = 3000 if short else WHOLE_MAX

    loaded = load_meshes(meshes)
    print("meshes: " + ", ".join(f"{k} ({m.n_vertices:,} vertices, {m.n_faces:,} faces)" for k, m in loaded.items()),
          flush=True)
    runner = Runner(loaded)
    log = lambda m: print(m, flush=True)  # noqa: E731

    print("\n== 1. Table 3.1 ==", flush=True)
    md1, _ = table_31(runner, table_meshes, table_ratios, args.jobs, whole_max) if table_meshes else ("", [])
    print("\n== 2. Rate–distortion by file size ==", flush=True)
    md2, _ = rd.versus_draco(loaded, IMG, IMG_REL, args.jobs, short, log)
    md3 = ""
    if not args.quick:
        print("\n== 3. The study shapes ==", flush=True)
        md3, _ = rd.study_shapes(args.jobs, short, log)
    print("\n== 4. Speed ==", flush=True)
    md4, _ = rd.timing(loaded, args.jobs, log)
    minutes = (time.perf_counter() - t0) / 60

    import subprocess

    import scipy

    try:
        from importlib.metadata import version

        draco_version = version("DracoPy")
    except Exception:  # pragma: no cover
        draco_version = "?"
    load = subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout.strip()
    head = (
        f"`{command}` — {started:%Y-%m-%d %H:%M} UTC; {cpu_model()}, {os.cpu_count()} cores (shared with other "
        f"jobs: timings are noisy; `uptime` at the end: `{load}`); Python {platform.python_version()}, numpy "
        f"{np.__version__}, scipy {scipy.__version__}, DracoPy {draco_version}. {minutes:.1f} min in all"
        + (" (`--fast`)" if args.fast else " (`--quick`)" if args.quick else "") + ".\n\n"
        "All errors are on the mesh normalized to unit surface area (`specframe.mesh.metrics`); bpv are the real bits "
        "per vertex of the files (`report.bpv`, `report.geometry_bpv`). Every run uses `hausdorff=False`."
    )
    text = "\n\n".join(s for s in [SECTION, head, md1, md2, md3, md4] if s).rstrip() + "\n"
    publish_section(args.markdown, SECTION, text, log=log)
    print(f"done in {minutes:.1f} min", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
