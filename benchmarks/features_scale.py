"""Is sgw_region's row the same scale on two poses of one shape? The unit-box normalization is not intrinsic.

    python benchmarks/features_scale.py [--poses 01 07] [--regions 40]

Prints the area of each camel-gallop pose normalized to the unit box, then, for ``--regions`` regions of
pose A and the same regions on pose B (through the stored map ``B_to_A``), the median ratio B / A of each
part of the row (the wavelet band sums, the contour perimeters, the distance distributions), with the
perimeters in units of the unit box (``lengths="box"``, the method's) and of √area (the default). A part
with a ratio far from 1 makes the same region look different on another pose.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import MESHES, plain_table  # noqa: E402

CAMEL = MESHES / "camel-gallop"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--poses", nargs=2, default=["01", "07"], metavar=("A", "B"))
    ap.add_argument("--regions", type=int, default=40)
    args = ap.parse_args(argv)
    if not CAMEL.is_dir():
        print(f"camel-gallop meshes not found in {CAMEL}", file=sys.stderr)
        return 1

    from specframe import Mesh, Shape
    from specframe_features.sgw_region import SGWRegion

    poses = sorted(CAMEL.glob("camel-gallop-*.off"))
    print(plain_table(["pose", "area of the unit-box shape"],
                      [[p.stem[-2:], f"{Mesh.load(p).normalized('box').area:.4f}"] for p in poses]))
    a = Mesh.load(CAMEL / f"camel-gallop-{args.poses[0]}.off")
    b = Mesh.load(CAMEL / f"camel-gallop-{args.poses[1]}.off")
    to_a = np.loadtxt(CAMEL / "maps" / f"{int(args.poses[1])}_to_{int(args.poses[0])}", dtype=np.int64)
    on_b = {int(v): i for i, v in enumerate(to_a)}                  # a vertex of A -> one of its preimages on B
    step = max(1, a.n_vertices // (2 * args.regions))
    cent_a = np.array([v for v in range(0, a.n_vertices, step) if v in on_b][:args.regions])
    cent_b = np.array([on_b[int(v)] for v in cent_a])
    rows = []
    for lengths in ("box", "sqrt_area"):
        d = SGWRegion(radius=0.2, n_bands=6, lengths=lengths)
        ra, rb = d.describe(Shape(a), cent_a), d.describe(Shape(b), cent_b)
        parts = d._parts(ra)
        rows.append([lengths] + [f"{np.median(np.abs(rb[:, p]).sum(1) / np.abs(ra[:, p]).sum(1)):.3f}" for p in parts])
    print(f"\nmedian ratio pose {args.poses[1]} / pose {args.poses[0]} over {cent_a.size} regions")
    print(plain_table(["perimeters in", "wavelet band sums", "perimeters", "distance distributions"], rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
