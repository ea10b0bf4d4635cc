"""Decompression: the mesh of a ``.sfc`` file, every patch dictionary rebuilt from the connectivity."""

from __future__ import annotations

import numpy as np

from specframe.mesh import Mesh
from specframe_compression.format.codec import decode
from specframe_compression.parallel import map_patches
from specframe_compression.patch_coding import decode_patch
from specframe_compression.patches import patches
from specframe_compression.smoothing import smooth


def decompress(source, *, jobs: int = 1, progress: bool = False) -> Mesh:
    """Read a compressed file (path or bytes) and return the decoded mesh in its original frame.

    The vertices and faces are in the **file's order**: the traversal order of the connectivity
    coder (the default of ``specframe compress``: vertices renumbered in the order the traversal
    meets them, as Draco does), or the input's exact order for a file written with ``--keep-order``;
    :func:`decode_file` returns the parsed file, whose ``vertex_order`` says which.

    Everything the file says is checked before any dictionary is built, and the decoded mesh is
    compared with the encoder's fingerprint of its reconstruction (:mod:`specframe_compression.format.codec`):
    a hostile, corrupt or incompatible file raises :class:`~specframe.errors.CodecError`, never
    returns another mesh. A path that is not a regular file, or is larger than
    ``SPECFRAME_MAX_INPUT_BYTES``, is refused before it is read (:mod:`specframe._util.files`).
    """
    decoded = decode(source)
    return decode_file(decoded, jobs=jobs, progress=progress)


def decode_file(decoded, *, jobs: int = 1, progress: bool = False) -> Mesh:
    """The mesh of a parsed file (:func:`specframe_compression.format.codec.decode`), in its
    ``vertex_order``, checked against the encoder's fingerprint."""
    parts = patches(decoded.faces, decoded.labels)
    args = [(p, decoded.pipeline, c, decoded.step, decoded.res_step) for p, c in zip(parts, decoded.codes)]
    pieces = map_patches(decode_patch, args, jobs=jobs, progress=progress, desc="decompress")
    unit = np.empty((decoded.n_vertices, 3))
    for p, piece in zip(parts, pieces):
        unit[p.vertices] = piece
    unit = smooth(unit, decoded.faces, decoded.smoothing)
    vertices = decoded.frame.inverse(unit)
    decoded.verify(vertices)
    return Mesh(vertices, decoded.faces)
