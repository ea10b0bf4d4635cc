"""Benchmark: a 48-cell study (``specframe compare``) on 1 and 2 local processes and on a 2-worker Dask cluster.

    python benchmarks/study.py [--quick] [--no-write] [--runs processes1,processes2,dask]

The study: the compression task on four shared meshes (rocker-arm, fandisk, homer, cow; 2.9k–10k
vertices) × the four pipelines of chapter 3 (KG = ``mhb`` + ``truncation``, S-MP/MHB = ``mhb`` +
``smp``, S-OMP/SGW = ``sgw`` + ``somp``, S-OMP/SGW+MHB = ``sgw_mhb`` + ``somp``) × Γ ∈ {0.1, 0.2, 0.4};
patches of 1000 vertices, 12 bits, no smoothing filter, no Hausdorff distance: 48 cells of 0.6–10 s.

Runs (``--runs``, comma-separated, in this order by default):

* ``processes1``: ``run_study(executor="processes", jobs=1)`` — the reference of the speed-up;
* ``processes2``: ``run_study(executor="processes", jobs=2)``;
* ``dask``: ``run_study(executor="dask", scheduler=...)`` on a ``distributed.LocalCluster(n_workers=2,
  threads_per_worker=1, processes=True)`` started before (its start-up is reported apart);
* ``processes1-blas1`` (diagnostic, not run by default): as ``processes1`` with ``OPENBLAS_NUM_THREADS=1``
  (and OMP/MKL) in the worker's environment — the runner leaves BLAS threads unlimited with one slot,
  so this shows how much of the 1-job baseline already used the second core;
* ``dask-notrim`` (diagnostic, not run by default): as ``dask`` without the ``MALLOC_TRIM_THRESHOLD_=65536``
  that Dask's nannies put in their workers' environment (``distributed.nanny.pre-spawn-environ``): setting it
  turns off glibc's dynamic mmap threshold, so every large NumPy array is a fresh ``mmap`` (page faults,
  system time).

Each run writes into a fresh temporary output folder with ``worker_cache="off"`` and ``SPECFRAME_CACHE``
pointing at a fresh temporary folder, so that every run computes every eigenbasis (equal work). The
wall time is that of the whole ``run_study`` call (pool start-up and imports in the workers included);
the speed-up is wall(``processes1``) / wall(run). "identical" compares the ``metrics`` of every cell (by
cell id) with those of the first run. Also per run: the sum of the cells' own seconds
(``timings.cell_seconds``), the parallel efficiency sum / (workers × wall), the time to the first cell
start and the longest idle tail of a worker (records' timestamps: 1 s resolution).

Prints the tables and writes the section "## Studies" of docs/benchmarks.md (not with ``--no-write``;
``--quick`` — 2 meshes × 2 pipelines × 2 ratios = 8 cells — never writes it).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import sys
import shutil
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import DOC, MESHES, cpu_model, md_table, plain_table, publish_section  # noqa: E402  (benchmarks run as scripts)

SECTION = "## Studies"
COMMAND = "python benchmarks/study.py"
TARGET = 1.7

MESH_FILES = ["rocker-arm.obj", "fandisk.obj", "homer.obj", "cow.obj"]
RATIOS = [0.1, 0.2, 0.4]
PIPELINES = [
    {"name": "KG", "dictionary": "mhb", "solver": "truncation"},
    {"name": "S-MP/MHB", "dictionary": "mhb", "solver": "smp"},
    {"name": "S-OMP/SGW", "dictionary": "sgw", "solver": "somp"},
    {"name": "S-OMP/SGW+MHB", "dictionary": "sgw_mhb", "solver": "somp"},
]
PARAMS = {"patch_size": 1000, "bits": 12, "smoothing": 0, "hausdorff": False}
QUICK_MESH_FILES = ["fandisk.obj", "cow.obj"]
QUICK_RATIOS = [0.1, 0.3]
QUICK_PIPELINES = [PIPELINES[0], PIPELINES[3]]

RUNS = {
    "processes1": {"executor": "processes", "jobs": 1, "workers": 1},
    "processes2": {"executor": "processes", "jobs": 2, "workers": 2},
    "dask": {"executor": "dask", "jobs": None, "workers": 2},
    "processes1-blas1": {"executor": "processes", "jobs": 1, "workers": 1, "blas1": True},
    "dask-notrim": {"executor": "dask", "jobs": None, "workers": 2, "notrim": True},
}
DEFAULT_RUNS = "processes1,processes2,dask"
BLAS_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


DASK_NOTE = (
    "Dask's nannies start their workers with `MALLOC_TRIM_THRESHOLD_=65536` (`distributed.nanny.pre-spawn-environ`), "
    "which turns off glibc's dynamic mmap threshold: large NumPy arrays are then fresh `mmap`s, hence the system "
    "time of the Dask run and its slower cells. `python benchmarks/study.py --no-write --runs "
    "processes2,dask,dask-notrim` measures a cluster without it (the other variables kept).")


def study_data(quick: bool) -> dict:
    return {
        "study": {"name": "study-benchmark" + ("-quick" if quick else ""), "task": "compression",
                  "description": "benchmarks/study.py: executors on the shared meshes"},
        "meshes": {"root": str(MESHES), "paths": QUICK_MESH_FILES if quick else MESH_FILES},
        "params": dict(PARAMS),
        "pipelines": [dict(p) for p in (QUICK_PIPELINES if quick else PIPELINES)],
        "sweep": {"ratio": QUICK_RATIOS if quick else RATIOS},
    }


def load_avg() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:  # pragma: no cover
        return "?"


def machine_cpu() -> dict[str, float] | None:
    """Seconds of CPU time of the whole machine so far (``/proc/stat``): busy, idle and steal."""
    try:
        fields = Path("/proc/stat").read_text().splitlines()[0].split()[1:]
    except (OSError, IndexError):
        return None
    ticks = [int(x) for x in fields] + [0] * 10
    hz = os.sysconf("SC_CLK_TCK")
    user, nice, system, idle, iowait, irq, softirq, steal = ticks[:8]
    return {"busy": (user + nice + system + irq + softirq) / hz, "idle": (idle + iowait) / hz, "steal": steal / hz}


def own_cpu() -> tuple[tuple[float, float], tuple[float, float], dict[int, tuple[float, float]]]:
    """(user, system) CPU seconds of this process, of its children already waited for, and of each live
    descendant (``psutil``)."""
    t = os.times()
    alive: dict[int, tuple[float, float]] = {}
    try:
        import psutil

        for child in psutil.Process().children(recursive=True):
            try:
                c = child.cpu_times()
                alive[child.pid] = (c.user, c.system)
            except psutil.Error:
                pass
    except ImportError:  # pragma: no cover - psutil comes with distributed
        pass
    return (t.user, t.system), (t.children_user, t.children_system), alive


def own_cpu_delta(a, b) -> tuple[float, float]:
    """This process tree's (user, system) CPU seconds between two :func:`own_cpu` snapshots."""
    out = []
    for i in (0, 1):
        total = (b[0][i] - a[0][i]) + (b[1][i] - a[1][i])
        total += sum(v[i] - a[2].get(pid, (0.0, 0.0))[i] for pid, v in b[2].items())
        total -= sum(v[i] for pid, v in a[2].items() if pid not in b[2])  # reaped since: counted whole above
        out.append(total)
    return out[0], out[1]


def _stamp(text: str) -> float:
    return datetime.strptime(text, "%Y-%m-%dT%H:%M:%SZ").replace(tzinfo=timezone.utc).timestamp()


class _Env:
    """Set environment variables for the duration of a ``with`` block (spawned workers inherit them)."""

    def __init__(self, **values: str):
        self.values = values
        self.old: dict[str, str | None] = {}

    def __enter__(self):
        for k, v in self.values.items():
            self.old[k] = os.environ.get(k)
            os.environ[k] = v
        return self

    def __exit__(self, *exc):
        for k, v in self.old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def run_one(name: str, study, tmp: Path, progress: bool, keep: Path | None = None) -> dict:
    """One run into a fresh folder, with a fresh eigenbasis cache folder; its numbers and records."""
    from specframe.studies import ResultsStore, run_study

    spec = RUNS[name]
    out = tmp / name / "out"
    cache = tmp / name / "cache"
    cache.mkdir(parents=True)
    env = {"SPECFRAME_CACHE": str(cache)}
    if spec.get("blas1"):
        env.update({k: "1" for k in BLAS_VARS})
    result = {"run": name, "executor": spec["executor"], "workers": spec["workers"], "load_start": load_avg()}
    cluster = None
    print(f"\n== {name}: {spec['executor']}, {spec['workers']} worker(s); load average {result['load_start']} ==",
          flush=True)
    saved_environ = dict(os.environ)
    with _Env(**env):
        try:
            kwargs = {"executor": spec["executor"], "jobs": spec["jobs"], "worker_cache": "off",
                      "progress": progress}
            if spec["executor"] == "dask":
                from distributed import LocalCluster

                import dask

                environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}))
                if spec.get("notrim"):
                    environ.pop("MALLOC_TRIM_THRESHOLD_", None)
                t = time.perf_counter()
                with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}):
                    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                           dashboard_address=None)
                result["startup"] = time.perf_counter() - t
                kwargs["scheduler"] = address = cluster.scheduler_address
                print(f"LocalCluster at {address} started in {result['startup']:.2f} s", flush=True)
            begin = time.time()
            machine0, own0 = machine_cpu(), own_cpu()
            t = time.perf_counter()
            summary = run_study(study, out, **kwargs)
            result["wall"] = time.perf_counter() - t
            machine1, own1 = machine_cpu(), own_cpu()
            end = time.time()
        finally:
            if cluster is not None:
                cluster.close()
                # a Nanny writes its pre-spawn-environ (MALLOC_TRIM_THRESHOLD_, OMP_NUM_THREADS, ...) into
                # this process's environment and leaves it there: later runs' workers would inherit it
                os.environ.clear()
                os.environ.update(saved_environ)
    description = summary.executor
    if cluster is not None:
        description = description.replace(f"at {address} ", "LocalCluster ")
    result.update(load_end=load_avg(), description=description, ok=summary.ok, failed=summary.failed,
                  total=summary.total, failures=summary.failures)
    # CPU time during the run_study call: ours (this process and its workers) and the rest of the machine's
    user, system = own_cpu_delta(own0, own1)
    result.update(cpu_ours=user + system, cpu_sys=system)
    if machine0 and machine1:
        d = {k: machine1[k] - machine0[k] for k in machine0}
        result.update(cpu_others=max(0.0, d["busy"] - result["cpu_ours"]), cpu_idle=d["idle"], cpu_steal=d["steal"])
    if keep is not None:
        keep.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(out / "results.jsonl", keep / f"{name}.jsonl")
    records = ResultsStore(out).latest()
    result["metrics"] = {cell: r.get("metrics", {}) for cell, r in records.items()}
    result["cell_seconds"] = {cell: float(r.get("timings", {}).get("cell_seconds", 0.0)) for cell, r in records.items()}
    result["sum_cells"] = sum(result["cell_seconds"].values())
    result["efficiency"] = result["sum_cells"] / (spec["workers"] * result["wall"])
    # time line from the records (1 s resolution): first cell start, per-worker busy time and idle tail
    starts = [_stamp(r["started"]) for r in records.values() if r.get("started")]
    result["first_start"] = max(0.0, min(starts) - begin) if starts else float("nan")
    per_pid: dict[int, dict] = {}
    for r in records.values():
        w = per_pid.setdefault(r.get("pid"), {"cells": 0, "busy": 0.0, "last": 0.0})
        w["cells"] += 1
        w["busy"] += float(r.get("timings", {}).get("cell_seconds", 0.0))
        w["last"] = max(w["last"], _stamp(r["finished"]))
    result["per_worker"] = [{"pid": pid, "cells": w["cells"], "busy": w["busy"], "tail": max(0.0, end - w["last"])}
                            for pid, w in sorted(per_pid.items(), key=lambda kv: -kv[1]["busy"])]
    result["tail"] = max((w["tail"] for w in result["per_worker"]), default=float("nan"))
    order = [(r["mesh"], r["pipeline"], r["point"].get("ratio"), r["timings"].get("cell_seconds"))
             for r in sorted(records.values(), key=lambda r: r.get("started", ""))]
    result["order"] = order
    print(f"{summary.line()}\nwall {result['wall']:.1f} s; sum of cell seconds {result['sum_cells']:.1f} s; "
          f"efficiency {100 * result['efficiency']:.0f} %; first cell started after ~{result['first_start']:.0f} s; "
          f"workers: " + ", ".join(f"pid {w['pid']}: {w['cells']} cells, {w['busy']:.1f} s busy, idle tail "
                                   f"~{w['tail']:.0f} s" for w in result["per_worker"])
          + f"; CPU s during the call: ours {result['cpu_ours']:.1f} ({result['cpu_sys']:.1f} system), others {result.get('cpu_others', float('nan')):.1f}, "
          f"idle {result.get('cpu_idle', float('nan')):.1f}, steal {result.get('cpu_steal', float('nan')):.1f}"
          f"; load average {result['load_end']}", flush=True)
    return result


def _same(a: dict, b: dict) -> bool:
    return json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def compare(results: list[dict]) -> None:
    """``identical`` / ``differing`` of every run against the first one (metrics of every cell by id)."""
    ref = results[0]["metrics"]
    for res in results:
        cells = set(ref) | set(res["metrics"])
        differing = [c for c in cells if c not in ref or c not in res["metrics"] or not _same(ref[c], res["metrics"][c])]
        res["differing"] = len(differing)
        res["identical"] = "yes" + (" (reference)" if res is results[0] else "") if not differing else \
            f"no ({len(differing)} of {len(cells)} cells differ)"


def fmt(x: float | None, digits: int = 1) -> str:
    return "—" if x is None or x != x else f"{x:.{digits}f}"


def tables(results: list[dict]) -> tuple[list[str], list[list[str]], list[str], list[list[str]]]:
    base = next((r["wall"] for r in results if r["run"] == "processes1"), None)
    base_cells = next((r["sum_cells"] for r in results if r["run"] == "processes1"), None)
    head = ["run", "executor", "workers", "wall s", "speed-up", "cells ok", "identical"]
    rows = [[r["run"], r["description"], str(r["workers"]), fmt(r["wall"]),
             f"{base / r['wall']:.2f}×" if base else "—",
             f"{r['ok']}/{r['total']}" + (f" ({r['failed']} failed)" if r["failed"] else ""), r["identical"]]
            for r in results]
    head2 = ["run", "sum of cell s", "cell s vs 1 job", "efficiency", "cluster start s", "first cell after s",
             "idle tail s (max)", "cells per worker", "CPU s ours", "of which system", "CPU s others", "CPU s idle", "load avg start",
             "load avg end"]
    rows2 = [[r["run"], fmt(r["sum_cells"]), f"{r['sum_cells'] / base_cells:.2f}×" if base_cells else "—",
              f"{100 * r['efficiency']:.0f} %", fmt(r.get("startup"), 2) if "startup" in r else "—",
              f"~{fmt(r['first_start'], 0)}", f"~{fmt(r['tail'], 0)}",
              " + ".join(str(w["cells"]) for w in r["per_worker"]), fmt(r["cpu_ours"]), fmt(r["cpu_sys"]), fmt(r.get("cpu_others")),
              fmt(r.get("cpu_idle")), r["load_start"], r["load_end"]]
             for r in results]
    return head, rows, head2, rows2




def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="8 cells (fandisk, cow × KG, S-OMP/SGW+MHB × 2 ratios); "
                                                         "never writes the docs")
    ap.add_argument("--no-write", action="store_true", help=f"do not write the section {SECTION!r} of {DOC}")
    ap.add_argument("--runs", default=DEFAULT_RUNS,
                    help=f"comma-separated, from {', '.join(RUNS)} (default {DEFAULT_RUNS})")
    ap.add_argument("--records", metavar="DIR", type=Path, help="also copy each run's results.jsonl to DIR/RUN.jsonl")
    args = ap.parse_args(argv)
    runs = [r.strip() for r in args.runs.split(",") if r.strip()]
    unknown = [r for r in runs if r not in RUNS]
    if unknown or not runs:
        ap.error(f"unknown run(s) {', '.join(unknown) or '(none)'}; choose from {', '.join(RUNS)}")
    files = QUICK_MESH_FILES if args.quick else MESH_FILES
    missing = [f for f in files if not (MESHES / f).is_file()]
    if missing:
        print(f"skipped: the shared meshes are absent ({', '.join(missing)} not in {MESHES})")
        return 0
    if "dask" in runs:
        try:
            import distributed  # noqa: F401
        except ImportError:
            print("the dask run needs the dask and distributed packages (pip install 'specframe[dask]'); skipping it")
            runs.remove("dask")
    command = COMMAND + "".join(f" {shlex.quote(a)}" for a in (argv if argv is not None else sys.argv[1:]))

    from specframe.studies import parse_study

    study = parse_study(study_data(args.quick), source="benchmarks/study.py", base=MESHES)
    started = datetime.now(timezone.utc)
    load_start = load_avg()
    print(f"{study.n_cells} cells: {len(study.meshes)} meshes × {len(study.pipelines)} pipelines × "
          f"{len(study.points)} ratios; runs: {', '.join(runs)}; {cpu_model()}, {os.cpu_count()} cores; "
          f"load average {load_start}", flush=True)
    results = []
    with tempfile.TemporaryDirectory(prefix="specframe-study-bench-") as tmp:
        for name in runs:
            results.append(run_one(name, study, Path(tmp), progress=sys.stderr.isatty(), keep=args.records))
    load_end = load_avg()
    compare(results)
    head, rows, head2, rows2 = tables(results)
    print("\n" + plain_table(head, rows) + "\n\n" + plain_table(head2, rows2) + "\n", flush=True)
    for r in results:
        for line in r["failures"]:
            print(f"{r['run']}: failed cell {line}")

    import numpy
    import scipy

    try:
        from importlib.metadata import version

        dask_version = f", distributed {version('distributed')}"
    except Exception:  # pragma: no cover - not installed
        dask_version = ""
    base = next((r["wall"] for r in results if r["run"] == "processes1"), None)
    verdicts = [f"{r['run']} {base / r['wall']:.2f}× ({'met' if base / r['wall'] >= TARGET else 'missed'})"
                for r in results if base and r["workers"] == 2]
    names = ", ".join(Path(m.source).stem for m in study.meshes)
    pipes = ", ".join(f"{p.name} (`{p.dictionary}`+`{p.solver}`)" for p in study.pipelines)
    ratios = ", ".join(f"{p['ratio']:g}" for p in study.points)
    text = "\n\n".join([
        SECTION,
        f"`{command}` — {started:%Y-%m-%d %H:%M} UTC; {cpu_model()}, {os.cpu_count()} cores (shared with other "
        f"jobs: timings are noisy); load average (1, 5, 15 min) {load_start} at the start, {load_end} at the end; "
        f"Python {platform.python_version()}, numpy {numpy.__version__}, scipy {scipy.__version__}{dask_version}.",
        f"The study: {study.n_cells} cells of the compression task, {names} × {pipes} × Γ ∈ "
        f"{{{ratios}}}; patches of {PARAMS['patch_size']} vertices, "
        f"{PARAMS['bits']} bits, no smoothing, no Hausdorff distance. Each run goes to a fresh output folder with "
        "`worker_cache=\"off\"` and a fresh `SPECFRAME_CACHE`, so that all do the same work. **wall s**: the "
        "whole `run_study` call (worker pool start-up and imports included; the Dask `LocalCluster(n_workers=2, "
        "threads_per_worker=1, processes=True)` is started before, its start-up is in the second table); "
        "**speed-up**: wall(1 job) / wall; **identical**: every cell's `metrics` equal to the first run's.",
        md_table(head, rows),
        "**sum of cell s**: Σ `timings.cell_seconds` (each cell's own time in its worker); **cell s vs 1 job**: "
        "that sum relative to the 1-job run (how much slower a cell runs when two run at once); **efficiency**: "
        "sum / (workers × wall); **first cell after** and **idle tail** (the longest time a worker had nothing "
        "left to do at the end) come from the records' timestamps (1 s resolution); **CPU s** during the "
        "`run_study` call (out of 2 cores × wall): **ours** = this process and its workers (`os.times`, `psutil`), "
        "**others** = the rest of the machine's busy time (`/proc/stat`), **idle** = no one's.",
        md_table(head2, rows2),
        f"Target ≥ {TARGET}× with 2 workers: " + ("; ".join(verdicts) if verdicts else "not measured") + ".",
    ] + ([DASK_NOTE] if any(r["executor"] == "dask" for r in results) else [])) + "\n"
    write = not (args.no_write or args.quick)
    if args.quick and not args.no_write:
        print("--quick: the docs are not written")
    publish_section(DOC if write else None, SECTION, text, log=lambda m: print(m, flush=True))
    return 0 if all(r["failed"] == 0 for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
