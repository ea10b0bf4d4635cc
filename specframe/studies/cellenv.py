"""Where a study's unit of work runs: its cache folder, its share of the machine's cores, its BLAS threads
and the progress bar that counts the units.

Shared by the runner (:mod:`.runner`, one unit = one cell) and the prepare stage (:mod:`.prepare`, one
unit = one mesh's shared work), so that both run under the same policy.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from specframe.studies.executors import available_cores


def apply_worker_cache(policy: str) -> None:
    """``local``: a cache folder of this machine's own; ``off``: no disk cache (set before first use)."""
    import tempfile

    if policy == "local":
        os.environ["SPECFRAME_CACHE"] = str(Path(tempfile.gettempdir()) / f"specframe-cache-{os.getuid()}")
    elif policy == "off":
        os.environ["SPECFRAME_NO_CACHE"] = "1"


def core_share(setting: "int | str | None") -> int | None:
    """A cell's share of its machine's cores: a number, ``None`` (the machine is its own), or
    ``"per_worker"``: this machine's cores over the cells this Dask worker runs at once."""
    if setting != "per_worker":
        return setting
    try:
        from distributed import get_worker

        threads = get_worker().state.nthreads
    except (ImportError, ValueError, AttributeError):
        return 1
    return max(1, available_cores() // max(1, threads))


def cell_blas_threads(share: int | None) -> int | None:
    """The BLAS threads of a whole cell: the library's policy (:mod:`specframe._util.threads`; one by
    default), never above the cell's share of the cores. The same in every executor by default, so a
    cell's metrics do not depend on where it ran."""
    from specframe._util.threads import policy_blas_threads

    policy = policy_blas_threads()
    if share is None:
        return policy
    return share if policy is None else min(policy, share)


def progress_bar(total: int, desc: str, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="cell", file=sys.stderr, disable=None if enabled else True,
                dynamic_ncols=True)
