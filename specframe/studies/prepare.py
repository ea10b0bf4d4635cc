"""A task's prepare stage: per-mesh work that the cells of a study share, run on the study's workers first.

Some tasks compare each cell's mesh with a whole collection (``retrieval`` ranks every query against
the descriptor rows of all the collection's meshes). Computing that collection inside the cells
repeats it, or serializes it in the first cell. A task may instead declare a **prepare stage**, two
methods the runner looks for (a task without them has no stage)::

    def prepare(self, meshes: list[str], folder: Path) -> PrepareStage | None
    def prepare_unit(self, unit: dict) -> Any

``prepare`` is called in the driver, before any cell runs, once per distinct task configuration (the
task's parameters at a cell) among the cells still to run, with those cells' mesh sources and a folder
of the study's output (``<output>/prepared``, created) where it may keep what it computes. It returns
the units still to compute and how to keep their results (:class:`PrepareStage`), or ``None``. The
runner then

* runs every unit on the study's own executor (serial, local processes or Dask: the same workers and
  ``--jobs`` as the cells, at most ``2 × slots`` in flight): a worker builds the task from its
  parameters and calls ``prepare_unit(unit)`` under the cells' BLAS policy and worker cache;
* hands each result (or error) to :meth:`PrepareStage.save` **in the driver**, as it arrives, so that
  only one process writes the task's store, then calls :meth:`PrepareStage.finish`;
* then runs the cells, each task built with its parameters updated by the stage's ``cell_params``
  (e.g. the file the stage wrote); these do not enter the cell ids.

Resuming is the task's part: its store is its own (e.g. an HDF5 file), and ``prepare`` lists only the
units it does not hold yet, so a run killed during the stage starts again from what was saved. Stages
with the same ``key`` (several configurations sharing one store) run once. A worker process that dies
under a unit restarts the pool and the unit is retried once; a unit that fails is reported to ``save``
and counted in the run's summary, and the cells go on (a task computes what its store lacks itself).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

#: The folder of a study's output that tasks' prepare stages write into.
PREPARED_FOLDER = "prepared"


@dataclass
class PrepareStage:
    """What a task's ``prepare`` returns (module doc).

    Attributes
    ----------
    key : str
        Identifies the stage's store: stages with the same key run once.
    units : list of dict
        The units still to compute, plain JSON-compatible data (each is sent to a worker).
    save : callable ``(unit, value, error) -> None``
        Called in the driver for each unit as it finishes: ``value`` is what ``prepare_unit`` returned
        (``error`` ``None``), or ``value`` is ``None`` and ``error`` says why the unit failed.
    finish : callable ``() -> None``, optional
        Called once every unit has been saved (also when the run is interrupted), e.g. to flush a store.
    cell_params : dict
        Task parameters the cells of this configuration run with (plain JSON values).
    description : str
        One line for the progress bar and the summary.
    done : int
        Units already in the store (skipped), for the summary.
    """

    key: str
    units: list[dict]
    save: Callable[[dict, Any, "str | None"], None]
    finish: Callable[[], None] | None = None
    cell_params: dict = field(default_factory=dict)
    description: str = "prepare"
    done: int = 0


def has_prepare_stage(task_class: type) -> bool:
    """Whether a task class declares a prepare stage (both methods of the module doc)."""
    return callable(getattr(task_class, "prepare", None)) and callable(getattr(task_class, "prepare_unit", None))


def _params_key(params: dict) -> str:
    return json.dumps(params, sort_keys=True, default=str)


def plan_stages(task: str, cells, folder: Path) -> tuple[list[tuple[PrepareStage, dict]], dict[str, dict]]:
    """The stages of the pending ``cells`` of a study of ``task``, each with the task parameters its
    units run with, and, by each cell's parameters (:func:`cell_params_key`), the parameters its cells
    add. Raises whatever the task's ``prepare`` raises (a problem found before any work)."""
    from specframe.plugin import registry

    if not has_prepare_stage(registry.get("task", task)):
        return [], {}
    groups: dict[str, tuple[dict, list[str]]] = {}
    for cell in cells:
        params, sources = groups.setdefault(_params_key(dict(cell.params)), (dict(cell.params), []))
        if cell.mesh.source not in sources:
            sources.append(cell.mesh.source)
    stages, extra = [], {}
    folder.mkdir(parents=True, exist_ok=True)
    for key, (params, sources) in groups.items():
        stage = registry.create("task", task, **params).prepare(sources, folder)
        if stage is None:
            continue
        extra[key] = dict(stage.cell_params)
        if all(s.key != stage.key for s, _ in stages):
            stages.append((stage, params))
    return stages, extra


def cell_params_key(params: dict) -> str:
    """The key of :func:`plan_stages`'s second result for a cell's ``params``."""
    return _params_key(params)


def run_unit(job: dict[str, Any]) -> dict[str, Any]:
    """In a worker: ``prepare_unit`` of ``job["unit"]`` with the task built from ``job["params"]``.
    Returns ``{"value": ...}`` or ``{"error": "Type: message"}``; never raises for the task's failure."""
    from specframe._util.threads import blas_policy, blas_threads
    from specframe.plugin import registry
    from specframe.studies.cellenv import apply_worker_cache, cell_blas_threads, core_share

    try:
        if job.get("worker_cache", "shared") != "shared":
            apply_worker_cache(job["worker_cache"])
        limit = cell_blas_threads(core_share(job.get("core_share")))
        with blas_threads(limit), blas_policy(limit):
            task = registry.create("task", job["task"], **job["params"])
            return {"value": task.prepare_unit(job["unit"])}
    except Exception as exc:  # noqa: BLE001 - one unit's failure is reported, not the end of the study
        return {"error": f"{type(exc).__name__}: {exc}"}


@dataclass
class StageSummary:
    """What the prepare stages did: units computed now, already stored, failed; seconds."""

    ran: int = 0
    done: int = 0
    failed: list[str] = field(default_factory=list)
    seconds: float = 0.0


def run_stages(planned: list[tuple[PrepareStage, dict]], task: str, workers, start_pool, *, core_share,
               worker_cache: str, progress: bool, retries: int = 1, summary: StageSummary | None = None):
    """Run every unit of the ``planned`` stages (:func:`plan_stages`) on ``workers`` (module doc); return
    ``(workers, summary)``: the workers to go on with (a new pool when one broke) and what was done
    (``summary``, filled as the units finish, so that it holds what was done when the run is interrupted)."""
    from specframe.studies.cellenv import progress_bar
    from specframe.studies.executors import drive

    stages = [stage for stage, _ in planned]
    summary = summary if summary is not None else StageSummary()
    summary.done = sum(s.done for s in stages)
    start = time.perf_counter()
    queue = [(stage, unit, {"task": task, "params": params, "unit": unit, "core_share": core_share,
                            "worker_cache": worker_cache, "cell": f"prepare {stage.key} {i}"})
             for stage, params in planned for i, unit in enumerate(stage.units)]
    bar = progress_bar(len(queue), "prepare", progress)

    def finish(item, result) -> None:
        stage, unit, _ = item
        error = result.get("error")
        stage.save(unit, result.get("value"), error)
        summary.ran += 1
        if error:
            summary.failed.append(f"{stage.description}: {json.dumps(unit, default=str)}: {error}")
        bar.update(1)

    try:
        workers = drive(workers, start_pool, queue, run_unit, payload=lambda item: item[2], finish=finish,
                        died=lambda item, exc: {"error": f"the worker process died while preparing this unit "
                                                         f"({exc})"},
                        failed=lambda item, exc: {"error": f"the executor could not run this unit: "
                                                           f"{type(exc).__name__}: {exc}"},
                        retries=retries)
    finally:
        bar.close()
        for stage in stages:
            if stage.finish is not None:
                stage.finish()
        summary.seconds = time.perf_counter() - start
    return workers, summary
