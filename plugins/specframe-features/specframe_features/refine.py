"""Refining detections below the sampling spacing: a local descent of each detection's centre.

The candidates are a ``sampling`` share of the vertices (farthest-point samples), so a detected region's
centre can be up to about one sampling spacing from where the query's counterpart lies (at 20 %, up to
about 4.5 % of √area). Refinement moves each of the best detections to the vertex of its neighbourhood
whose region scores best, and repeats from there:

1. the centre's ``ring``-ring (graph neighbours, default 2: at 20 % sampling every vertex has a candidate
   within about two edges) not evaluated before;
2. their regions' rows (the same descriptor, the same scope fraction) and scores (the descriptor's
   ``scorer``, frozen on the query and the candidates the ranking scored, so that refined and sampled
   scores compare);
3. move to the best of them if it scores lower than the current centre; at most ``steps`` moves.

``descriptor`` is a :class:`~specframe_features.regions.RegionDescriptor` (``detect`` keeps a third
party's other descriptors' candidates as sampled). Each mesh with detections is loaded once more (its
eigenbasis and embedding come back from the core's HDF5 cache).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from specframe.errors import ParameterError

DEFAULT_STEPS = 3
DEFAULT_RING = 2


def check_steps(steps) -> int:
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or not 0 <= steps <= 100:
        raise ParameterError(f"--refine must be a number of descent steps in [0, 100] (0: off), got {steps!r}")
    return int(steps)


@dataclass
class Found:
    """One detection while it is refined: its ``mesh`` (a key of the caller's, hashable), its ``centre``
    vertex, ``score`` and region ``mask`` (packed bits over the mesh's vertices)."""

    mesh: object
    centre: int
    score: float
    mask: np.ndarray


def _rings(faces: np.ndarray, n: int, ring: int):
    from specframe.mesh.topology import adjacency

    A = adjacency(faces, n)
    reach = A.copy()
    for _ in range(ring - 1):
        reach = reach + reach @ A
    return reach.tocsr()


def refine_mesh(shape, descriptor, found: list[Found], scorer, *, steps: int = DEFAULT_STEPS,
                ring: int = DEFAULT_RING) -> list[Found]:
    """``found`` (detections on ``shape``) with each centre moved by the descent of the module doc; every
    step describes the new neighbours of all still-moving detections in one call."""
    if steps <= 0 or not found:
        return found
    reach = _rings(shape.mesh.faces, shape.n_vertices, ring)
    current = list(found)
    seen = [{f.centre} for f in found]
    moving = list(range(len(found)))
    for _ in range(steps):
        asks = []
        for i in moving:
            c = current[i].centre
            near = [int(v) for v in reach.indices[reach.indptr[c]:reach.indptr[c + 1]] if v not in seen[i]]
            seen[i].update(near)
            asks.append((i, np.array(near, dtype=np.int64)))
        asks = [(i, near) for i, near in asks if near.size]
        if not asks:
            break
        rows, masks = descriptor.describe_with_masks(shape, np.concatenate([near for _, near in asks]))
        scores = scorer(np.asarray(rows, dtype=np.float64))
        moving, at = [], 0
        for i, near in asks:
            part = scores[at:at + near.size]
            j = int(np.argmin(part))
            if part[j] < current[i].score:
                current[i] = Found(current[i].mesh, int(near[j]), float(part[j]), masks[at + j])
                moving.append(i)
            at += near.size
        if not moving:
            break
    return current


def refine(found: list[Found], descriptor, scorer, load, *, steps: int = DEFAULT_STEPS,
           ring: int = DEFAULT_RING, anchor=None, radius: float = 0.0) -> list[Found]:
    """Every detection of ``found`` refined on its mesh (``load(found.mesh) -> Shape``), in their order;
    with an ``anchor`` (:class:`~specframe_features.localize.PointSignature`) and ``radius > 0``, then
    localized on the query point (:func:`~specframe_features.localize.localize_mesh`)."""
    from .localize import localize_mesh

    out = list(found)
    by_mesh: dict = {}
    for i, f in enumerate(found):
        by_mesh.setdefault(f.mesh, []).append(i)
    for k, idx in by_mesh.items():
        shape = load(k)
        moved = refine_mesh(shape, descriptor, [found[i] for i in idx], scorer, steps=steps, ring=ring)
        if anchor is not None:
            moved = localize_mesh(shape, descriptor, moved, anchor, radius)
        for i, f in zip(idx, moved):
            out[i] = f
    return out
