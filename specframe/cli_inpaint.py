"""``specframe inpaint``, ``specframe repair`` and ``specframe fill-holes`` (chapter 4)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

EPILOG_INPAINT = """examples:
  specframe inpaint cow.obj --missing 0.2 --seed 0 -o cow-inpainted.obj --report
  specframe inpaint cow.obj --missing 0.5 --method lsm -o lsm.obj --json
  specframe inpaint scan.ply --unknown bad-vertices.txt --method sparse_smooth -o fixed.ply
  specframe inpaint fandisk.obj --missing 0.2 --dictionary mhb --dictionary-param fraction=0.5 --solver omp -o f.obj

methods: sparse (the dissertation: l1 on the MHB of the graph Laplacian; any dictionary/solver),
sparse_smooth (sparse estimate + thin-plate interpolation of its residual), lsm (least-squares meshes,
w = 1000), harmonic, thin_plate (bi-Laplacian). The positions of unknown vertices are never read.
The RMSE is over the unknown vertices, against their input positions, after scaling the input into
the unit cube: with --missing the input is the truth, so it is the method's error metric."""

EPILOG_REPAIR = """examples:
  specframe repair cube.obj --region ball:120:0.3 -o repaired.obj
  specframe repair fandisk.obj --region geodesic:500:0.05 --method thin_plate -o tp.obj --render tp.png
  specframe repair mesh.ply --region file:damaged.txt -o repaired.ply

regions: ids:3,17,42 | file:PATH (vertex ids, or one 0/1 per vertex) | ball:VERTEX:RADIUS |
geodesic:VERTEX:RADIUS | point:X,Y,Z:RADIUS (radii in the mesh's units)."""

EPILOG_HOLES = """examples:
  specframe fill-holes stanford-bunny.obj -o bunny-filled.obj --report
  specframe fill-holes scan.ply --max-hole-edges 200 --keep-longest -o filled.ply
  specframe fill-holes mesh.obj --method cgal -o cgal.obj        # CGAL's refine-and-fair (pip install cgal)

methods: sparse (Liepa triangulation and refinement, then the inserted vertices by sparse recovery
with the original vertices known), thin_plate (the same patches, bi-Laplacian fairing), cgal (CGAL's
triangulate_refine_and_fair_hole). Every filled hole is checked: no boundary edge left, manifold,
no self-intersection; a hole that fails is reported with its size and place and left open."""


def _add_mesh_io(p: argparse.ArgumentParser) -> None:
    p.add_argument("mesh", metavar="MESH")
    p.add_argument("-o", "--output", required=True, help="mesh file to write")
    p.add_argument("--merge-vertices", action="store_true", help="merge vertices at identical positions first")


def _add_pipeline_options(p: argparse.ArgumentParser) -> None:
    from .tasks.inpaint import DEFAULT_FRACTION, DEFAULT_MAX_EIGENVECTORS, METHODS

    p.add_argument("--method", default="sparse", choices=METHODS, help="inpainting method (default sparse)")
    p.add_argument("--dictionary", default="mhb", help="dictionary of the sparse methods (default mhb)")
    p.add_argument("--solver", default="l1", help="solver of the sparse methods (default l1)")
    p.add_argument("--fraction", type=float, default=None,
                   help=f"MHB size as a fraction of the vertices (default {DEFAULT_FRACTION}, at most "
                        f"{DEFAULT_MAX_EIGENVECTORS} eigenvectors)")
    p.add_argument("--channels", default="separate", choices=["separate", "joint"],
                   help="code x, y, z each on its own or with one shared support")
    p.add_argument("--dictionary-param", action="append", metavar="KEY=VALUE", help="a dictionary parameter")
    p.add_argument("--solver-param", action="append", metavar="KEY=VALUE", help="a solver parameter")
    p.add_argument("--render", metavar="PNG", help="draw the input and the result coloured by per-vertex change")
    p.add_argument("--report", action="store_true", help="print the full report")


def _pipeline_kwargs(args) -> dict:
    from .cli_tasks import parse_params

    dparams = parse_params(args.dictionary_param, "dictionary")
    if args.fraction is not None:
        dparams["fraction"] = args.fraction
    return dict(method=args.method, dictionary=args.dictionary, dictionary_params=dparams, solver=args.solver,
                solver_params=parse_params(args.solver_param, "solver"), channels=args.channels)


def _finish(args, mesh, result, extra: dict, title: str):
    from .cli import Output

    path = result.result_mesh.save(args.output)
    report = result.report
    data = {"mesh": mesh.source, "output": str(path), **report.to_dict(), **extra}
    lines = [f"wrote {path}: {report.n_unknown:,} vertices estimated by {report.method}"
             + (f", RMSE {report.rmse:.4e} (unit cube)" if np.isfinite(report.rmse) else "")]
    if args.report:
        lines.append(str(report))
    if args.render:
        from .render import render_comparison
        from .tasks.inpaint import unit_cube_side

        side = unit_cube_side(mesh.vertices)
        errors = np.linalg.norm(result.vertices - mesh.vertices, axis=1) / side
        out = render_comparison(args.render, mesh.vertices / side, result.vertices / side, mesh.faces, errors,
                                titles=(f"input ({Path(str(args.mesh)).name})", title))
        data["render"] = str(out)
        lines.append(f"wrote {out}")
    return Output(data, "\n".join(lines))


def cmd_inpaint(args):
    from .cli import load_mesh
    from .errors import ParameterError
    from .tasks.inpaint import inpaint
    from .tasks.regions import random_unknown, read_vertex_file

    mesh = load_mesh(args.mesh, args.merge_vertices)
    if (args.missing is None) == (args.unknown is None):
        raise ParameterError("give --missing RATIO (random unknown vertices) or --unknown FILE (vertex ids), one of them")
    unknown = (random_unknown(mesh.n_vertices, args.missing, args.seed) if args.missing is not None
               else read_vertex_file(args.unknown, mesh.n_vertices))
    result = inpaint(mesh, ~unknown, truth=mesh.vertices, **_pipeline_kwargs(args))
    extra = {"missing": args.missing, "seed": args.seed, "unknown_file": args.unknown}
    return _finish(args, mesh, result, extra, f"{args.method}: {int(unknown.sum()):,} unknown")


def cmd_repair(args):
    from .cli import load_mesh
    from .tasks.inpaint import inpaint
    from .tasks.regions import describe_region, parse_region

    mesh = load_mesh(args.mesh, args.merge_vertices)
    region = parse_region(args.region, mesh)
    result = inpaint(mesh, ~region, truth=mesh.vertices, **_pipeline_kwargs(args))
    return _finish(args, mesh, result, {"region": describe_region(region, mesh)}, f"{args.method}: region replaced")


def cmd_fill_holes(args):
    from .cli import Output, load_mesh
    from .tasks.inpaint import fill_and_inpaint

    mesh = load_mesh(args.mesh, args.merge_vertices)
    kwargs = _pipeline_kwargs(args)
    method = kwargs.pop("method")
    result = fill_and_inpaint(mesh, method=method, max_edges=args.max_hole_edges, keep_longest=args.keep_longest,
                              **kwargs)
    path = result.mesh.save(args.output)
    data = {"mesh": mesh.source, "method": method, "output": str(path), **result.to_dict()}
    lines = [f"wrote {path}", result.fill.summary()]
    if args.report and result.estimate is not None:
        lines.append(str(result.estimate))
    if args.render:
        from .render import render_mesh

        out = render_mesh(args.render, result.mesh.vertices, result.mesh.faces,
                          result.fill.new_vertices.astype(float),
                          title=f"{len(result.fill.filled)} holes filled ({method})")
        data["render"] = str(out)
        lines.append(f"wrote {out}")
    return Output(data, "\n".join(lines))


def add_parsers(sub, common: argparse.ArgumentParser, fmt) -> None:
    """Register ``inpaint``, ``repair`` and ``fill-holes`` on the ``specframe`` sub-parsers."""
    p = sub.add_parser("inpaint", parents=[common], formatter_class=fmt, help="recover missing vertex positions",
                       description="Estimate the positions of unknown vertices from the known ones (chapter 4): "
                                   "sparse recovery in a dictionary built from the connectivity, or a baseline.",
                       epilog=EPILOG_INPAINT)
    _add_mesh_io(p)
    p.add_argument("--missing", type=float, help="ratio of vertices picked at random as unknown, e.g. 0.2")
    p.add_argument("--seed", type=int, default=0, help="seed of the random choice (default 0)")
    p.add_argument("--unknown", metavar="FILE", help="text file of vertex ids to treat as unknown")
    _add_pipeline_options(p)
    p.set_defaults(handler=cmd_inpaint)

    p = sub.add_parser("repair", parents=[common], formatter_class=fmt, help="replace a damaged region",
                       description="Replace the positions of a region (ids, a file, a ball) by their estimate "
                                   "from the rest of the shape.", epilog=EPILOG_REPAIR)
    _add_mesh_io(p)
    p.add_argument("--region", required=True, help="the region to replace (see below)")
    _add_pipeline_options(p)
    p.set_defaults(handler=cmd_repair)

    p = sub.add_parser("fill-holes", parents=[common], formatter_class=fmt, help="fill the holes of a mesh",
                       description="Detect holes (boundary loops), triangulate and refine them, and estimate the "
                                   "inserted vertices.", epilog=EPILOG_HOLES)
    _add_mesh_io(p)
    p.add_argument("--max-hole-edges", type=int, default=None, help="leave loops with more edges open")
    p.add_argument("--keep-longest", action="store_true", help="leave the longest loop open (an intended boundary)")
    _add_pipeline_options(p)
    p.set_defaults(handler=cmd_fill_holes, method="sparse")
    for action in p._actions:  # fill-holes has its own method choices
        if action.dest == "method":
            action.choices = ["sparse", "sparse_smooth", "thin_plate", "cgal"]
            action.help = "sparse (default), sparse_smooth, thin_plate or cgal (CGAL's refine and fair)"
