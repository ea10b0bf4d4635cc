"""Fixtures of the specframe-signals tests (the project's tests/conftest.py is not an ancestor of this folder).

``meshes_dir`` locates the real test meshes exactly as the core suite does: ``SPECFRAME_TEST_MESHES``
or ``<project>/../shared/meshes``; tests using it are skipped when it is absent.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest


def shared_meshes_dir() -> Path | None:
    env = os.environ.get("SPECFRAME_TEST_MESHES")
    # this file: <project>/plugins/specframe-signals/tests/conftest.py → parents[4] = the project's parent
    path = Path(env) if env else Path(__file__).resolve().parents[4] / "shared" / "meshes"
    return path if path.is_dir() else None


@pytest.fixture(scope="session")
def meshes_dir() -> Path:
    """The folder of real test meshes; the test is skipped when it is absent."""
    path = shared_meshes_dir()
    if path is None:
        pytest.skip("real test meshes not found (set SPECFRAME_TEST_MESHES or provide ../shared/meshes)")
    return path


@pytest.fixture(autouse=True, scope="session")
def _private_cache_dir(tmp_path_factory):
    """Tests never touch the user's cache: SPECFRAME_CACHE points into the session's temp folder."""
    from specframe import cache

    old = os.environ.get("SPECFRAME_CACHE")
    os.environ["SPECFRAME_CACHE"] = str(tmp_path_factory.mktemp("specframe-signals-cache"))
    cache.reset_shared_cache()
    yield
    if old is None:
        os.environ.pop("SPECFRAME_CACHE", None)
    else:
        os.environ["SPECFRAME_CACHE"] = old
    cache.reset_shared_cache()


@pytest.fixture(autouse=True, scope="session")
def _one_blas_thread():
    """Dense LAPACK single-threaded: OpenBLAS's spinning threads are far slower on busy shared cores."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover
        yield
        return
    with threadpool_limits(limits=1, user_api="blas"):
        yield
