"""Connectivity in traversal order (format.edgebreaker, format.clers, format.corner_table).

Every mesh kind round-trips exactly: the decoder returns the encoder's faces, and those faces,
mapped back through the vertex order, are the input faces as oriented triangles (a multiset of
cyclic rotations). Corrupt data gives a CodecError and nothing else.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from specframe.errors import CodecError
from specframe.testing.plugin import shared_meshes_dir
from specframe_compression.format.connectivity import decode_faces
from specframe_compression.format.corner_table import closed_corner_table, opposite_corners
from specframe_compression.format.edgebreaker import TraversalCode, decode_traversal, encode_traversal


def _oriented(F) -> list:
    """The faces as a sorted list of rotations that start at their smallest vertex."""
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    k = np.argmin(F, axis=1)
    rows = np.arange(F.shape[0])
    R = np.stack([F[rows, (k + j) % 3] for j in range(3)], axis=1)
    return sorted(map(tuple, R.tolist()))


def _round_trip(F, n) -> TraversalCode:
    code = encode_traversal(F, n)
    G, n2 = decode_traversal(code.data)
    assert n2 == n
    assert G.dtype == np.int64 and G.shape == code.faces.shape
    assert np.array_equal(G, code.faces)
    assert code.vertex_order.dtype == np.int64
    assert np.array_equal(np.sort(code.vertex_order), np.arange(n))
    assert _oriented(code.vertex_order[G]) == _oriented(F)
    return code


def _grid(nu: int, nv: int, wrap_u: bool, wrap_v: bool) -> tuple[np.ndarray, int]:
    """Quads of a ``nu × nv`` vertex grid, split in two triangles, optionally wrapped (torus, cylinder)."""
    idx = np.arange(nu * nv).reshape(nu, nv)
    faces = []
    for i in range(nu if wrap_u else nu - 1):
        for j in range(nv if wrap_v else nv - 1):
            a, b = idx[i, j], idx[(i + 1) % nu, j]
            c, d = idx[(i + 1) % nu, (j + 1) % nv], idx[i, (j + 1) % nv]
            faces += [(a, b, c), (a, c, d)]
    return np.asarray(faces, dtype=np.int64), nu * nv


def _closed_oriented(F) -> bool:
    """Every directed edge once and its reverse too (a closed, consistently oriented edge set)."""
    he = [(f[i], f[(i + 1) % 3]) for f in np.asarray(F).tolist() for i in range(3)]
    return len(set(he)) == len(he) and all((b, a) in set(he) for a, b in he)


def _genus2() -> tuple[np.ndarray, int]:
    """The connected sum of two tori: a quad removed from each, the square holes joined by a tube."""
    F1, n1 = _grid(8, 6, True, True)
    hole = [0, 6, 7, 1]  # the quad of faces 0 and 1
    for shift in range(4):
        for flip in (False, True):
            b = [hole[(shift + i) % 4] + n1 for i in range(4)]
            b = b[::-1] if flip else b
            tube = []
            for i in range(4):
                p, q, s, t = hole[i], hole[(i + 1) % 4], b[i], b[(i + 1) % 4]
                tube += [(p, q, t), (p, t, s)]
            F = np.concatenate([F1[2:], F1[2:] + n1, np.asarray(tube, dtype=np.int64)])
            if _closed_oriented(F):
                return F, 2 * n1
            if _closed_oriented(F[:, ::-1][-len(tube):]) and _closed_oriented(
                    np.concatenate([F[:-len(tube)], F[-len(tube):, ::-1]])):
                return np.concatenate([F[:-len(tube)], F[-len(tube):, ::-1]]), 2 * n1
    raise AssertionError("no tube orientation closes the surface")


def _mobius(k: int = 10) -> tuple[np.ndarray, int]:
    """A strip of ``k`` quads whose ends are glued with a half twist."""
    top, bot = list(range(k)), list(range(k, 2 * k))
    faces = []
    for i in range(k):
        a, b = top[i], bot[i]
        if i + 1 < k:
            c, d = bot[i + 1], top[i + 1]
        else:
            c, d = top[0], bot[0]  # the twist
        faces += [(a, b, c), (a, c, d)]
    return np.asarray(faces, dtype=np.int64), 2 * k


def _ico(s: int = 3) -> tuple[np.ndarray, int]:
    m = trimesh.creation.icosphere(subdivisions=s)
    return np.asarray(m.faces, dtype=np.int64), len(m.vertices)


def _bpv(code: TraversalCode, n: int) -> float:
    return 8 * len(code.data) / n


def test_generated_meshes_round_trip():
    F, n = _ico(3)
    assert _round_trip(F, n).method == "edgebreaker"
    for F, n in [_grid(12, 9, True, True), _genus2(), _grid(10, 7, False, False), _grid(10, 7, True, False)]:
        tab = closed_corner_table(F)
        code = _round_trip(F, n)
        assert code.method == "edgebreaker"
        assert tab.n_fans == n  # manifold: no vertex is split
    # torus and genus 2 are closed, the disk has one boundary loop, the open cylinder two
    assert [closed_corner_table(F).n_loops for F, _ in
            [_grid(12, 9, True, True), _genus2(), _grid(10, 7, False, False), _grid(10, 7, True, False)]] == [0, 0, 1, 2]
    F, n = _genus2()
    E = len({tuple(sorted(e)) for f in F.tolist() for e in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0]))})
    assert n - E + len(F) == -2  # Euler characteristic of genus 2


def test_opposite_corners_match_the_reversed_half_edge():
    F, _ = _ico(2)
    O = opposite_corners(F)
    V = F.reshape(-1)
    c = np.arange(V.size)
    nxt, prv = c - c % 3 + (c + 1) % 3, c - c % 3 + (c + 2) % 3
    assert np.all(O >= 0) and np.array_equal(O[O], c)
    assert np.array_equal(V[nxt[O]], V[prv]) and np.array_equal(V[prv[O]], V[nxt])


def test_components_isolated_vertices_and_tiny_inputs():
    Fa, na = _ico(2)
    Fb, nb = _grid(6, 5, True, True)
    Fc, nc = _grid(4, 4, False, False)
    # the components interleaved, and vertices 0, 5 and the last three used by no face
    F = np.concatenate([Fa + 1, Fb + na + 3, Fc + na + nb + 3])
    F = F[np.random.default_rng(0).permutation(len(F))]
    n = na + nb + nc + 6
    F[F == 5] = n - 4  # free vertex 5
    code = _round_trip(F, n)
    used = np.unique(F)
    assert set(code.vertex_order[len(used):].tolist()) == set(range(n)) - set(used.tolist())
    for F, n in [(np.array([[0, 1, 2]]), 3), (np.array([[2, 0, 1]]), 5), (np.zeros((0, 3), dtype=np.int64), 0),
                 (np.zeros((0, 3), dtype=np.int64), 4), ([[0, 1, 2], [0, 2, 1]], 3), ([[1, 1, 0]], 3)]:
        _round_trip(F, n)


def test_a_handle_costs_a_few_explicit_pairs(monkeypatch):
    from specframe_compression.format import clers

    counts = []
    real = clers.explicit_pairs

    def counting(*args):
        pairs = real(*args)
        if len(args) == 3:  # not the second call, which starts from the handles' cut edges
            counts.append(len(pairs))
        return pairs

    monkeypatch.setattr(clers, "explicit_pairs", counting)
    for F, n in [_grid(40, 24, True, True), _genus2(), _ico(3)]:
        _round_trip(F, n)
    # genus 1, genus 2, genus 0: the stack rule zips everything else
    assert counts[0] <= 4 and counts[1] <= 8 and counts[2] == 0, counts
    # listing the handles' cut edges for the valence contexts pays on a torus (method 2)
    F, n = _grid(40, 24, True, True)
    data = encode_traversal(F, n).data
    assert data[1] >> 4 == 2 and 8 * len(data) / n < 1.0


@pytest.mark.parametrize("name", ["edge3", "bowtie", "mobius", "duplicate", "degenerate", "flipped"])
def test_non_manifold_meshes_round_trip(name):
    F, n = _grid(6, 5, False, False)
    if name == "edge3":
        F, n = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4], [2, 1, 5]]), 6
    elif name == "bowtie":
        F, n = np.array([[0, 1, 2], [0, 3, 4], [0, 2, 5], [0, 4, 6]]), 7
    elif name == "mobius":
        F, n = _mobius()
    elif name == "duplicate":
        F = np.concatenate([F, F[:3]])
    elif name == "degenerate":
        F = np.concatenate([F, [[0, 0, 1], [3, 7, 3], [n - 1, n - 1, n - 1]]])
        n += 1  # n - 1 is now used only by a degenerate face
        F[-1] = n - 1
    elif name == "flipped":
        F = F.copy()
        F[3] = F[3, ::-1]
    code = _round_trip(F, n)
    assert code.method in ("edgebreaker", "faces")
    if code.method == "faces":
        assert np.array_equal(code.vertex_order, np.arange(n)) and np.array_equal(code.faces, F)


def test_the_bow_tie_vertex_is_split_and_identified():
    F = np.array([[0, 1, 2], [0, 3, 4]])
    tab = closed_corner_table(F)
    assert tab.n_fans == 6 and tab.n_loops == 2
    code = _round_trip(F, 5)
    assert code.method == "edgebreaker"


def test_bits_do_not_depend_on_the_face_order_or_labels():
    F, n = _ico(4)
    base = _bpv(_round_trip(F, n), n)
    assert base < 1.5
    rng = np.random.default_rng(1)
    for _ in range(3):
        perm = rng.permutation(n)
        G = perm[F][rng.permutation(len(F))]
        rot = rng.integers(0, 3, len(G))
        G = np.stack([G[np.arange(len(G)), (rot + j) % 3] for j in range(3)], axis=1)
        assert abs(_bpv(_round_trip(G, n), n) - base) < 0.3  # only the start differs


def test_corrupt_data_raises_codec_error_only():
    F = np.concatenate([_genus2()[0], _grid(5, 4, False, False)[0] + 96, [[0, 1, 1]]])
    data = encode_traversal(F, 200).data
    rng = np.random.default_rng(2)
    for cut in range(len(data)):
        with pytest.raises(CodecError):
            decode_traversal(data[:cut])
    for _ in range(300):
        b = bytearray(data)
        for _ in range(rng.integers(1, 4)):
            b[rng.integers(len(b))] = rng.integers(256)
        try:
            G, n = decode_traversal(bytes(b))
        except CodecError:
            continue
        assert G.ndim == 2 and G.shape[1] == 3 and (G.size == 0 or (G.min() >= 0 and G.max() < n))
    # a closed mesh's symbols end the payload (no length is stored): truncations and extensions too;
    # the torus lists its handles' edges before the symbols (method 2)
    for F, n in (_ico(3), _grid(12, 9, True, True)):
        data = encode_traversal(F, n).data
        for cut in range(len(data)):
            with pytest.raises(CodecError):
                decode_traversal(data[:cut])
        for extra in (b"\x00", b"\x01", b"\xff\x00"):
            with pytest.raises(CodecError):
                decode_traversal(data + extra)
        for _ in range(100):
            b = bytearray(data)
            b[rng.integers(len(b))] ^= 1 << int(rng.integers(8))
            try:
                G, n2 = decode_traversal(bytes(b))
            except CodecError:
                continue
            assert G.ndim == 2 and (G.size == 0 or (G.min() >= 0 and G.max() < n2))
    with pytest.raises(CodecError, match="version 9"):
        decode_traversal(b"\x09\x00")
    with pytest.raises(CodecError, match="method 7"):
        decode_traversal(b"\x01\x70")
    with pytest.raises(CodecError, match="expected bytes"):
        decode_traversal("abc")


@pytest.mark.parametrize("coder", [0, 1, 2])
def test_every_symbol_coder_round_trips_and_refuses_corruption(coder):
    from specframe_compression.format import clers
    from specframe_compression.format.varint import ByteReader

    from specframe_compression.format.edgebreaker import _traverse

    tab = closed_corner_table(_genus2()[0])
    symbols, _, _ = _traverse(tab.V, tab.O, tab.n_fans + tab.n_loops)
    assert len(set(symbols)) == 5  # the genus-2 surface's string uses every symbol
    data = clers.encode_symbols(symbols, coder=coder)
    assert data[0] >> 4 == coder
    assert clers.decode_symbols(ByteReader(data, "w"), "w") == symbols
    rng = np.random.default_rng(3)
    for cut in range(len(data)):
        with pytest.raises(CodecError):
            rd = ByteReader(data[:cut], "w")
            clers.decode_symbols(rd, "w")
            if rd.pos != cut:
                raise CodecError("not all bytes read")
    for _ in range(200):
        b = bytearray(data)
        b[rng.integers(len(b))] ^= 1 << int(rng.integers(8))
        try:
            out = clers.decode_symbols(ByteReader(bytes(b), "w"), "w")
        except CodecError:
            continue
        assert all(0 <= s < 5 for s in out)


def test_the_previous_face_format_still_decodes():
    # encode_faces([[0, 1, 2], [0, 2, 3], [3, 2, 4], [1, 0, 5]], 7), connectivity format 1
    data = bytes.fromhex("01070400000600040002040a030001000300010003000100050003000000020000020000020000"
                         "020000050003000000050003000000020000020000020000050003000000")
    F, n = decode_faces(data)
    assert n == 7 and F.tolist() == [[0, 1, 2], [0, 2, 3], [3, 2, 4], [1, 0, 5]]
    # and inside a traversal payload (method "faces")
    G, n = decode_traversal(b"\x01\x10" + data)
    assert n == 7 and np.array_equal(G, F)


@pytest.mark.parametrize("name", ["cow.obj", "fandisk.obj"])
def test_shared_meshes_cost_at_most_2_5_bits_per_vertex(name):
    folder = shared_meshes_dir()
    if folder is None or not (folder / name).exists():
        pytest.skip("the shared meshes are not available")
    m = trimesh.load(folder / name, process=True, force="mesh")
    n = len(m.vertices)
    code = _round_trip(np.asarray(m.faces), n)
    assert code.method == "edgebreaker"
    assert _bpv(code, n) <= 2.5
