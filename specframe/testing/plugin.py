"""A pytest plugin with the ``conformance`` fixture.

Enable it with ``pytest_plugins = ["specframe.testing.plugin"]`` in a top-level ``conftest.py`` (or
``-p specframe.testing.plugin``). Then::

    def test_my_signal(conformance):
        conformance(MySignal(scale=2.0))                    # every applicable check
        conformance.check(MySignal(), "check_clone")        # one check by name
        meshes = conformance.tiny_meshes()                  # the meshes the checks use

A failure fails the test with the conformance message only (no traceback into the checks).
"""

from __future__ import annotations

from typing import Any

import pytest

from ..errors import ConformanceError
from . import check_component, iter_checks, tiny_meshes
from .checks import as_instance


class Conformance:
    """The object the ``conformance`` fixture gives: runs checks, fails the test on a violation."""

    tiny_meshes = staticmethod(tiny_meshes)

    def __call__(self, component: Any, *, kind: str | None = None) -> list[str]:
        """Run every applicable check (see :func:`specframe.testing.check_component`)."""
        try:
            return check_component(component, kind=kind)
        except ConformanceError as exc:
            message = str(exc)
        pytest.fail(message, pytrace=False)  # outside the except: no chained traceback

    def check(self, component: Any, name: str, *, kind: str | None = None) -> None:
        """Run the single check ``name`` on ``component``."""
        try:
            component = as_instance(component)
            available = dict(iter_checks(component, kind=kind))
            if name not in available:
                raise ConformanceError(f"{name!r} is not a check that applies to {component!r}; applicable: "
                                       f"{', '.join(available)}")
            available[name](component)
            return
        except ConformanceError as exc:
            message = str(exc)
        pytest.fail(message, pytrace=False)

    def names(self, component: Any, *, kind: str | None = None) -> list[str]:
        """Names of the checks that apply to ``component``."""
        return [name for name, _ in iter_checks(component, kind=kind)]


@pytest.fixture
def conformance() -> Conformance:
    """Run specframe's conformance checks on a component: ``conformance(MyComponent())``."""
    return Conformance()
