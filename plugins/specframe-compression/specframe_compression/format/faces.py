"""The connectivity section (CONN) of the ``.sfc`` file, in one of two orders.

* ``"traversal"`` (the default): the faces are coded in the order a traversal of the mesh visits
  them (:mod:`specframe_compression.format.edgebreaker`), and the vertices are **renumbered in the
  order the traversal meets them**: the decoded mesh is the input up to this reordering (as Draco's
  files are). ``vertex_order[i]`` is the input vertex that became vertex ``i``; the faces are the
  input's in new labels, in the traversal's order. The geometry is then coded in this order too
  (patch labels, neighbour prediction).
* ``"input"`` (``specframe compress --keep-order``): the input's vertex and face order are kept
  exactly, at a higher cost (:func:`~specframe_compression.format.connectivity.encode_faces`).

Where the traversal coder is not installed the encoder falls back to ``"input"`` and says so
(:data:`TRAVERSAL_AVAILABLE`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from specframe.errors import CodecError
from specframe_compression.format.connectivity import decode_faces, encode_faces, faces_counts

try:  # the traversal coder ships in the same package; guard against a partial install
    from specframe_compression.format import edgebreaker as _traversal
    TRAVERSAL_AVAILABLE = hasattr(_traversal, "encode_traversal") and hasattr(_traversal, "decode_traversal")
except ImportError:  # pragma: no cover - depends on the installed files
    _traversal = None
    TRAVERSAL_AVAILABLE = False

#: The vertex orders a file may declare (header key ``vertex_order``).
VERTEX_ORDERS = ("traversal", "input")


@dataclass(frozen=True)
class Connectivity:
    """A coded connectivity: ``data`` (the CONN payload), ``vertex_order`` ("traversal"/"input"),
    ``method`` (the coder's name), ``order (n,)`` (new vertex ``i`` = input vertex ``order[i]``) and
    ``faces (f, 3)`` in new labels."""

    data: bytes
    vertex_order: str
    method: str
    order: np.ndarray
    faces: np.ndarray


def encode_connectivity(faces: np.ndarray, n_vertices: int, *, keep_order: bool = False) -> Connectivity:
    """Code the faces in traversal order (renumbering the vertices) or, with ``keep_order`` or
    without the traversal coder, exactly in the input's order."""
    F = np.asarray(faces, dtype=np.int64)
    if not keep_order and TRAVERSAL_AVAILABLE:
        code = _traversal.encode_traversal(F, int(n_vertices))
        order = np.asarray(code.vertex_order, dtype=np.int64)
        return Connectivity(bytes(code.data), "traversal", str(code.method), order,
                            np.asarray(code.faces, dtype=np.int64))
    return Connectivity(encode_faces(F, int(n_vertices)), "input", "in-order", np.arange(int(n_vertices)), F)


def connectivity_counts(data: bytes, vertex_order: str, *, where: str) -> tuple[int, int] | None:
    """``(n_vertices, n_faces)`` read without decoding, where the coder can tell (else None)."""
    if vertex_order == "input":
        return faces_counts(data, where=where)
    return None


def decode_connectivity(data: bytes, vertex_order: str, *, where: str) -> tuple[np.ndarray, int]:
    """The faces ``(f, 3)`` (in the file's vertex labels) and the vertex count of a CONN payload."""
    if vertex_order == "input":
        return decode_faces(data, where=where)
    if vertex_order != "traversal":
        raise CodecError(f"{where}: unknown vertex order {vertex_order!r} (expected one of {VERTEX_ORDERS}): the "
                         "file is corrupt or from a newer specframe")
    if not TRAVERSAL_AVAILABLE:
        raise CodecError(f"{where}: the connectivity is coded in traversal order, but the traversal decoder "
                         "(specframe_compression.format.edgebreaker) is not installed: reinstall specframe-compression")
    try:
        faces, n = _traversal.decode_traversal(data, where=where)
    except CodecError:
        raise
    except (ValueError, IndexError, KeyError, TypeError, OverflowError, MemoryError, RecursionError) as exc:
        raise CodecError(f"{where}: the traversal-coded connectivity cannot be decoded ({type(exc).__name__}: "
                         f"{str(exc)[:200]}): the file is corrupt — compress the mesh again") from None
    return np.asarray(faces, dtype=np.int64), int(n)
