"""Choosing vertices: random unknown sets, vertex files, balls and the command line's region specs.

Conventions
-----------
* A *region* is an ``(n,) bool`` mask over the mesh's vertices, ``True`` = in the region. What it
  means is up to the caller; for inpainting (chapter 4 of the method, §4.5.1: "we randomly label
  20%–50% vertices as missing") :func:`random_unknown` gives ``True`` = unknown, and the known mask of
  :mod:`specframe.tasks.baselines` is its negation.
* Vertex ids are 0-based everywhere (files included).
* Distances are in the mesh's units: Euclidean in space, or geodesic along the surface by the heat
  method (:func:`specframe.geodesic.heat_geodesics`, Crane et al. 2013).

Region specs (:func:`parse_region`, for the command line)
---------------------------------------------------------
``ids:3,17,42``
    those vertices;
``file:PATH``
    the vertices listed in a file, or a 0/1 mask (see :func:`read_vertex_file`);
``ball:VERTEX:RADIUS``
    vertices within Euclidean distance ``RADIUS`` of vertex ``VERTEX``;
``geodesic:VERTEX:RADIUS``
    vertices within geodesic (heat-method) distance ``RADIUS`` of vertex ``VERTEX``;
``point:X,Y,Z:RADIUS``
    vertices within Euclidean distance ``RADIUS`` of the point ``(X, Y, Z)``.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from ..errors import ParameterError

if TYPE_CHECKING:  # pragma: no cover
    from ..mesh import Mesh

__all__ = [
    "METRICS",
    "REGION_FORMS",
    "random_unknown",
    "read_vertex_file",
    "ball",
    "parse_region",
    "describe_region",
]

#: Accepted values of the ``metric`` parameter of :func:`ball`.
METRICS: tuple[str, ...] = ("euclidean", "geodesic")

#: The accepted region specs, for messages and ``--help``.
REGION_FORMS: tuple[str, ...] = (
    "ids:3,17,42",
    "file:PATH",
    "ball:VERTEX:RADIUS",
    "geodesic:VERTEX:RADIUS",
    "point:X,Y,Z:RADIUS",
)


def _forms() -> str:
    return ", ".join(REGION_FORMS)


def _count(n, what: str = "n") -> int:
    if isinstance(n, (bool, np.bool_)):
        raise ParameterError(f"{what} must be a positive integer, got {n!r}")
    try:
        value = int(n)
    except (TypeError, ValueError):
        raise ParameterError(f"{what} must be a positive integer, got {n!r}") from None
    if value != n or value < 1:
        raise ParameterError(f"{what} must be a positive integer, got {n!r}")
    return value


# --- random sets ----------------------------------------------------------------------------------


def random_unknown(n: int, ratio: float, seed=0) -> np.ndarray:
    """A random set of ``round(ratio · n)`` vertices, as an ``(n,) bool`` mask (True = unknown).

    Parameters
    ----------
    n : int
        Number of vertices (≥ 1).
    ratio : float
        Fraction of unknown vertices, in the open interval ``(0, 1)``.
    seed : int, numpy Generator or None
        Passed to ``numpy.random.default_rng``; the same seed gives the same set.

    The count is exactly ``round(ratio · n)`` (Python's round half to even), chosen uniformly
    without replacement.
    """
    n = _count(n)
    try:
        r = float(ratio)
    except (TypeError, ValueError):
        raise ParameterError(f"ratio must be a number in (0, 1), got {ratio!r}") from None
    if not (0.0 < r < 1.0):
        raise ParameterError(
            f"ratio must lie strictly between 0 and 1 (the fraction of unknown vertices), got {ratio!r}")
    k = int(round(r * n))
    rng = np.random.default_rng(seed)
    mask = np.zeros(n, dtype=bool)
    mask[rng.choice(n, size=k, replace=False)] = True
    return mask


# --- vertex files ---------------------------------------------------------------------------------

_SPLIT = re.compile(r"[\s,]+")


def read_vertex_file(path: str | os.PathLike, n: int) -> np.ndarray:
    """The vertices named in a text file, as an ``(n,) bool`` mask (True = named / 1).

    Two formats are read:

    * **ids**: 0-based vertex indices separated by whitespace and/or commas, any number per line;
      ``#`` starts a comment to the end of the line; repeated ids are allowed.
    * **0/1 mask**: one ``0`` or ``1`` per line for every vertex, in vertex order.

    Detection rule: the file is a mask when it holds exactly ``n`` tokens, all of them ``0`` or
    ``1``, and its first non-blank, non-comment line is a single token; otherwise it is a list of
    ids. (So for a mesh of ``n`` vertices, ``n`` lines of 0/1 are always a mask; write ids on one line,
    e.g. ``0 1``, to list vertices 0 and 1 of a 2-vertex mesh.) A file of one 0/1 per line with more
    than two but not ``n`` entries is refused as a mask of the wrong length.

    Raises
    ------
    ParameterError
        Missing or unreadable file, no ids, a token that is not an integer, an id outside
        ``0..n-1`` — naming the file and line and the fix.
    """
    n = _count(n)
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise ParameterError(
            f"{p}: no such vertex file (give a text file of 0-based vertex ids or a 0/1 mask)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError(f"{p}: cannot read the vertex file ({exc})") from None
    tokens: list[str] = []
    lines: list[int] = []
    first_line_tokens: int | None = None
    single_per_line = True
    for number, raw in enumerate(text.splitlines(), start=1):
        body = raw.split("#", 1)[0]
        items = [t for t in _SPLIT.split(body) if t]
        if not items:
            continue
        if first_line_tokens is None:
            first_line_tokens = len(items)
        single_per_line &= len(items) == 1
        tokens.extend(items)
        lines.extend([number] * len(items))
    if not tokens:
        raise ParameterError(f"{p}: the vertex file lists no vertex (only blank lines or # comments); "
                             "write 0-based vertex ids separated by spaces, commas or newlines")
    binary = all(t in ("0", "1") for t in tokens)
    if binary and len(tokens) == n and first_line_tokens == 1:
        return np.array([t == "1" for t in tokens], dtype=bool)
    if binary and single_per_line and len(tokens) > 2:
        raise ParameterError(
            f"{p}: looks like a 0/1 mask (one 0 or 1 per line) but has {len(tokens)} entries for a mesh of "
            f"{n} vertices; a mask needs exactly one line per vertex (or list vertex ids instead)"
        )
    ids = np.empty(len(tokens), dtype=np.int64)
    for i, (token, line) in enumerate(zip(tokens, lines)):
        try:
            ids[i] = int(token, 10)
        except ValueError:
            raise ParameterError(
                f"{p}:{line}: {token!r} is not an integer vertex id; the file must hold 0-based vertex ids "
                "separated by spaces, commas or newlines (# starts a comment), or one 0/1 per line for "
                "every vertex"
            ) from None
    bad = np.flatnonzero((ids < 0) | (ids >= n))
    if bad.size:
        i = int(bad[0])
        hint = ""
        if ids.min() >= 1 and ids.max() == n:
            hint = "; the ids look 1-based: subtract 1 from every id"
        raise ParameterError(
            f"{p}:{lines[i]}: vertex id {int(ids[i])} is outside the mesh's {n} vertices (valid 0..{n - 1}, "
            f"0-based; {bad.size} such ids){hint}"
        )
    mask = np.zeros(n, dtype=bool)
    mask[ids] = True
    return mask


# --- balls ----------------------------------------------------------------------------------------


def _centre(mesh: "Mesh", centre) -> tuple[int | None, np.ndarray | None]:
    """``(vertex, None)`` for a vertex index, ``(None, point)`` for a (3,) point."""
    n = mesh.n_vertices
    if isinstance(centre, (bool, np.bool_)):
        raise ParameterError(f"centre must be a vertex index or a point (x, y, z), got {centre!r}")
    if isinstance(centre, (int, np.integer)):
        v = int(centre)
        if not 0 <= v < n:
            raise ParameterError(f"centre vertex {v} is outside the mesh's {n} vertices (valid 0..{n - 1})")
        return v, None
    try:
        point = np.asarray(centre, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"centre must be a vertex index or a point (x, y, z), got {centre!r}") from None
    if point.shape != (3,) or not np.all(np.isfinite(point)):
        raise ParameterError(f"centre must be a vertex index or a finite point of shape (3,), got {centre!r}")
    return None, point


def _radius(radius) -> float:
    try:
        r = float(radius)
    except (TypeError, ValueError):
        raise ParameterError(f"radius must be a non-negative number (mesh units), got {radius!r}") from None
    if not (np.isfinite(r) and r >= 0):
        raise ParameterError(f"radius must be a non-negative finite number (mesh units), got {radius!r}")
    return r


def ball(mesh: "Mesh", centre, radius: float, *, metric: str = "euclidean") -> np.ndarray:
    """The vertices within ``radius`` of ``centre``, as an ``(n,) bool`` mask.

    Parameters
    ----------
    mesh : Mesh
    centre : int or (3,) array_like
        A vertex index or a point in space.
    radius : float
        In the mesh's units; ``distance ≤ radius`` is inside (so a vertex centre is always inside).
    metric : {"euclidean", "geodesic"}
        ``"euclidean"``: straight-line distance from the centre (vertex or point); ``"geodesic"``:
        heat-method distance along the surface from the centre vertex, or from the vertex nearest
        to a point centre (other components are outside).

    The region grows with the radius (nested balls).
    """
    if metric not in METRICS:
        raise ParameterError(f"metric must be one of {', '.join(METRICS)}, got {metric!r}")
    vertex, point = _centre(mesh, centre)
    r = _radius(radius)
    V = mesh.vertices
    if metric == "euclidean":
        origin = V[vertex] if vertex is not None else point
        return np.linalg.norm(V - origin, axis=1) <= r
    if vertex is None:
        vertex = int(np.argmin(np.linalg.norm(V - point, axis=1)))
    from ..geodesic import heat_geodesics

    return heat_geodesics(mesh, vertex) <= r


# --- region specs ---------------------------------------------------------------------------------


def _spec_error(spec: str, why: str) -> ParameterError:
    return ParameterError(f"region {spec!r}: {why}; accepted forms: {_forms()}")


def _spec_int(spec: str, text: str, what: str) -> int:
    try:
        return int(text.strip(), 10)
    except ValueError:
        raise _spec_error(spec, f"{what} {text!r} is not an integer") from None


def _spec_float(spec: str, text: str, what: str) -> float:
    try:
        value = float(text.strip())
    except ValueError:
        raise _spec_error(spec, f"{what} {text!r} is not a number") from None
    if not np.isfinite(value):
        raise _spec_error(spec, f"{what} {text!r} is not finite")
    return value


def parse_region(spec: str, mesh: "Mesh") -> np.ndarray:
    """The region named by a command-line spec, as an ``(n,) bool`` mask.

    Accepted forms (see the module notes): ``ids:3,17,42``, ``file:PATH``, ``ball:VERTEX:RADIUS``
    (Euclidean), ``geodesic:VERTEX:RADIUS`` (heat method), ``point:X,Y,Z:RADIUS`` (Euclidean from a
    point). Radii are in the mesh's units.

    Raises
    ------
    ParameterError
        An unknown form, a malformed or out-of-range value, or a region that selects no vertex; the
        message lists the accepted forms.
    """
    if not isinstance(spec, str):
        raise ParameterError(f"a region spec must be a string, got {spec!r}; accepted forms: {_forms()}")
    n = mesh.n_vertices
    kind, sep, body = spec.partition(":")
    kind = kind.strip().lower()
    if not sep or not body.strip():
        raise _spec_error(spec, "expected KIND:VALUE")
    if kind == "ids":
        items = [t for t in _SPLIT.split(body.strip()) if t]
        ids = np.array([_spec_int(spec, t, "vertex id") for t in items], dtype=np.int64)
        bad = ids[(ids < 0) | (ids >= n)]
        if bad.size:
            raise _spec_error(spec, f"vertex id {int(bad[0])} is outside the mesh's {n} vertices (valid 0..{n - 1})")
        mask = np.zeros(n, dtype=bool)
        mask[ids] = True
    elif kind == "file":
        mask = read_vertex_file(body.strip(), n)
    elif kind in ("ball", "geodesic"):
        parts = body.split(":")
        if len(parts) != 2:
            raise _spec_error(spec, f"expected {kind}:VERTEX:RADIUS")
        vertex = _spec_int(spec, parts[0], "vertex")
        if not 0 <= vertex < n:
            raise _spec_error(spec, f"vertex {vertex} is outside the mesh's {n} vertices (valid 0..{n - 1})")
        radius = _spec_float(spec, parts[1], "radius")
        if radius < 0:
            raise _spec_error(spec, f"radius {radius} is negative")
        mask = ball(mesh, vertex, radius, metric="euclidean" if kind == "ball" else "geodesic")
    elif kind == "point":
        parts = body.split(":")
        if len(parts) != 2:
            raise _spec_error(spec, "expected point:X,Y,Z:RADIUS")
        coords = [t for t in re.split(r"[\s,]+", parts[0].strip()) if t]
        if len(coords) != 3:
            raise _spec_error(spec, f"the point needs three coordinates X,Y,Z, got {parts[0]!r}")
        point = np.array([_spec_float(spec, c, "coordinate") for c in coords])
        radius = _spec_float(spec, parts[1], "radius")
        if radius < 0:
            raise _spec_error(spec, f"radius {radius} is negative")
        mask = ball(mesh, point, radius, metric="euclidean")
        if not mask.any():
            nearest = float(np.linalg.norm(mesh.vertices - point, axis=1).min())
            raise _spec_error(spec, f"no vertex lies within {radius:g} of the point (the nearest is at "
                                    f"{nearest:.6g}); use a larger radius")
    else:
        raise _spec_error(spec, f"unknown kind {kind!r}")
    if not mask.any():
        raise _spec_error(spec, "the region selects no vertex")
    return mask


# --- reports --------------------------------------------------------------------------------------


def describe_region(mask, mesh: "Mesh") -> dict:
    """A JSON-ready summary of a region ``(n,) bool`` on ``mesh``.

    Keys: ``count`` (vertices in the region), ``n_vertices``, ``fraction`` (count / n),
    ``components`` (connected components of the subgraph of the mesh edges induced by the region),
    ``component_sizes`` (largest first), ``bbox_min`` and ``bbox_max`` (``[x, y, z]`` of the region's
    vertices; ``None`` for an empty region).
    """
    n = mesh.n_vertices
    m = np.asarray(mask)
    if m.dtype != bool or m.shape != (n,):
        raise ParameterError(f"a region must be a boolean mask of shape ({n},), got dtype {m.dtype} shape {m.shape}")
    count = int(m.sum())
    info: dict = {"count": count, "n_vertices": n, "fraction": count / n}
    if count == 0:
        info.update(components=0, component_sizes=[], bbox_min=None, bbox_max=None)
        return info
    F = np.asarray(mesh.faces)
    idx = np.flatnonzero(m)
    local = np.full(n, -1, dtype=np.int64)
    local[idx] = np.arange(count)
    a = F.ravel()
    b = F[:, [1, 2, 0]].ravel()
    keep = m[a] & m[b]
    G = sp.csr_matrix((np.ones(int(keep.sum())), (local[a[keep]], local[b[keep]])), shape=(count, count))
    n_comp, labels = connected_components(G, directed=False)
    sizes = np.sort(np.bincount(labels, minlength=n_comp))[::-1]
    P = np.asarray(mesh.vertices)[idx]
    info.update(components=int(n_comp), component_sizes=[int(s) for s in sizes],
                bbox_min=[float(v) for v in P.min(axis=0)], bbox_max=[float(v) for v in P.max(axis=0)])
    return info
