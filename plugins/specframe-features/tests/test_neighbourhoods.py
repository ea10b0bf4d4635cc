"""Region-local blocks: the same regions, largest distances and rows as the whole field."""

from __future__ import annotations

import numpy as np
import pytest

from specframe import Shape
from specframe.mesh.generators import from_spec
from specframe_features import contours as ct
from specframe_features.field import BiharmonicField
from specframe_features.neighbourhoods import Neighbourhoods, local_faces
from specframe_features.regions import region_blocks, region_masks
from specframe_features.sgw_region import SGWRegion


@pytest.fixture(scope="module")
def bumpy():
    return Shape(from_spec("gen:icosphere:subdivisions=3"))


def test_bounds_hold_and_blocks_keep_every_region_vertex_and_its_ring(bumpy):
    field = BiharmonicField.of(bumpy, 80)
    hood = Neighbourhoods(field, head=6)                # few head coordinates: loose bounds, still exact
    D = field.distances(np.arange(field.n_vertices))
    lower_sq = hood._lower_sq(np.arange(field.n_vertices))
    assert (lower_sq <= D ** 2 + hood.margin).all()       # squared, where the margin applies
    assert (D ** 2 <= lower_sq + (hood.tail[:, None] + hood.tail[None, :]) ** 2 + hood.margin).all()
    assert ((D ** 2 - lower_sq) > 0.1 * D ** 2).any()        # the bounds are not trivially tight
    centres = np.array([0, 3, 200, 411, 640, 641, 17])
    np.testing.assert_allclose(hood.max_distances(centres), D[centres].max(axis=1), rtol=1e-13)
    F = field.shape.faces
    for block in hood.blocks(centres, 0.3, rows=3):
        full = D[block.centres]
        np.testing.assert_allclose(block.max_distances, full.max(axis=1), rtol=1e-13)
        np.testing.assert_allclose(block.distances, full[:, block.columns], atol=1e-13)
        masks = block.masks(field.n_vertices)
        np.testing.assert_array_equal(masks, full <= block.scopes[:, None])
        touched = np.unique(F[masks[:, F].any(axis=2).any(axis=0)])
        assert np.isin(touched, block.columns).all()           # every corner of a face the regions touch
        ids, local = local_faces(F, block.columns, field.n_vertices)
        np.testing.assert_array_equal(block.columns[local], F[ids])


def test_edge_segments_equal_the_sorted_corner_segments():
    rng = np.random.default_rng(3)
    P = rng.normal(size=(400, 3, 3))
    f = rng.random((400, 3))
    f[:50, 1] = f[:50, 0]                                 # ties between corners
    level = f.min(axis=1) + rng.random(400) * np.ptp(f, axis=1)
    level[50:60] = f[50:60, 2]                            # the level at a corner value
    cross = np.array([ct.crossing_faces(f[i:i + 1], level[i])[0] for i in range(400)])
    assert cross.sum() > 300
    a = ct.crossed_segments(P[cross], f[cross], level[cross])
    b = ct.edge_segments(P, np.flatnonzero(cross), f[cross], level[cross])
    same = np.isclose(a, b, atol=1e-12).all(axis=(1, 2)) | np.isclose(a, b[:, ::-1], atol=1e-12).all(axis=(1, 2))
    assert same.all()


def test_weighted_trimmed_histograms_equal_the_repeated_values():
    rng = np.random.default_rng(5)
    groups = rng.integers(0, 6, 300)
    values = np.round(rng.gamma(2.0, size=300), 1)          # ties
    counts = rng.integers(1, 4, 300)
    weighted = ct.grouped_trimmed_histograms(groups, values, 7, 10, 0.05, counts)
    repeated = ct.grouped_trimmed_histograms(np.repeat(groups, counts), np.repeat(values, counts), 7, 10, 0.05)
    np.testing.assert_allclose(weighted, repeated, atol=1e-12)
    for g in range(6):
        expect = ct.trimmed_histogram(np.repeat(values, counts)[np.repeat(groups, counts) == g], 10, 0.05)
        np.testing.assert_allclose(weighted[g], expect, atol=1e-12)


def test_edge_multiplicity_counts_each_shared_edge_once(bumpy):
    F = bumpy.faces
    m = ct.edge_multiplicity(F)
    assert m.sum() == 3 * len(F) and set(np.unique(m)) == {0, 2}       # closed manifold: pairs of faces
    open_fan = np.array([[0, 1, 2], [0, 2, 3], [3, 2, 0]])              # a boundary, and an edge in three faces
    np.testing.assert_array_equal(ct.edge_multiplicity(open_fan), [[1, 1, 3], [0, 2, 2], [0, 0, 0]])


@pytest.mark.parametrize("radius", [0.15, 0.35])
def test_local_rows_and_masks_equal_the_whole_field_computation(bumpy, radius):
    desc = SGWRegion(n_eigenvectors=80, radius=radius, n_bands=5)
    desc.block_rows = 7                                   # several blocks, regrouped by the kd-tree order
    field = desc.field(bumpy)
    centres = np.random.default_rng(0).choice(field.n_vertices, 60, replace=False)
    rows, masks = desc.describe_with_masks(bumpy, centres)
    prepared = desc._prepare(field)
    full_rows, full_masks = [], []
    for c, block, _, scopes in region_blocks(field, centres, radius):
        full_rows.append(desc._describe_block(field, prepared, c, block, scopes))
        full_masks.append(np.packbits(block <= scopes[:, None], axis=1))
    np.testing.assert_allclose(rows, np.vstack(full_rows), rtol=1e-10, atol=1e-12)
    np.testing.assert_array_equal(masks, np.vstack(full_masks))
    np.testing.assert_array_equal(region_masks(field, centres, radius), np.vstack(full_masks))
