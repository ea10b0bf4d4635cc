"""Parameter checks shared by the signals: each raises ParameterError naming the parameter and the allowed range.

They validate without converting: the caller stores the original argument unchanged (scikit-learn style).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from specframe.errors import ParameterError
from specframe.interfaces import NAME_PATTERN, Laplacian


def check_bool(value: Any, name: str) -> None:
    if not isinstance(value, (bool, np.bool_)):
        raise ParameterError(f"{name} must be True or False, got {value!r}")


def check_int(value: Any, name: str, minimum: int, maximum: int | None = None) -> None:
    """An integer (not a bool) in ``[minimum, maximum]``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ParameterError(f"{name} must be an integer, got {value!r} of type {type(value).__name__}")
    if value < minimum or (maximum is not None and value > maximum):
        upper = "" if maximum is None else f" and at most {maximum}"
        raise ParameterError(f"{name} must be at least {minimum}{upper}, got {value!r}")


def check_positive(value: Any, name: str) -> None:
    """A finite real number > 0."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"{name} must be a positive number, got {value!r} of type {type(value).__name__}")
    if not (math.isfinite(float(value)) and float(value) > 0):
        raise ParameterError(f"{name} must be a finite number > 0, got {value!r}")


def check_choice(value: Any, name: str, choices: Sequence[Any]) -> None:
    if not any(value is c or (isinstance(value, str) and value == c) for c in choices):
        shown = ", ".join(repr(c) for c in choices)
        raise ParameterError(f"{name} must be one of {shown}, got {value!r}")


def check_laplacian(value: Any, name: str = "laplacian") -> None:
    """A Laplacian registry name (``[a-z][a-z0-9_]*``) or a :class:`~specframe.interfaces.Laplacian` instance."""
    if isinstance(value, Laplacian):
        return
    if not isinstance(value, str) or not NAME_PATTERN.match(value):
        raise ParameterError(
            f"{name} must be a Laplacian registry name such as 'cotangent' or 'robust' (pattern "
            f"{NAME_PATTERN.pattern}), or a specframe.interfaces.Laplacian instance; got {value!r}"
        )


def as_times(value: Any, name: str) -> np.ndarray:
    """A non-empty 1-D sequence (list, tuple, array) of finite positive numbers, as a float64 copy."""
    if isinstance(value, (str, bytes)) or np.ndim(value) != 1:
        raise ParameterError(f"{name} must be a 1-D sequence of positive numbers, got {value!r}")
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must contain numbers only, got {value!r}") from None
    if arr.size == 0:
        raise ParameterError(f"{name} must not be empty")
    if not (np.all(np.isfinite(arr)) and np.all(arr > 0)):
        raise ParameterError(f"{name} must all be finite and > 0, got {value!r}")
    return arr


def check_time_or_times(value: Any, name: str) -> None:
    """``None``, one positive number, or a non-empty 1-D sequence of positive numbers."""
    if value is None:
        return
    if np.ndim(value) == 0 and not isinstance(value, (str, bytes)):
        check_positive(value, name)
        return
    as_times(value, name)


def check_source(source: int, n: int) -> int:
    """The source vertex must exist on this mesh (checked at compute time)."""
    if not 0 <= int(source) < n:
        raise ParameterError(f"source vertex {source} is out of range for a mesh of {n} vertices (valid 0..{n - 1})")
    return int(source)
