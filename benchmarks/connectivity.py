"""Connectivity coding: Edgebreaker in traversal order against the order-preserving coder, lzma and Draco.

    python benchmarks/connectivity.py [--meshes NAME ...] [--repeat 3] [--markdown docs/benchmarks.md]

For each mesh (the shared meshes as loaded by ``trimesh.load(path, process=True, force="mesh")``,
and generated ones) prints the bits per vertex ``8 · bytes / n_vertices`` of

* ``edgebreaker``: ``encode_traversal(F, n).data`` (``specframe_compression.format.edgebreaker``),
  which reorders faces and vertices, and the method it chose (``edgebreaker`` or the ``faces`` fallback);
* ``faces``: the order-preserving ``encode_faces(F, n)`` of the ``.sfc`` format;
* ``lzma``: ``lzma.compress(F.astype(int32).tobytes(), preset=9 | EXTREME)``;
* ``Draco conn``: Draco's connectivity alone (``_draco.connectivity_bytes``: a file whose positions
  cost next to nothing, headers included) and ``Draco 6-bit``: Draco's whole file at 6 quantization
  bits, compression level 7 (DracoPy; ``-`` when it is not installed) — context figures;

and the best of ``--repeat`` wall-clock and CPU (``time.process_time``) times of ``encode_traversal``
and ``decode_traversal`` (one process, CPython; on a loaded machine the CPU times are the ones to read). Every round trip is checked: the decoded faces equal the encoder's, and,
mapped back through the vertex order, the input faces (as oriented triangles).
``shuffled`` rows are the same mesh with its faces in random order, each face rotated at random and
the vertices relabelled at random: the traversal does not depend on the input order.
"""

from __future__ import annotations

import argparse
import lzma
import os
import platform
import shlex
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import MESHES, cpu_model, md_table, plain_table, publish_section  # noqa: E402  (benchmarks run as scripts)

from specframe_compression.format.connectivity import encode_faces  # noqa: E402
from specframe_compression.format.edgebreaker import decode_traversal, encode_traversal  # noqa: E402

SECTION = "## Connectivity coding"
SHARED = ["cow.obj", "bunny-small.obj", "homer.obj", "fandisk.obj", "rocker-arm.obj", "horse.ply",
          "teapot.obj", "spot.obj", "stanford-bunny.obj"]
GENERATED = ["icosphere-5", "torus-96x48", "two-spheres", "horse-shuffled", "cow-shuffled"]
HEADER = ["mesh", "vertices", "faces", "edgebreaker bpv", "method", "faces bpv", "lzma bpv",
          "Draco conn bpv", "Draco 6-bit bpv", "encode s", "decode s", "encode CPU s", "decode CPU s"]


def _shuffled(V: np.ndarray, F: np.ndarray, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    n = len(V)
    perm = rng.permutation(n)  # old vertex i becomes perm[i]
    G = perm[F][rng.permutation(len(F))]
    rot = rng.integers(0, 3, len(G))
    rows = np.arange(len(G))
    G = np.stack([G[rows, (rot + j) % 3] for j in range(3)], axis=1)
    W = np.empty_like(V)
    W[perm] = V
    return W, G


def load(name: str) -> tuple[np.ndarray, np.ndarray]:
    """``(V, F)`` of a shared mesh file name or a generated mesh name (see GENERATED)."""
    import trimesh

    if name.endswith("-shuffled"):
        V, F = load(name[: -len("-shuffled")] + (".ply" if name.startswith("horse") else ".obj"))
        return _shuffled(V, F)
    if name == "icosphere-5":
        m = trimesh.creation.icosphere(subdivisions=5)
        return np.asarray(m.vertices), np.asarray(m.faces, dtype=np.int64)
    if name == "torus-96x48":
        m = trimesh.creation.torus(major_radius=1.0, minor_radius=0.35, major_sections=96, minor_sections=48)
        return np.asarray(m.vertices), np.asarray(m.faces, dtype=np.int64)
    if name == "two-spheres":
        from specframe.mesh import generators

        mesh = generators.two_spheres(subdivisions=4)
        return np.asarray(mesh.vertices), np.asarray(mesh.faces, dtype=np.int64)
    m = trimesh.load(MESHES / name, process=True, force="mesh")
    return np.asarray(m.vertices), np.asarray(m.faces, dtype=np.int64)


def _oriented(F: np.ndarray) -> np.ndarray:
    k = np.argmin(F, axis=1)
    rows = np.arange(len(F))
    R = np.stack([F[rows, (k + j) % 3] for j in range(3)], axis=1)
    return R[np.lexsort(R.T[::-1])]


def _draco(V, F) -> tuple[str, str]:
    try:
        import DracoPy
    except ImportError:
        return "-", "-"
    from _draco import connectivity_bytes

    n = len(V)
    conn = connectivity_bytes(F, n)
    whole = DracoPy.encode(V, F.astype(np.uint32), quantization_bits=6, compression_level=7)
    return f"{8 * conn / n:.2f}", f"{8 * len(whole) / n:.2f}"


def measure(name: str, repeat: int) -> list:
    V, F = load(name)
    n = len(V)
    enc_s, dec_s, enc_c, dec_c = [], [], [], []
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        code = encode_traversal(F, n)
        enc_s.append(time.perf_counter() - t)
        enc_c.append(time.process_time() - c)
        t, c = time.perf_counter(), time.process_time()
        G, n2 = decode_traversal(code.data)
        dec_s.append(time.perf_counter() - t)
        dec_c.append(time.process_time() - c)
    assert n2 == n and np.array_equal(G, code.faces), f"{name}: the decoder does not return the encoder's faces"
    assert np.array_equal(_oriented(code.vertex_order[G]), _oriented(F)), f"{name}: the faces are not the input's"
    faces_bpv = 8 * len(encode_faces(F, n)) / n
    lz = 8 * len(lzma.compress(F.astype(np.int32).tobytes(), preset=9 | lzma.PRESET_EXTREME)) / n
    dc, dw = _draco(V, F)
    return [name, f"{n:,}", f"{len(F):,}", f"{8 * len(code.data) / n:.2f}", code.method, f"{faces_bpv:.2f}",
            f"{lz:.1f}", dc, dw, f"{min(enc_s):.2f}", f"{min(dec_s):.2f}", f"{min(enc_c):.2f}", f"{min(dec_c):.2f}"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--meshes", nargs="+", default=None, help="shared file names or generated names")
    ap.add_argument("--repeat", type=int, default=3, help="timing repeats (the best is shown)")
    ap.add_argument("--markdown", metavar="PATH", help=f"write the section {SECTION!r} into PATH")
    args = ap.parse_args(argv)
    command = "python benchmarks/connectivity.py" + "".join(
        f" {shlex.quote(a)}" for a in (argv if argv is not None else sys.argv[1:]))
    names = args.meshes or [m for m in SHARED if (MESHES / m).exists()] + GENERATED
    started = datetime.now(timezone.utc)
    load_before = os.getloadavg()
    rows = []
    for name in names:
        rows.append(measure(name, args.repeat))
        print(plain_table(HEADER, rows[-1:]).splitlines()[-1], flush=True)
    load_after = os.getloadavg()
    print()
    print(plain_table(HEADER, rows))
    head = (
        f"`{command}` — {started:%Y-%m-%d %H:%M} UTC; {cpu_model()}, {os.cpu_count()} cores shared with other "
        f"jobs (load average {load_before[0]:.2f} before, {load_after[0]:.2f} after); Python "
        f"{platform.python_version()}, numpy {np.__version__}.\n\n"
        "bpv = 8 · bytes / vertices. *edgebreaker*: `encode_traversal` (faces and vertices reordered by the "
        "traversal; *method* `faces` is the order-preserving fallback); *faces*: the order-preserving "
        "`encode_faces`; *lzma*: `lzma.compress(F.astype(int32).tobytes(), preset=9|EXTREME)`; *Draco conn*: "
        "Draco's connectivity alone (headers included, `benchmarks/_draco.py`), *Draco 6-bit*: Draco's whole "
        "file at 6 quantization bits (level 7), for context. Times: the best of "
        f"{args.repeat} runs of `encode_traversal` / `decode_traversal`, one process, wall clock and CPU "
        "(`time.process_time`; read the CPU times when the load is above the 2 cores). *-shuffled*: random face "
        "order, rotations and vertex labels."
    )
    text = "\n\n".join([SECTION, head, md_table(HEADER, rows)]) + "\n"
    publish_section(args.markdown, SECTION, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
