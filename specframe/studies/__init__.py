"""Studies: config-driven comparisons of pipelines on many meshes (``specframe compare``).

A study file (TOML) names a task, meshes, pipelines, sweeps and repeats
(:mod:`~specframe.studies.config`); its grid of cells (:mod:`~specframe.studies.grid`) runs on an
executor (:mod:`~specframe.studies.executors`: serial, local processes, Dask) through
:mod:`~specframe.studies.runner`, which appends every finished cell to a crash-safe store
(:mod:`~specframe.studies.store`), after the per-mesh work a task may share between its cells
(:mod:`~specframe.studies.prepare`); :mod:`~specframe.studies.report` turns the records into CSV and
Markdown tables, PNG plots and one HTML page.

    >>> from specframe.studies import load_study, run_study
    >>> study = load_study("examples/compression.toml")          # doctest: +SKIP
    >>> run_study(study, "results/compression").line()            # doctest: +SKIP
"""

from specframe.studies.config import MeshRef, PipelineSpec, RunOptions, Study, StudyConfigError, load_study, parse_study
from specframe.studies.grid import Cell, expand
from specframe.studies.prepare import PrepareStage
from specframe.studies.runner import RunSummary, run_cell, run_study
from specframe.studies.store import ResultsStore, StoreError

__all__ = [
    "Cell", "MeshRef", "PipelineSpec", "PrepareStage", "ResultsStore", "RunOptions", "RunSummary", "StoreError", "Study",
    "StudyConfigError", "expand", "load_study", "parse_study", "run_cell", "run_study",
]
