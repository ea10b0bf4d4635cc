"""``specframe compare`` (run a study) and ``specframe report`` (tables, plots, HTML from its records)."""

from __future__ import annotations

import argparse
from pathlib import Path

EPILOG_COMPARE = """\
examples:
  specframe compare examples/compression.toml                 # run (or resume) and report
  specframe compare examples/compression.toml --dry-run       # the expanded grid, nothing run
  specframe compare study.toml --jobs 4 -o results/mine       # 4 local processes, own folder
  specframe compare study.toml --executor dask --scheduler tcp://10.0.0.5:8786

A study file names a task, meshes, pipelines, sweeps and repeats (docs/studies.md). Every finished
cell is appended to OUTPUT/results.jsonl at once: after a crash or Ctrl-C, the same command skips the
recorded cells and finishes the rest. A failing cell is recorded with its error; the others go on.
"""

EPILOG_REPORT = """\
examples:
  specframe report results/compression                # table.csv, table.md, *.png, report.html there
  specframe report results/compression/results.jsonl -o /tmp/report
"""


def _output_dir(args, study) -> Path:
    from specframe.studies.config import default_output

    return Path(args.output or study.run.output or default_output(study.name))


def _grid_text(study, cells, done: set[str]) -> str:
    from specframe._util.text import table

    rows = [(c.mesh.label, c.pipeline.name, ", ".join(f"{k}={v}" for k, v in c.point.items()) or "-", c.seed,
             "recorded" if c.id in done else "to run", c.id) for c in cells]
    dims = (f"{len(study.meshes)} mesh{'es' if len(study.meshes) != 1 else ''} × {len(study.pipelines)} "
            f"pipeline{'s' if len(study.pipelines) != 1 else ''} × {len(study.points)} sweep "
            f"point{'s' if len(study.points) != 1 else ''} × {len(study.seeds)} repeat{'s' if len(study.seeds) != 1 else ''}")
    head = f"study {study.name!r} (task {study.task}): {len(cells)} cells = {dims}; " \
           f"{len(done & {c.id for c in cells})} already recorded"
    return head + "\n\n" + table(["mesh", "pipeline", "point", "seed", "status", "cell"], rows)


def cmd_compare(args):
    from specframe.cli.output import Output
    from specframe.studies import ResultsStore, expand, load_study, run_study
    from specframe.studies.report import check_report_folder
    from specframe.studies.store import STORE_NAME, check_folder

    study = load_study(args.study, output=args.output or None)
    output = _output_dir(args, study)
    executor = args.executor or study.run.executor
    # Before any work: the folder can hold the store (and the report), or the run would fail late.
    check_folder(output, write=not args.dry_run)
    if not args.dry_run and not args.no_report:
        check_report_folder(output)
    store = ResultsStore(output / STORE_NAME)
    if args.dry_run:
        cells = expand(study)
        done = store.finished(retry_failed=args.retry_failed)
        data = {"study": study.name, "task": study.task, "cells": len(cells), "output": str(output),
                "recorded": len(done & {c.id for c in cells}),
                "grid": [{"cell": c.id, "mesh": c.mesh.label, "pipeline": c.pipeline.name, "point": dict(c.point),
                          "seed": c.seed, "params": dict(c.params)} for c in cells]}
        return Output(data, _grid_text(study, cells, done))
    summary = run_study(study, output, executor=executor, jobs=args.jobs if args.jobs is not None else study.run.jobs,
                        scheduler=args.scheduler or study.run.scheduler,
                        worker_cache=args.worker_cache or study.run.worker_cache, retry_failed=args.retry_failed,
                        progress=not args.json)
    data = summary.to_dict()
    text = [summary.line()]
    if summary.failures:
        text.append("failed cells (their errors are in the records and the report):")
        text += [f"  {f}" for f in summary.failures[:20]]
    if not args.no_report and not (summary.interrupted and not store.records()):  # stopped before any cell
        files = _report(store, output, study=study)
        data["report"] = files.to_dict()
        text.insert(0, files.text + "\n")
        text.append(_report_line(files))
    return Output(data, "\n".join(text), exit_code=130 if summary.interrupted else 0)


def _report(store, out_dir: Path, *, study=None):
    """Write the report of ``store``'s records (only the study's current cells when ``study`` is given)."""
    from specframe.studies import expand
    from specframe.studies.presentation import report_settings
    from specframe.studies.report import write_report

    records = store.records()
    if study is not None:  # the study's current cells, in its current order
        order = {c.id: c.index for c in expand(study)}
        records = [{**r, "index": order[r["cell"]]} for r in records if r.get("cell") in order]
    settings = report_settings(records, metrics=study.metrics if study is not None else None)
    return write_report(records, out_dir, **settings)


def cmd_report(args):
    from specframe.cli.output import Output
    from specframe.studies.report import check_report_folder
    from specframe.studies.store import open_results

    store = open_results(args.results)  # a study folder or its results.jsonl, nothing else
    out_dir = check_report_folder(Path(args.output) if args.output else store.path.parent)
    store.records()  # read (and refuse what is not a store) before anything is written
    files = _report(store, out_dir)
    return Output(files.to_dict(), files.text + "\n\n" + _report_line(files))


def _report_line(files) -> str:
    count = len(files.figures)
    return f"report: {files.html} (tables {files.markdown}, {files.csv}; {count} figure{'s' if count != 1 else ''})"


def add_parsers(sub, common: argparse.ArgumentParser, fmt) -> None:
    """Register ``compare`` and ``report`` on the ``specframe`` sub-parsers."""
    from specframe.studies.config import EXECUTORS, WORKER_CACHES

    p = sub.add_parser("compare", parents=[common], formatter_class=fmt,
                       help="run a study: pipelines × meshes × sweeps from a TOML file, resumable",
                       description="Run every cell of STUDY.toml (mesh × pipeline × sweep point × repeat) that "
                                   "the results store does not hold yet, then write the report.",
                       epilog=EPILOG_COMPARE)
    p.add_argument("study", metavar="STUDY.toml", help="the study file")
    p.add_argument("--dry-run", action="store_true", help="print the expanded grid and its size; run nothing")
    p.add_argument("-o", "--output", metavar="DIR",
                   help="the study's folder (default: run.output of the file, else results/<study name>)")
    p.add_argument("--executor", choices=EXECUTORS, help="where cells run (default: run.executor, else processes)")
    p.add_argument("--jobs", type=int, help="local processes (default: the available cores); for dask: at most "
                                            "this many cells at once")
    p.add_argument("--scheduler", metavar="ADDRESS", help="the Dask scheduler, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--worker-cache", choices=WORKER_CACHES,
                   help="eigenbasis cache of the workers: shared (default), local (one per machine), off")
    p.add_argument("--retry-failed", action="store_true", help="also rerun cells whose record is a failure")
    p.add_argument("--no-report", action="store_true", help="do not write the report at the end")
    p.set_defaults(handler=cmd_compare)

    p = sub.add_parser("report", parents=[common], formatter_class=fmt,
                       help="tables, plots and an HTML page from a study's records",
                       description="Read RESULTS (a study folder or its results.jsonl) and write table.csv, "
                                   "table.md, PNG figures and report.html (self-contained).",
                       epilog=EPILOG_REPORT)
    p.add_argument("results", metavar="RESULTS", help="a study folder or its results.jsonl")
    p.add_argument("-o", "--output", metavar="DIR", help="where to write the report (default: next to RESULTS)")
    p.set_defaults(handler=cmd_report)
