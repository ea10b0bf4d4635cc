"""Validation of solver inputs and parameters (every problem is a :class:`ParameterError` that says
what is wrong and how to fix it)."""

from __future__ import annotations

import math
import numbers

import numpy as np

from specframe.errors import ParameterError

#: Dtypes accepted for the correlations ``Aᵀ W R`` (least squares is always float64).
CORRELATION_DTYPES = (np.dtype(np.float64), np.dtype(np.float32))


def correlation_dtype(value, owner: str) -> np.dtype:
    """``value`` as a numpy float dtype (float64 or float32), or a ParameterError."""
    try:
        dtype = np.dtype(value)
    except TypeError:
        dtype = None
    if dtype not in CORRELATION_DTYPES:
        raise ParameterError(
            f"{owner}: correlation_dtype must be float64 or float32 (e.g. 'float32' or numpy.float32), "
            f"got {value!r}; least squares always runs in float64"
        )
    return dtype


def signal(Y, n: int, owner: str) -> tuple[np.ndarray, bool]:
    """``Y`` as a float64 ``(n, c)`` array (not copied when already so) and whether it was 1-D.

    Finiteness is checked by :func:`finite_on_rows` (unobserved rows may hold NaN)."""
    arr = np.asarray(Y)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise ParameterError(f"{owner}: Y must be a real numeric array of shape (n,) or (n, c), got dtype {arr.dtype}")
    if arr.ndim not in (1, 2):
        raise ParameterError(f"{owner}: Y must have shape (n,) or (n, c), got {arr.shape}")
    if arr.shape[0] != n:
        raise ParameterError(
            f"{owner}: Y has {arr.shape[0]} rows but the dictionary has {n} (one row per vertex; the atoms "
            "are the dictionary's columns)"
        )
    if arr.ndim == 2 and arr.shape[1] < 1:
        raise ParameterError(f"{owner}: Y of shape {arr.shape} has no channel")
    arr = np.asarray(arr, dtype=np.float64)
    one_d = arr.ndim == 1
    return arr.reshape(n, -1), one_d


def finite_on_rows(Y: np.ndarray, rows: np.ndarray | None, owner: str) -> None:
    """Every value of ``Y`` on the observed ``rows`` (all rows when ``None``) must be finite; the other
    rows are ignored (an inpainting problem may mark its unknown values with NaN)."""
    Yr = Y if rows is None else Y[rows]
    bad = ~np.isfinite(Yr)
    if bad.any():
        i, c = np.argwhere(bad)[0]
        row = int(i) if rows is None else int(rows[i])
        raise ParameterError(
            f"{owner}: Y holds {int(bad.sum())} NaN or infinite values on the rows it is fitted on (the first at "
            f"row {row}, channel {int(c)}); mark unknown rows by leaving them out of rows= instead"
        )


def rows(value, n: int, owner: str) -> np.ndarray | None:
    """``rows`` as sorted distinct int64 indices in ``[0, n)``, or ``None`` for all rows."""
    if value is None:
        return None
    arr = np.asarray(value)
    if arr.dtype == bool:
        if arr.shape != (n,):
            raise ParameterError(f"{owner}: a boolean rows mask must have shape ({n},) (one entry per row), "
                                 f"got {arr.shape}")
        idx = np.flatnonzero(arr)
    elif np.issubdtype(arr.dtype, np.integer) and arr.ndim == 1:
        idx = arr.astype(np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= n):
            bad = idx[(idx < 0) | (idx >= n)][0]
            raise ParameterError(f"{owner}: rows holds the index {int(bad)}, outside [0, {n}) "
                                 "(negative indices are not accepted)")
        uniq = np.unique(idx)
        if uniq.size != idx.size:
            raise ParameterError(f"{owner}: rows holds {idx.size - uniq.size} repeated indices; each observed row "
                                 "must appear once")
        idx = uniq
    else:
        raise ParameterError(f"{owner}: rows must be a 1-D integer index array or a boolean mask of shape ({n},), "
                             f"got dtype {arr.dtype} and shape {arr.shape}")
    if idx.size == 0:
        raise ParameterError(f"{owner}: rows selects no row; give at least one observed row")
    return idx


def n_atoms(value, m: int, n_rows: int, owner: str) -> int | None:
    """Validate ``n_atoms`` against the ``m`` atoms and the ``n_rows`` observed rows."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ParameterError(f"{owner}: n_atoms must be a positive integer or None, got {value!r}")
    k = int(value)
    if k < 1:
        raise ParameterError(f"{owner}: n_atoms must be at least 1, got {k} (use n_atoms=None with tol= to stop "
                             "by the residual only)")
    if k > m:
        raise ParameterError(f"{owner}: n_atoms={k} asks for more atoms than the dictionary has ({m} atoms, its "
                             f"columns); use n_atoms <= {m}")
    if k > n_rows:
        raise ParameterError(
            f"{owner}: n_atoms={k} exceeds the {n_rows} observed rows: more than {n_rows} atoms are linearly "
            f"dependent on {n_rows} rows, so a least-squares fit cannot use them all; use n_atoms <= {n_rows}"
        )
    return k


def tol(value, owner: str) -> float | None:
    """Validate the relative residual tolerance ``tol`` (``None`` or a finite number ``>= 0``)."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(float(value)) \
            or float(value) < 0:
        raise ParameterError(
            f"{owner}: tol must be a finite number >= 0 or None (the relative residual ||R|| / ||Y|| at which to "
            f"stop), got {value!r}"
        )
    return float(value)


def default_n_atoms(m: int, n_rows: int) -> int:
    """The number of atoms used when neither ``n_atoms`` nor ``tol`` is given: 10% of the observed rows
    (at least 1, at most the number of atoms)."""
    return max(1, min(m, n_rows // 10))
