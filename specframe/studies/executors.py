"""Where cells run: in this process, on local processes, or on a Dask cluster.

Each executor is a :class:`concurrent.futures.Executor` (Dask's through
``distributed.Client.get_executor``), so the runner has one code path for all three. Workers get
plain data (:func:`specframe.studies.grid.payload`) and return plain data (a record).

Local worker processes never outlive the process that started them: a ``spawn`` worker waits for
its next cell on a pipe whose write end it holds itself, so without help a ``kill -9`` of the
driver would leave the workers (reparented to PID 1) and the multiprocessing resource tracker
(which exits only when every holder of its pipe has closed it: the driver *and* the workers)
blocked forever. Each worker therefore asks the kernel for ``SIGKILL`` when its parent dies
(Linux ``prctl(PR_SET_PDEATHSIG)``), and also runs a watchdog thread that exits the process as
soon as its parent process id changes (every other platform, and the moment between the spawn
and the ``prctl`` call). Once the workers are gone, the tracker sees the end of its pipe and exits.

Ctrl-C reaches the driver and its workers together (one process group). A worker running a cell
is interrupted (the cell's future gets the ``KeyboardInterrupt``); an idle worker, waiting for its
next cell, ignores it: the driver stops the pool, and a worker interrupted in that wait would only
print a traceback of the pool's internals.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable

from specframe.errors import ParameterError
from specframe.studies.config import EXECUTORS


class SerialExecutor(cf.Executor):
    """Runs each call at ``submit``, in this process (for debugging, and for plugins registered at
    run time, which other processes do not see)."""

    def submit(self, fn: Callable, /, *args: Any, **kwargs: Any) -> cf.Future:
        """Run ``fn(*args, **kwargs)`` now: a finished future holding its result or its exception."""
        future: cf.Future = cf.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - handed to the caller through the future
            if isinstance(exc, KeyboardInterrupt):
                raise
            future.set_exception(exc)
        return future


@dataclass
class Workers:
    """An executor, how many cells it runs at once, and how to describe and close it."""

    executor: cf.Executor
    slots: int
    description: str
    in_process: bool = False
    client: Any = None

    def close(self, *, cancel: bool = False) -> None:
        if self.client is not None:  # Dask's executor has no cancel_futures: cancel through the client
            self.executor.shutdown(wait=not cancel)
            self.client.close()
        else:
            self.executor.shutdown(wait=not cancel, cancel_futures=cancel)


def available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


#: ``prctl`` option: the signal a process gets when its parent dies (linux/prctl.h).
_PR_SET_PDEATHSIG = 1
#: Seconds between two looks of a worker's watchdog at its parent process id.
WATCHDOG_SECONDS = 0.5


def _parent_death_signal(signum: int = signal.SIGKILL) -> bool:
    """Ask Linux to send ``signum`` to this process when its parent dies; False where unavailable.

    The kernel sends it when the *thread* that started this process ends: the runner submits every
    cell, and so starts every worker, from the thread that runs the study, which outlives the pool.
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(ctypes.c_int(_PR_SET_PDEATHSIG), ctypes.c_ulong(int(signum)), ctypes.c_ulong(0),
                          ctypes.c_ulong(0), ctypes.c_ulong(0)) == 0
    except (OSError, AttributeError, TypeError):  # no libc, no prctl
        return False


def _watch_parent(parent: int, interval: float) -> None:
    while os.getppid() == parent:
        time.sleep(interval)
    os._exit(1)  # the driver is gone: nobody will read this worker's results


#: True while this worker process runs a cell (read by its SIGINT handler).
_running = False


def _interrupt_if_running(signum, frame) -> None:
    if _running:
        raise KeyboardInterrupt
    # idle: Ctrl-C is the driver's to handle


def run_in_worker(fn: Callable[..., Any], *args: Any) -> Any:
    """``fn(*args)``, marked as running, so that Ctrl-C interrupts the cell and not an idle worker."""
    global _running
    _running = True
    try:
        return fn(*args)
    finally:
        _running = False


def exit_with_parent(parent: int, interval: float = WATCHDOG_SECONDS) -> None:
    """Make this process exit when the process ``parent`` (its parent) dies (the module doc).

    The initializer of every local worker process (it also installs the Ctrl-C rule of the module
    doc); never raises (an initializer that raises breaks the whole pool).
    """
    try:
        signal.signal(signal.SIGINT, _interrupt_if_running)
        _parent_death_signal()
        if os.getppid() != parent:  # the parent died before the kernel was asked
            os._exit(1)
        threading.Thread(target=_watch_parent, args=(parent, interval), name="specframe-parent-watchdog",
                         daemon=True).start()
    except Exception:  # noqa: BLE001 - a worker without a watchdog still runs its cells
        pass


def _processes(jobs: int | None) -> Workers:
    jobs = jobs or available_cores()
    # spawn: a fresh interpreter per worker (no inherited threads or locks from this process).
    context = multiprocessing.get_context("spawn")
    pool = cf.ProcessPoolExecutor(max_workers=jobs, mp_context=context, initializer=exit_with_parent,
                                  initargs=(os.getpid(),))
    return Workers(pool, jobs, f"{jobs} local process{'es' if jobs != 1 else ''}")


def _dask(scheduler: str | None, jobs: int | None, connect_timeout: float) -> Workers:
    try:
        from distributed import Client
    except ImportError:
        raise ParameterError("the dask executor needs the dask and distributed packages: "
                             "pip install 'specframe[dask]' (on the workers too)") from None
    if not scheduler:
        raise ParameterError("--executor dask needs --scheduler ADDRESS (e.g. tcp://10.0.0.5:8786): start a "
                             "scheduler with `dask scheduler` and workers with `dask worker ADDRESS`")
    try:
        client = Client(scheduler, timeout=f"{connect_timeout}s", set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise ParameterError(f"cannot reach the Dask scheduler at {scheduler!r}: {exc}; check the address and "
                             "that `dask scheduler` is running there") from None
    threads = sum(client.nthreads().values())
    if threads == 0:
        client.close()
        raise ParameterError(f"the Dask scheduler at {scheduler!r} has no workers; start some with "
                             f"`dask worker {scheduler}`")
    missing = [w for w, ok in client.run(_has_specframe).items() if not ok]
    if missing:
        client.close()
        raise ParameterError(f"specframe is not installed on the Dask worker(s) {', '.join(missing)}; install it "
                             "(and the plugins the study uses) in every worker's environment")
    slots = min(jobs, threads) if jobs else threads
    workers = len(client.nthreads())
    return Workers(client.get_executor(pure=False), slots,
                   f"Dask at {scheduler} ({workers} worker{'s' if workers != 1 else ''}, {threads} threads)",
                   client=client)


def _has_specframe() -> bool:
    import importlib.util

    return importlib.util.find_spec("specframe") is not None


def check_jobs(jobs) -> None:
    """``None`` (the default) or an integer ≥ 1."""
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise ParameterError(f"jobs must be an integer ≥ 1 (local processes, or Dask cells at once), got {jobs!r}")


def start_workers(executor: str, *, jobs: int | None = None, scheduler: str | None = None,
                  connect_timeout: float = 20.0) -> Workers:
    """The :class:`Workers` of ``executor`` (``serial``, ``processes`` or ``dask``; ``connect_timeout``:
    seconds to wait for the Dask scheduler)."""
    check_jobs(jobs)
    if executor == "serial":
        return Workers(SerialExecutor(), 1, "this process", in_process=True)
    if executor == "processes":
        return _processes(jobs)
    if executor == "dask":
        return _dask(scheduler, jobs, connect_timeout)
    raise ParameterError(f"unknown executor {executor!r}; choose one of {', '.join(EXECUTORS)}")


def drive(workers: Workers, start_pool: Callable[[], Workers], items: list, run: Callable[[dict], Any], *,
          payload: Callable[[Any], dict], finish: Callable[[Any, Any], None],
          died: Callable[[Any, BaseException], Any], failed: Callable[[Any, BaseException], Any],
          retries: int) -> Workers:
    """Run ``run(payload(item))`` on ``workers`` for every item, in the list's order, at most
    ``2 × slots`` at a time, and call ``finish(item, result)`` as each one ends.

    A worker that dies breaks its whole pool: ``start_pool`` replaces it and the items in flight are
    submitted again, each at most ``retries`` times (counted by its payload's ``"cell"``); past that its
    result is ``died(item, exc)``. An executor that cannot run an item gives ``failed(item, exc)``. On any
    exception (Ctrl-C included) the pool is cancelled and the exception goes on. Returns the workers to go
    on with (a new pool when one broke).
    """
    from concurrent.futures.process import BrokenProcessPool

    queue = list(reversed(items))  # pop() from the end: the list's order
    in_flight: dict[cf.Future, Any] = {}
    breaks: dict[str, int] = {}
    try:
        while queue or in_flight:
            while queue and len(in_flight) < 2 * workers.slots:
                item = queue.pop()
                in_flight[workers.executor.submit(run_in_worker, run, payload(item))] = item
            done, _ = cf.wait(in_flight, return_when=cf.FIRST_COMPLETED)
            broken = False
            for future in done:
                item = in_flight.pop(future)
                try:
                    result = future.result()
                except BrokenProcessPool as exc:
                    broken = True
                    key = payload(item)["cell"]
                    breaks[key] = breaks.get(key, 0) + 1
                    if breaks[key] <= retries:
                        queue.append(item)
                        continue
                    result = died(item, exc)
                except Exception as exc:  # noqa: BLE001 - the executor failed, not the task
                    result = failed(item, exc)
                finish(item, result)
            if broken:  # the rest of the pool is gone too
                queue.extend(in_flight.values())
                in_flight.clear()
                workers.close(cancel=True)
                workers = start_pool()
    except BaseException:
        workers.close(cancel=True)
        raise
    return workers
