"""Regions of the biharmonic field (section 5.3) and the base class of every region descriptor.

A region is given by a centre vertex ``c`` and a scope ``S``: the vertices with ``D(c, j) ≤ S`` (the
disc bounded by the contour at level ``S``). A user names the scope on the query shape by a contour
index or a radius (:class:`Scope`); candidate regions around other centres, on the same shape or on
others, use ``S_i = S_s · max D(i, ·) / max D(s, ·)`` (section 5.5.1), i.e. the same **fraction**
``r = S_s / max D(s, ·)`` of their own largest distance. A region descriptor is therefore parametrized
by that fraction (``radius``), which makes it usable on any shape without the query.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from specframe.errors import ParameterError
from specframe.plugin.interfaces import Descriptor
from specframe.plugin.params import check_float, check_int
from specframe.plugin.references import check_laplacian

from .cached import cached_arrays
from .field import DEFAULT_EIGENVECTORS, BiharmonicField, check_centres, check_vertex
from .neighbourhoods import LocalBlock, Neighbourhoods

#: The method's spacing of the contours across the model (on the unit box), section 5.3.
CONTOUR_SPACING = 0.05
#: The method's spacing of the dense contours inside a region, section 5.4.1.
BAND_SPACING = 0.025


def contour_count(max_distance: float) -> int:
    """The number of contour intervals across the model: ``round(max D / 0.05)``, at least 2."""
    return max(2, int(round(max_distance / CONTOUR_SPACING)))


def band_count(scope: float) -> int:
    """The number of bands inside a region of scope ``S``: ``round(S / 0.025)``, at least 1."""
    return max(1, int(round(scope / BAND_SPACING)))


@dataclass(frozen=True)
class Scope:
    """A region's size on the query shape: ``contour`` (an index among the model's contours, 1-based)
    or ``radius`` (a fraction of the largest distance from the centre, in (0, 1)); exactly one."""

    contour: int | None = None
    radius: float | None = None

    def __post_init__(self):
        if (self.contour is None) == (self.radius is None):
            raise ParameterError("give the scope as exactly one of --contour N (a contour index) or --radius R "
                                 "(a fraction of the largest biharmonic distance from the point, e.g. 0.3)")
        if self.contour is not None:
            check_int("--contour", self.contour, low=1)
        else:
            check_float("--radius", self.radius, low=0.0, high=1.0, low_open=True, high_open=True)

    def fraction(self, max_distance: float) -> float:
        """The scope as a fraction of ``max_distance`` (the query point's largest distance)."""
        if self.radius is not None:
            return float(self.radius)
        count = contour_count(max_distance)
        if self.contour >= count:
            raise ParameterError(
                f"--contour {self.contour} is past the field: from this point the model has {count} contour "
                f"intervals (max distance {max_distance:.3g} / {CONTOUR_SPACING}), so choose a contour from 1 "
                f"to {count - 1}, or give --radius"
            )
        return self.contour / count

    def to_dict(self) -> dict:
        return {"contour": self.contour} if self.contour is not None else {"radius": self.radius}


@dataclass(frozen=True)
class Region:
    """The region around ``centre``: ``vertices`` (sorted ids) with ``distances[vertices] ≤ scope``.

    ``distances (n,)`` is the whole field from the centre, on the unit-box shape; ``max_distance`` its
    largest value; ``scope`` the region's absolute level.
    """

    centre: int
    scope: float
    max_distance: float
    distances: np.ndarray
    vertices: np.ndarray

    @property
    def fraction(self) -> float:
        return self.scope / self.max_distance if self.max_distance > 0 else 0.0


def region_blocks(field: BiharmonicField, centres, radius: float, rows: int | None = None):
    """Blocks ``(centres (B,), distances (B, n), max_distances (B,), scopes (B,))`` of the regions of
    ``radius`` (a fraction of each centre's largest distance) around ``centres``; ``rows`` bounds ``B``."""
    c = check_centres(centres, field.n_vertices)
    for start, stop in field._blocks(c.size, rows):
        block = field.distances(c[start:stop])
        top = block.max(axis=1)
        yield c[start:stop], block, top, radius * top


def regions(field: BiharmonicField, centres, radius: float) -> Iterator[Region]:
    """The regions of ``radius`` (a fraction of each centre's largest distance) around ``centres``."""
    for c, block, top, scopes in region_blocks(field, centres, radius):
        for i, centre in enumerate(c):
            yield Region(int(centre), float(scopes[i]), float(top[i]), block[i], np.flatnonzero(block[i] <= scopes[i]))


def region_of(field: BiharmonicField, point, scope: Scope) -> Region:
    """The query region at ``point`` with the user's ``scope``."""
    p = check_vertex(point, field.n_vertices)
    top = float(field.max_distances([p])[0])
    return next(regions(field, [p], scope.fraction(top)))


#: Bumped when what a region descriptor's row holds changes (cached rows of another schema are never read).
ROW_SCHEMA = 1


def row_key(descriptor, centres: np.ndarray) -> dict:
    """The cache parameters of ``descriptor``'s rows at ``centres``: its class, every ``__init__``
    parameter (a component by its ``cache_token`` or ``repr``), the centres' SHA-256 and :data:`ROW_SCHEMA`."""
    import hashlib

    def token(value):
        if value is None or isinstance(value, (bool, int, float, str)):
            return value
        return value.cache_token() if hasattr(value, "cache_token") else f"{type(value).__qualname__}:{value!r}"

    cls = type(descriptor)
    return {"descriptor": f"{descriptor.name}[{cls.__module__}.{cls.__qualname__}]", "schema": ROW_SCHEMA,
            "params": {k: token(v) for k, v in sorted(descriptor.get_params().items())},
            "centres": hashlib.sha256(np.ascontiguousarray(centres, dtype=np.int64).tobytes()).hexdigest()}


def region_masks(field: BiharmonicField, centres, radius: float) -> np.ndarray:
    """``(p, ⌈n/8⌉) uint8``: the vertex sets of the regions of ``radius`` around ``centres``, packed as bits,
    from region-local blocks (:mod:`specframe_features.neighbourhoods`; any descriptor's regions)."""
    n = field.n_vertices
    c = check_centres(centres, n)
    masks = np.empty((c.size, (n + 7) // 8), np.uint8)
    for block in Neighbourhoods.of(field).blocks(c, radius, 64):
        masks[block.positions] = np.packbits(block.masks(n), axis=1)
    return masks


class RegionDescriptor(Descriptor):
    """Base of the descriptors of regions of the biharmonic field (see the module doc).

    Subclasses set their own parameters, call :meth:`_set_region` and implement :meth:`_describe`;
    they may override :meth:`_prepare` to compute per-shape arrays once (cached).
    """

    def _set_region(self, radius, n_eigenvectors, laplacian) -> None:
        check_float("radius", radius, low=0.0, high=1.0, low_open=True, high_open=True, owner=self.name)
        check_int("n_eigenvectors", n_eigenvectors, low=2, owner=self.name)
        check_laplacian("laplacian", laplacian, owner=self.name)
        self.radius = radius
        self.n_eigenvectors = n_eigenvectors
        self.laplacian = laplacian

    def scorer(self, query_row: np.ndarray, rows: np.ndarray):
        """A function of new rows ``(q, d)`` giving their scores ``(q,)`` against ``query_row``, comparable
        with ``distance(query_row, rows)`` (a descriptor whose distance depends on the rows compared
        freezes that dependence on ``rows``; the default's distance does not depend on them)."""
        q = np.atleast_2d(np.asarray(query_row, dtype=np.float64))
        return lambda new: np.asarray(self.distance(q, new), dtype=np.float64)[0]

    def field(self, shape) -> BiharmonicField:
        """The biharmonic field this descriptor's regions live in (built once per shape)."""
        return BiharmonicField.of(shape, self.n_eigenvectors, self.laplacian)

    def _prepare(self, field: BiharmonicField):
        """Per-shape data that every region of ``field`` uses (default: nothing)."""
        return None

    def prepared(self, field: BiharmonicField):
        """:meth:`_prepare` of ``field``, made once per field and descriptor settings (kept with the field,
        so that describing more regions of the same shape, as detect's refinement does step by step,
        does not read or compute it again)."""
        key = (type(self), tuple(sorted((k, repr(v)) for k, v in self.get_params().items())))
        held = field.__dict__.setdefault("_prepared", {})
        if key not in held:
            held[key] = self._prepare(field)
        return held[key]

    def _describe(self, field: BiharmonicField, prepared, region: Region) -> np.ndarray:
        """One region's row ``(d,)`` (a subclass implements this or :meth:`_describe_block`)."""
        raise NotImplementedError

    #: At most this many regions per :meth:`_describe_block` call (None: the field's memory bound).
    block_rows: int | None = None

    def _describe_block(self, field: BiharmonicField, prepared, centres: np.ndarray, distances: np.ndarray,
                        scopes: np.ndarray) -> np.ndarray:
        """Rows ``(B, d)`` of the regions of ``centres (B,)`` with ``distances (B, n)`` and ``scopes (B,)``
        (default: :meth:`_describe` region by region)."""
        return np.stack([self._describe(field, prepared, Region(int(c), float(s), float(d.max()), d,
                                                                np.flatnonzero(d <= s)))
                         for c, d, s in zip(centres, distances, scopes)])

    def describe(self, shape, centres) -> np.ndarray:
        return self.describe_with_masks(shape, centres)[0]

    #: Whether :meth:`_describe_local` gives the rows from region-local blocks (else the whole field's).
    local_rows = False

    def _describe_local(self, field: BiharmonicField, prepared, block: LocalBlock) -> np.ndarray:
        """Rows ``(B, d)`` of the regions of a :class:`~specframe_features.neighbourhoods.LocalBlock`
        (implemented where :attr:`local_rows` is set)."""
        raise NotImplementedError

    #: Whether rows may be kept in the cache and reused (:meth:`describe_with_masks` with ``reuse``): a
    #: descriptor whose rows depend on anything but the mesh, the centres and its parameters sets False.
    reusable_rows = True

    def describe_with_masks(self, shape, centres, reuse: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """``(rows (p, d), masks (p, ⌈n/8⌉) uint8)``: the rows and, from the same distance blocks, each
        region's vertex set packed as bits (``np.packbits``), for overlap tests without a second pass.

        ``reuse``: the rows are read from the shape's cache when an earlier call with the same mesh,
        centres and parameters (class, every ``__init__`` parameter, the row schema) stored them, and
        stored otherwise; the masks, ``p·n/8`` bytes, are recomputed from the distances (not stored).
        """
        field = self.field(shape)
        prepared = self.prepared(field)
        if not (reuse and self.reusable_rows and field.shape.cache is not None):
            return self._rows_and_masks(field, prepared, centres)
        c = check_centres(centres, field.n_vertices)
        made: dict[str, np.ndarray] = {}

        def compute() -> dict[str, np.ndarray]:
            made["rows"], made["masks"] = self._rows_and_masks(field, prepared, c)
            return {"rows": made["rows"]}

        rows = cached_arrays(field.shape, "region_rows", row_key(self, c), compute,
                             {"rows": (c.size, self._dimension(field, prepared))})["rows"]
        masks = made.get("masks")
        return rows, masks if masks is not None else region_masks(field, c, self.radius)

    def _rows_and_masks(self, field: BiharmonicField, prepared, centres) -> tuple[np.ndarray, np.ndarray]:
        if self.local_rows:
            return self._local_rows_and_masks(field, prepared, centres)
        step = self.block_rows or field.n_vertices or 1
        rows, masks = [], []
        for c, block, _, scopes in region_blocks(field, centres, self.radius):
            masks.append(np.packbits(block <= scopes[:, None], axis=1))
            rows += [self._describe_block(field, prepared, c[i:i + step], block[i:i + step], scopes[i:i + step])
                     for i in range(0, len(c), step)]
        if not rows:
            return np.empty((0, self._dimension(field, prepared))), np.empty((0, (field.n_vertices + 7) // 8), np.uint8)
        return np.asarray(np.vstack(rows), dtype=np.float64), np.vstack(masks)

    def _local_rows_and_masks(self, field: BiharmonicField, prepared, centres) -> tuple[np.ndarray, np.ndarray]:
        c = check_centres(centres, field.n_vertices)
        n = field.n_vertices
        rows = np.empty((c.size, self._dimension(field, prepared)))
        masks = np.empty((c.size, (n + 7) // 8), np.uint8)
        for block in Neighbourhoods.of(field).blocks(c, self.radius, self.block_rows or n or 1):
            rows[block.positions] = self._describe_local(field, prepared, block)
            masks[block.positions] = np.packbits(block.masks(n), axis=1)
        return rows, masks

    def describe_regions(self, shape, given: list[Region]) -> np.ndarray:
        """Rows for regions already cut (``given``, e.g. the query's with the user's scope)."""
        field = self.field(shape)
        prepared = self.prepared(field)
        return np.asarray(self._describe_block(field, prepared, np.array([r.centre for r in given]),
                                               np.stack([r.distances for r in given]),
                                               np.array([r.scope for r in given])), dtype=np.float64)

    def _dimension(self, field: BiharmonicField, prepared) -> int:
        """``d``, the length of a row on ``field``."""
        raise NotImplementedError


DEFAULTS = {"radius": 0.25, "n_eigenvectors": DEFAULT_EIGENVECTORS, "laplacian": "cotangent"}
