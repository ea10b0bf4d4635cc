"""Running a study: every cell not yet in the store, on the chosen executor, saved as it finishes.

Guarantees
----------
* **Crash-safe.** A record is appended (and ``fsync``\\ ed) as soon as its cell finishes; killing
  the run at any moment loses at most the cells in flight. Running the same command again skips
  every recorded cell and finishes the rest (``retry_failed=True`` also reruns the failed ones).
* **A failing cell does not stop the study.** Its exception (type, message, traceback) is its
  record. A worker process that dies (killed, out of memory) breaks the local pool: the pool is
  restarted and the cells it was running are retried once; a cell that breaks it twice is recorded
  as failed.
* **Bounded.** At most ``2 × slots`` cells are submitted at a time.
* **Threads.** A cell runs with the library's BLAS policy (:mod:`specframe._util.threads`: one thread
  unless ``SPECFRAME_BLAS_THREADS`` says otherwise), never above its share of the cores (``cores //
  slots`` locally; on Dask, each worker's cores over its threads): oversubscribed BLAS threads were
  measured 10–25× slower on this kind of machine, and with the same count everywhere a cell's
  metrics do not depend on the executor that ran it.
* **Prepare stage.** A task may declare per-mesh work its cells share (:mod:`.prepare`); the runner runs
  it first, on the same workers, and the task keeps its results (a rerun computes only what is missing).
"""

from __future__ import annotations

import functools
import os
import platform
import socket
import time
import traceback
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable

from specframe.errors import ParameterError
from specframe.studies.config import EXECUTORS, WORKER_CACHES, Study
from specframe.studies.executors import Workers, available_cores, check_jobs, drive, start_workers
from specframe.studies.cellenv import apply_worker_cache as _apply_worker_cache
from specframe.studies.cellenv import cell_blas_threads, core_share as _core_share, progress_bar as _progress
from specframe.studies.grid import Cell, expand, payload, submission_order
from specframe.studies.prepare import PREPARED_FOLDER, StageSummary, cell_params_key, plan_stages, run_stages
from specframe.studies.store import STORE_NAME, ResultsStore

#: Retries of a cell whose worker process died under it, before it is recorded as failed.
POOL_RETRIES = 1


def _now() -> str:
    return datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def _versions(task: str, pipeline: dict[str, Any]) -> dict[str, Any]:
    import numpy
    import scipy

    from specframe._version import __version__

    from specframe.plugin import registry

    plugins = {f"task:{task}": registry.provenance("task", task)}
    for kind in ("dictionary", "solver"):
        if pipeline.get(kind):
            plugins[f"{kind}:{pipeline[kind]}"] = registry.provenance(kind, pipeline[kind])
    return {"python": platform.python_version(), "specframe": __version__, "numpy": numpy.__version__,
            "scipy": scipy.__version__, "plugins": plugins}


def _error(exc: BaseException) -> dict[str, str]:
    return {"type": type(exc).__name__, "message": str(exc),
            "traceback": "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))}


#: Payload keys that steer the run and are not part of the record.
_RUN_KEYS = ("core_share", "worker_cache", "merge_vertices", "prepared_params")


def _new_record(job: dict[str, Any]) -> dict[str, Any]:
    """The record of ``job`` before it runs: the cell's description, where and when, nothing measured."""
    record = {k: v for k, v in job.items() if k not in _RUN_KEYS}
    record.update(host=socket.gethostname(), pid=os.getpid(), started=_now(), metrics={}, timings={}, info={},
                  error=None)
    return record


def run_cell(job: dict[str, Any]) -> dict[str, Any]:
    """Run one cell described by ``job`` (:func:`~specframe.studies.grid.payload`); return its record.

    Never raises for a failure of the task: the record then has ``status = "error"`` and the error.
    """
    from specframe.plugin import registry
    from specframe.plugin.hooks import mesh_loaded
    from specframe._util.threads import blas_policy, blas_threads
    from specframe.studies.config import MeshRef

    record = _new_record(job)
    start = time.perf_counter()
    try:
        if job.get("worker_cache", "shared") != "shared":
            _apply_worker_cache(job["worker_cache"])
        record["versions"] = _versions(job["task"], job["pipeline_config"])
        limit = record["blas_threads"] = cell_blas_threads(_core_share(job.get("core_share")))
        with blas_threads(limit), blas_policy(limit):
            ref = MeshRef(job["mesh"], job["mesh_source"], "", bool(job.get("merge_vertices")))
            mesh = ref.load()
            if not ref.generated:
                mesh_loaded(mesh, ref.source)
            task = registry.create("task", job["task"], **{**job["params"], **job.get("prepared_params", {})})
            pipe = job["pipeline_config"]
            result = task.run(mesh, dictionary=pipe["dictionary"], solver=pipe["solver"],
                              dictionary_params=pipe["dictionary_params"], solver_params=pipe["solver_params"],
                              seed=job["seed"])
        record.update(status="ok", metrics={k: float(v) for k, v in result.metrics.items()},
                      timings={k: float(v) for k, v in result.timings.items()}, info=dict(result.info))
    except Exception as exc:  # noqa: BLE001 - a failing cell is a result, not the end of the study
        record.update(status="error", error=_error(exc))
    record["timings"].setdefault("seconds", time.perf_counter() - start)
    record["timings"]["cell_seconds"] = time.perf_counter() - start
    record["finished"] = _now()
    return record


def failure_record(job: dict[str, Any], exc: BaseException, why: str) -> dict[str, Any]:
    """The record of a cell whose worker never returned (the executor raised)."""
    record = _new_record(job)
    error = _error(exc)
    error["message"] = f"{why}: {error['message']}" if error["message"] else why
    record.update(status="error", error=error, finished=_now())
    return record


@dataclass
class RunSummary:
    """What a run did: cell counts, wall time, where the records are."""

    study: str
    store: Path
    executor: str
    total: int
    skipped: int
    ok: int = 0
    failed: int = 0
    seconds: float = 0.0
    interrupted: bool = False
    failures: list[str] = field(default_factory=list)
    prepare: StageSummary | None = None  # the tasks' prepare stage (:mod:`.prepare`), when it had one

    @property
    def ran(self) -> int:
        return self.ok + self.failed

    def line(self) -> str:
        text = (f"{self.study}: {self.total} cells — {self.ok} done now, {self.skipped} already in the store, "
                f"{self.failed} failed — in {self.seconds:.1f} s on {self.executor}; records in {self.store}")
        if self.prepare is not None and (self.prepare.ran or self.prepare.done):
            p = self.prepare
            text += (f"\nprepare stage: {p.ran - len(p.failed)} units computed in {p.seconds:.1f} s, {p.done} already "
                     f"stored, {len(p.failed)} failed" + "".join(f"\n  {f}" for f in p.failed[:20]))
        if self.interrupted:
            text += f"\ninterrupted: {self.total - self.skipped - self.ran} cells left; run the same command again to finish"
        return text

    def to_dict(self) -> dict[str, Any]:
        return {"study": self.study, "store": str(self.store), "executor": self.executor, "total": self.total,
                "skipped": self.skipped, "ok": self.ok, "failed": self.failed, "seconds": self.seconds,
                "interrupted": self.interrupted, "failures": self.failures,
                "prepare": None if self.prepare is None else {"ran": self.prepare.ran, "done": self.prepare.done,
                                                              "failed": self.prepare.failed,
                                                              "seconds": self.prepare.seconds}}


def pending_cells(study: Study, store: ResultsStore, *, retry_failed: bool = False) -> tuple[list[Cell], int]:
    """The cells still to run (largest meshes first) and how many are skipped."""
    cells = expand(study)
    done = store.finished(retry_failed=retry_failed)
    todo = [c for c in cells if c.id not in done]
    return submission_order(todo), len(cells) - len(todo)


def run_study(study: Study, output: str | os.PathLike, *, executor: str = "processes", jobs: int | None = None,
              scheduler: str | None = None, worker_cache: str = "shared", retry_failed: bool = False,
              progress: bool = True) -> RunSummary:
    """Run every cell of ``study`` that ``output``'s store does not hold yet (see the module docstring).

    Parameters
    ----------
    study : Study
        From :func:`~specframe.studies.config.load_study`.
    output : path
        The study's folder (created); its records go to ``output/results.jsonl``. A folder that is
        a file, cannot be created or written, or whose ``results.jsonl`` is not a file is refused
        (:class:`~specframe.studies.store.StoreError`) before any cell runs.
    executor : "serial", "processes" or "dask"
    jobs : int, optional
        Local processes (default: the available cores), or at most this many Dask cells at once.
    scheduler : str
        The Dask scheduler's address (``tcp://host:8786``), for ``executor="dask"``.
    worker_cache : "shared", "local" or "off"
        The eigenbasis cache of worker processes: the usual one (safe to share, even over a network
        file system), one per machine in its temporary folder, or none.
    retry_failed : bool
        Rerun cells whose record is a failure.
    progress : bool
        A progress bar with counts and ETA on stderr (when it is a terminal).
    """
    check_jobs(jobs)
    if executor not in EXECUTORS:
        raise ParameterError(f"unknown executor {executor!r}; choose one of {', '.join(EXECUTORS)}")
    if worker_cache not in WORKER_CACHES:
        raise ParameterError(f"worker_cache must be one of {', '.join(WORKER_CACHES)}, got {worker_cache!r}")
    store = ResultsStore(Path(output) / STORE_NAME).open_for_append()  # checks the folder first
    try:
        todo, skipped = pending_cells(study, store, retry_failed=retry_failed)
        summary = RunSummary(study.name, store.path, executor, study.n_cells, skipped)
        start = time.perf_counter()
        if todo:
            planned, cell_params = plan_stages(study.task, todo, Path(output) / PREPARED_FOLDER)
            start_pool = functools.partial(start_workers, executor, jobs=jobs, scheduler=scheduler)
            workers = start_pool()
            summary.executor = workers.description
            if workers.client is not None:
                share: int | str | None = "per_worker"  # the workers' machines decide, not this one
            else:
                share = None if workers.slots == 1 else max(1, available_cores() // workers.slots)
            cache = "shared" if workers.in_process else worker_cache
            jobs_of = [payload(c, study, core_share=share, worker_cache=cache) for c in todo]
            for job in jobs_of if cell_params else ():
                job["prepared_params"] = cell_params.get(cell_params_key(job["params"]), {})
            bar = None
            try:
                if planned:
                    summary.prepare = StageSummary()
                    workers, _ = run_stages(planned, study.task, workers, start_pool, core_share=share,
                                            worker_cache=cache, progress=progress, summary=summary.prepare)
                bar = _progress(len(todo), study.name, progress)
                _drive(workers, start_pool, executor, jobs_of, store, summary, bar)
            except KeyboardInterrupt:
                summary.interrupted = True
            finally:
                if bar is not None:
                    bar.close()
        summary.seconds = time.perf_counter() - start
        return summary
    finally:
        store.close()


def _drive(workers: Workers, start_pool: Callable[[], Workers], executor: str, queue: list[dict],
           store: ResultsStore, summary: RunSummary, bar) -> None:
    """Run the cells of ``queue`` (:func:`~specframe.studies.executors.drive`: at most ``2 × slots`` at a
    time, a pool whose worker died replaced); append each record as its cell finishes."""
    workers = drive(workers, start_pool, queue, run_cell, payload=lambda job: job,
                    finish=lambda job, record: _save(record, store, summary, bar),
                    died=lambda job, exc: failure_record(job, exc, "the worker process died while running "
                                                                   "this cell (killed, or out of memory?)"),
                    failed=lambda job, exc: failure_record(job, exc, f"the {executor} executor could not run "
                                                                     "this cell"),
                    retries=POOL_RETRIES)
    workers.close()


def _save(record: dict, store: ResultsStore, summary: RunSummary, bar) -> None:
    store.append(record)
    if record.get("status") == "ok":
        summary.ok += 1
    else:
        summary.failed += 1
        err = record.get("error") or {}
        summary.failures.append(f"{record.get('mesh')} × {record.get('pipeline')} {record.get('point') or ''}: "
                                f"{err.get('type')}: {err.get('message')}")
    bar.update(1)
    if summary.failed:
        bar.set_postfix(failed=summary.failed)
