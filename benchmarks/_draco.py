"""Google Draco (through DracoPy) as the peer codec of the compression benchmark.

    python benchmarks/_draco.py [--bits 6 16] [--level 7] [MESH ...]

prints, for ``cow.obj`` and ``horse.ply`` (default), normalized to unit area first, a table of
``bits, file bytes, bpv_total, bpv_geometry, mean ‖v − v′‖`` for Draco's default (edgebreaker) mode.

What :func:`draco_roundtrip` measures, and how
------------------------------------------------
* **file size**: ``len(DracoPy.encode(V, F, quantization_bits=bits, compression_level=level))`` in
  Draco's *default* mode, i.e. edgebreaker connectivity coding, which reorders (and may duplicate
  or merge) vertices. ``preserve_order=True`` would keep the order but switches Draco to its
  sequential connectivity coder, whose files are 3.7–24× larger at level 7 (at 11 bits: cow 7.5 kB vs
  42.9 kB, horse 62.6 kB vs 668 kB; at 6 bits: horse 25.0 kB vs 600 kB), so it is not Draco's real size and is not used.
* **original vertex order**: Draco's decoded positions are lattice points
  ``origin + q · Δ``, ``Δ = range / (2^bits − 1)``, where ``origin`` is the bounding-box minimum and
  ``range`` the bounding box's largest extent (Draco's defaults, computed on the float32 input).
  Each vertex is quantized to its nearest lattice point, and the decoded points are a subset of the
  lattice containing it, so the decoded point nearest to a vertex is its own (lattice Voronoi cell
  argument) — up to ties: on symmetric meshes many vertices lie exactly half-way between two lattice
  points (an icosphere at 3 bits: 90 of 642 vertices), where Draco rounds up and "nearest" is
  arbitrary. So the assignment replicates Draco's quantization in float32 arithmetic
  (:func:`_draco_quantized`) and looks the replicated point up among the decoded points
  (``scipy.spatial.cKDTree``; it must be found exactly — found so for bits 2..20 on cow, horse,
  icosphere, bumpy sphere and torus; if a Draco build ever rounds differently it falls back to the
  plain nearest decoded point and says so in ``exact_replica``). Checked on every call: the largest
  vertex-to-assigned-point distance is ≤ ½·√3·Δ (half the cell diagonal) plus a float32 allowance,
  and — because several vertices may share a cell at low bits (then which of the coincident
  decoded points is picked does not matter: their positions are equal) — the faces are
  cross-checked: the multiset of original faces written as triples of integer lattice cells,
  rotation-normalized, must equal that of Draco's decoded faces. A failed check raises
  ``AssertionError``. Draco's builder merges vertices with bit-identical float32 positions and
  edgebreaker splits non-manifold vertices (cow: 2,903 vertices in, 2,904 points out); neither
  disturbs the mapping.
* **connectivity bytes**: Draco's file mixes connectivity and positions. Encoding the faces with
  all positions equal is refused ("All triangles are degenerate": DracoPy's triangle-soup builder
  merges equal positions into one point, which collapses every face). So the connectivity is encoded
  with *distinct but tiny* positions ``(i·1e−30, 0, 0)`` (distinct as float32, so nothing is
  merged; the decoded face count is checked) and an explicit ``quantization_range=1``, origin 0: every
  position falls into lattice cell 0, every prediction residual is 0 and the position payload costs
  next to nothing. Edgebreaker's traversal depends on the connectivity only, so this file is the
  connectivity plus the fixed headers (file header, attribute and prediction-scheme headers: the
  whole file of a single triangle is 69 bytes). It is independent of ``bits`` (checked: cow 905 B,
  horse 9,059 B at every bits from 6 to 16).
  ``geometry_bytes = file_bytes − connectivity_bytes`` is then the per-vertex position payload.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import MESHES  # noqa: E402  (benchmarks run as scripts)

DEFAULT_LEVEL = 7
_TINY = 1e-30  # spacing of the connectivity-only positions: distinct in float32, all in lattice cell 0


def _dracopy():
    try:
        import DracoPy
    except ImportError:  # pragma: no cover - depends on the environment
        raise SystemExit("the Draco peer needs DracoPy: pip install DracoPy") from None
    return DracoPy


def _draco_quantized(V: np.ndarray, bits: int) -> tuple[np.ndarray, float]:
    """Draco's default position quantization of ``V (n, 3)``, replicated in float32 arithmetic.

    As Draco's ``AttributeQuantizationTransform`` / ``Quantizer`` / ``Dequantizer`` do it: origin =
    per-axis minimum, range = largest extent, ``q = floor((v − origin) · (2^bits − 1)/range + 0.5)``,
    decoded ``q · (range/(2^bits − 1)) + origin``. Returns ``(decoded (n, 3) float64, step Δ)``.
    Replicating it (rather than only taking the lattice point nearest to each vertex) matters on
    symmetric meshes, where many vertices lie exactly half-way between two lattice points (an
    icosphere at 3 bits: 90 of 642) and "nearest" is a tie that Draco breaks upwards.
    """
    V32 = np.asarray(V, dtype=np.float32)
    if len(V32) == 0:
        return np.zeros((0, 3)), 1.0
    lo = V32.min(axis=0)
    rng = np.float32((V32.max(axis=0) - lo).max())
    if rng == 0:
        rng = np.float32(1.0)
    maxq = np.float32(2 ** int(bits) - 1)
    q = np.floor((V32 - lo) * (maxq / rng) + np.float32(0.5))
    decoded = q.astype(np.float32) * (rng / maxq) + lo
    return decoded.astype(np.float64), float(rng / maxq)


def connectivity_bytes(F: np.ndarray, n_vertices: int, *, bits: int = 11,
                       compression_level: int = DEFAULT_LEVEL) -> int:
    """Bytes of a Draco file of the faces ``F (f, 3)`` whose positions cost (next to) nothing.

    See the module docstring: positions ``(i·1e−30, 0, 0)`` are distinct (no merging) and all
    quantize to lattice cell 0 with ``quantization_range=1``; what remains is connectivity + headers.
    """
    DracoPy = _dracopy()
    T = np.zeros((int(n_vertices), 3), dtype=np.float64)
    T[:, 0] = np.arange(int(n_vertices)) * _TINY
    buf = DracoPy.encode(T, np.asarray(F, dtype=np.uint32), quantization_bits=int(bits),
                         compression_level=int(compression_level), quantization_range=1.0,
                         quantization_origin=np.zeros(3))
    decoded = DracoPy.decode(buf)
    n_faces = len(np.asarray(decoded.faces).reshape(-1, 3))
    assert n_faces == len(F), f"Draco dropped faces of the connectivity-only mesh ({n_faces} of {len(F)})"
    return len(buf)


def _face_keys(cells: np.ndarray, faces: np.ndarray) -> Counter:
    """Multiset of faces as triples of integer lattice cells, each face rotated to a canonical start.

    The canonical rotation is the smallest (as bytes) of the face's three rotations, so orientation
    counts but the starting corner does not (also when two corners share a cell).
    """
    tri = np.ascontiguousarray(cells[faces].reshape(len(faces), 9))
    rotations = [tri, np.roll(tri, -3, axis=1), np.roll(tri, -6, axis=1)]
    as_bytes = [[row.tobytes() for row in r] for r in rotations]
    return Counter(min(a, b, c) for a, b, c in zip(*as_bytes))


def draco_roundtrip(V: np.ndarray, F: np.ndarray, bits: int, *,
                    compression_level: int = DEFAULT_LEVEL) -> dict:
    """Encode ``V (n, 3)``/``F (f, 3)`` with Draco's default (edgebreaker) mode and decode it.

    Returns a dict: ``bits``; ``file_bytes``; ``decoded (n, 3) float64`` (the decoded positions in the
    ORIGINAL vertex order); ``connectivity_bytes`` and ``geometry_bytes`` (see the module docstring);
    ``seconds_encode``, ``seconds_decode``; ``bpv_total = 8·file_bytes/n`` and
    ``bpv_geometry = 8·geometry_bytes/n``; ``max_cell_distance`` (largest vertex-to-assigned-point
    distance, in units of the quantization step Δ; ≤ √3/2), ``step`` (Δ) and ``exact_replica`` (True
    when the float32 replica of Draco's quantization found every vertex's decoded point exactly).
    """
    DracoPy = _dracopy()
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    n = len(V)
    bits = int(bits)

    start = time.perf_counter()
    buf = DracoPy.encode(V, F.astype(np.uint32), quantization_bits=bits,
                         compression_level=int(compression_level))
    seconds_encode = time.perf_counter() - start
    start = time.perf_counter()
    out = DracoPy.decode(buf)
    seconds_decode = time.perf_counter() - start
    P = np.asarray(out.points, dtype=np.float64).reshape(-1, 3)
    G = np.asarray(out.faces, dtype=np.int64).reshape(-1, 3)

    from scipy.spatial import cKDTree

    tree = cKDTree(P)
    predicted, step = _draco_quantized(V, bits)
    miss, index = tree.query(predicted, k=1)
    replica = bool(n == 0 or miss.max() <= 1e-6 * step)
    if not replica:  # this Draco build rounds differently: use the lattice Voronoi argument alone
        _, index = tree.query(V, k=1)
    decoded = P[index]
    dist = np.linalg.norm(decoded - V, axis=1)
    V32 = V.astype(np.float32)
    origin = V32.min(axis=0).astype(np.float64) if n else np.zeros(3)
    extent = float(np.abs(V32).max()) if n else 0.0
    allowance = 1e-4 * step + 8 * np.finfo(np.float32).eps * extent
    max_dist = float(dist.max()) if n else 0.0
    assert max_dist <= 0.5 * np.sqrt(3) * step + allowance, (
        f"Draco correspondence: a vertex is {max_dist / step:.3f} quantization steps from its "
        f"assigned decoded point (the lattice argument allows at most {0.5 * np.sqrt(3):.3f})")

    # cross-check through the faces: same multiset of faces on the lattice
    cells_orig = np.rint((decoded - origin) / step).astype(np.int64)
    cells_dec = np.rint((P - origin) / step).astype(np.int64)
    # (faces with two bit-identical float32 corners are merged away by Draco's builder: leave them out)
    c32 = V32[F]
    kept = ~((c32[:, 0] == c32[:, 1]).all(1) | (c32[:, 1] == c32[:, 2]).all(1) | (c32[:, 2] == c32[:, 0]).all(1))
    assert _face_keys(cells_orig, F[kept]) == _face_keys(cells_dec, G), (
        "Draco correspondence: the original faces, written on the assigned decoded points, are not "
        "Draco's decoded faces")

    conn = connectivity_bytes(F, n, bits=bits, compression_level=compression_level)
    geometry = len(buf) - conn
    return {
        "bits": bits,
        "file_bytes": len(buf),
        "decoded": decoded,
        "connectivity_bytes": conn,
        "geometry_bytes": geometry,
        "seconds_encode": seconds_encode,
        "seconds_decode": seconds_decode,
        "bpv_total": 8.0 * len(buf) / n,
        "bpv_geometry": 8.0 * geometry / n,
        "max_cell_distance": max_dist / step,
        "step": step,
        "exact_replica": replica,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("meshes", nargs="*", type=Path,
                        default=[MESHES / "cow.obj", MESHES / "horse.ply"])
    parser.add_argument("--bits", type=int, nargs=2, default=(6, 16), metavar=("LO", "HI"))
    parser.add_argument("--level", type=int, default=DEFAULT_LEVEL, help="Draco compression level 0..10")
    args = parser.parse_args(argv)

    from specframe import Mesh

    for path in args.meshes:
        mesh = Mesh.load(path).normalized("area")
        V, F = np.asarray(mesh.vertices), np.asarray(mesh.faces)
        print(f"\n{path.name}: {len(V)} vertices, {len(F)} faces, unit area, Draco level {args.level} (edgebreaker)")
        print(f"{'bits':>4} {'bytes':>8} {'conn B':>7} {'bpv_total':>9} {'bpv_geom':>9} "
              f"{'mean|v-v*|':>12} {'max/step':>8} {'enc ms':>7} {'dec ms':>7}")
        for bits in range(args.bits[0], args.bits[1] + 1):
            r = draco_roundtrip(V, F, bits, compression_level=args.level)
            err = float(np.linalg.norm(r["decoded"] - V, axis=1).mean())
            print(f"{bits:>4} {r['file_bytes']:>8} {r['connectivity_bytes']:>7} {r['bpv_total']:>9.3f} "
                  f"{r['bpv_geometry']:>9.3f} {err:>12.3e} {r['max_cell_distance']:>8.3f} "
                  f"{1e3 * r['seconds_encode']:>7.1f} {1e3 * r['seconds_decode']:>7.1f}"
                  + ("" if r["exact_replica"] else "  (order from nearest points: replica missed)"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
