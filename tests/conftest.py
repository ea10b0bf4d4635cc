"""Shared pytest fixtures of the specframe test suite."""

from __future__ import annotations

import os
from pathlib import Path

import pytest


def shared_meshes_dir() -> Path | None:
    """The folder of real test meshes, or ``None`` when it is absent.

    ``SPECFRAME_TEST_MESHES`` overrides the default ``<project>/../shared/meshes``.
    """
    env = os.environ.get("SPECFRAME_TEST_MESHES")
    path = Path(env) if env else Path(__file__).resolve().parents[2] / "shared" / "meshes"
    return path if path.is_dir() else None


@pytest.fixture(scope="session")
def meshes_dir() -> Path:
    """The folder of real test meshes; the test is skipped when it is absent."""
    path = shared_meshes_dir()
    if path is None:
        pytest.skip("real test meshes not found (set SPECFRAME_TEST_MESHES or provide ../shared/meshes)")
    return path


@pytest.fixture(scope="session")
def shared_mesh(meshes_dir):
    """A loader ``shared_mesh(name) -> (V, F)`` of the real meshes; skips when a file is missing."""
    import numpy as np
    import trimesh

    cache: dict[str, tuple] = {}

    def load(name: str):
        if name not in cache:
            path = meshes_dir / name
            if not path.is_file():
                pytest.skip(f"test mesh {name} not found in {meshes_dir}")
            m = trimesh.load(path, process=False, force="mesh")
            cache[name] = (np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64))
        return cache[name]

    return load


@pytest.fixture(autouse=True, scope="session")
def _private_cache_dir(tmp_path_factory):
    """Tests never touch the user's cache: SPECFRAME_CACHE points into the session's temp folder."""
    from specframe import cache

    old = os.environ.get("SPECFRAME_CACHE")
    os.environ["SPECFRAME_CACHE"] = str(tmp_path_factory.mktemp("specframe-cache"))
    cache.reset_shared_cache()
    yield
    if old is None:
        os.environ.pop("SPECFRAME_CACHE", None)
    else:
        os.environ["SPECFRAME_CACHE"] = old
    cache.reset_shared_cache()
