"""``specframe inpaint``, ``specframe repair`` and ``specframe fill-holes`` (chapter 4).

The plugin's hook module (entry-point group ``specframe.hooks``): :func:`specframe_add_commands`
adds the three commands to the ``specframe`` command line, with the options every command takes
(``--json``, ``--debug``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from specframe.cli.output import FORMATTER, common_options
from specframe.mesh.topology import referenced
from specframe.plugin.hooks import hookimpl

EPILOG_INPAINT = """examples:
  specframe inpaint cow.obj --missing 0.2 --seed 0 -o cow-inpainted.obj --report
  specframe inpaint cow.obj --missing 0.5 --method lsm -o lsm.obj --json
  specframe inpaint scan.ply --unknown bad-vertices.txt -o fixed.ply
  specframe inpaint fandisk.obj --missing 0.2 --method sparse --dictionary-param fraction=0.5 --solver omp -o f.obj

methods (what each is best at, docs/benchmarks.md#inpainting):
  joint (default)  one objective: data fit + frequency-weighted l1 on the MHB + Laplacian energy,
                   plus the thin-plate interpolation of its residual, parameters by cross-validation
                   on held-back known vertices; it falls back to thin-plate where the dictionary does
                   not lower the held-back error: ties LSM on random missing vertices (within ~1 %,
                   never more than 5 % below), below the smoothing baselines on some small damaged
                   regions; slower (eigenbases and cross-validation: 5-8 s at 8k vertices)
  sparse           the dissertation (l1 on the MHB; any --dictionary/--solver): sparse codes, not accuracy
  sparse_smooth    sparse estimate + thin-plate interpolation of its residual
  lsm              least-squares meshes (w = 1000): fast smooth recovery, a fraction of a second at 48k vertices
  thin_plate       bi-Laplacian interpolation (LSM's limit); harmonic: membrane (flat patches)
--mode auto runs joint/sparse on local patches (one per damaged region, its own dictionary) above
5000 vertices, on the whole mesh below. The positions of unknown vertices are never read.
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

methods (what each is best at, docs/benchmarks.md#inpainting):
  fair (default)  Liepa triangulation and refinement, then cotangent bi-Laplacian fairing of the inserted
                  vertices (weights of the refined patch, recomputed 3 times): the closest to the original
                  surface measured on cut disks; pure Python, any mesh
  cgal            CGAL's triangulate_refine_and_fair_hole (pip install cgal; manifold meshes only)
  joint           the same patches, the inserted vertices by the joint recovery (one local patch per hole)
  sparse          the dissertation's sparse recovery; sparse_smooth; thin_plate (uniform bi-Laplacian)
Every filled hole is checked: no boundary edge left, manifold,
no self-intersection; a hole that fails is reported with its size and place and left open."""


#: ``--seed`` takes an integer in ``0 .. 2**32 - 1``.
SEED_LIMIT = 2**32
#: The picture options' format.
PICTURE_SUFFIXES = (".png",)


def _add_mesh_io(p: argparse.ArgumentParser) -> None:
    p.add_argument("mesh", metavar="MESH")
    p.add_argument("-o", "--output", required=True, help="mesh file to write (.obj .off .ply .stl; not the input)")
    p.add_argument("--merge-vertices", action="store_true", help="merge vertices at identical positions first")


def _add_pipeline_options(p: argparse.ArgumentParser) -> None:
    from specframe_inpainting.inpaint import DEFAULT_FRACTION, DEFAULT_MAX_EIGENVECTORS, DEFAULT_METHOD, METHODS

    p.add_argument("--method", default=DEFAULT_METHOD, choices=METHODS,
                   help=f"inpainting method (default {DEFAULT_METHOD}; see below)")
    p.add_argument("--mode", default="auto", choices=["auto", "global", "local"],
                   help="one dictionary of the whole mesh, one per damaged region (local patches), or auto: "
                        "local above 5000 vertices for joint/sparse/sparse_smooth")
    p.add_argument("--dictionary", default="mhb", help="dictionary of the sparse methods (default mhb)")
    p.add_argument("--solver", default="l1", help="solver of the sparse methods (default l1; joint solves its own "
                                                  "objective by coordinate descent)")
    p.add_argument("--fraction", type=float, default=None,
                   help=f"MHB size as a fraction of the vertices, in (0, 1] (default {DEFAULT_FRACTION}, at most "
                        f"{DEFAULT_MAX_EIGENVECTORS} eigenvectors)")
    p.add_argument("--channels", default="separate", choices=["separate", "joint"],
                   help="code x, y, z each on its own or with one shared support")
    p.add_argument("--dictionary-param", action="append", metavar="KEY=VALUE", help="a dictionary parameter")
    p.add_argument("--solver-param", action="append", metavar="KEY=VALUE", help="a solver parameter")
    p.add_argument("--render", metavar="PNG", help="draw the input and the result coloured by per-vertex change")
    p.add_argument("--report", action="store_true", help="print the full report")


# --- checks before any work -----------------------------------------------------------------------


def _check_fraction(value: float | None) -> None:
    from specframe.errors import ParameterError

    if value is not None and not (np.isfinite(value) and 0.0 < value <= 1.0):
        raise ParameterError(f"--fraction {value:g}: the MHB size must be a fraction of the vertices in (0, 1], "
                             "e.g. --fraction 0.3")


def _check_missing(value: float | None) -> None:
    from specframe.errors import ParameterError

    if value is not None and not (np.isfinite(value) and 0.0 < value < 1.0):
        raise ParameterError(f"--missing {value:g}: the fraction of vertices to hide must lie strictly between 0 and 1, "
                             "e.g. --missing 0.2")


def _check_seed(value: int) -> None:
    from specframe_inpainting.regions import check_seed

    check_seed(value, "--seed", upper=SEED_LIMIT)


def _region_file(spec: str | None) -> str | None:
    """The path of a ``file:PATH`` region spec (an input the outputs must not overwrite), else None."""
    if not isinstance(spec, str):
        return None
    kind, sep, body = spec.partition(":")
    return body.strip() if sep and kind.strip().lower() == "file" and body.strip() else None


def _check_files(args, extra_inputs=()) -> None:
    """Before any work: the mesh (unless ``gen:``) and every other input are files that can be read
    safely, and every output can be written without overwriting an input or another output."""
    from specframe.mesh import generators as shapes
    from specframe.cli.output import check_outputs
    from specframe.errors import MeshFileError, MeshFileNotFoundError, ParameterError
    from specframe._util.files import checked_input
    from specframe.mesh.io import WRITE_FORMATS

    if not shapes.is_spec(args.mesh):
        checked_input(args.mesh, what="mesh", error=MeshFileError, not_found=MeshFileNotFoundError)
    for path, what in extra_inputs:
        if path is not None:
            checked_input(path, what=what, error=ParameterError)
    check_outputs([args.mesh, *(path for path, _ in extra_inputs)],
                  [("-o", args.output, "mesh", WRITE_FORMATS), ("--render", args.render, "picture", PICTURE_SUFFIXES)])


def _check_split(unknown: np.ndarray, source: str) -> None:
    """A request must leave something to estimate and something known to estimate it from."""
    from specframe.errors import ParameterError

    n, k = unknown.size, int(unknown.sum())
    if k == 0:
        raise ParameterError(f"{source} marks none of the mesh's {n} vertices unknown: there is nothing to "
                             "estimate; mark at least one vertex")
    if k == n:
        raise ParameterError(f"{source} marks all {n} vertices of the mesh unknown: no vertex is left known to "
                             "estimate them from; leave at least one vertex of every component known")


def _pipeline_kwargs(args) -> dict:
    from specframe.cli.output import parse_params

    dparams = parse_params(args.dictionary_param, "dictionary")
    if args.fraction is not None:
        dparams["fraction"] = args.fraction
    return dict(method=args.method, dictionary=args.dictionary, dictionary_params=dparams, solver=args.solver,
                solver_params=parse_params(args.solver_param, "solver"), channels=args.channels, mode=args.mode)


def _progress(args, desc: str):
    """``(update(done, total), close())``: a tqdm bar on stderr, silent with --json or off a terminal."""
    from tqdm import tqdm

    bar = None

    def update(done: int, total: int) -> None:
        nonlocal bar
        if bar is None:
            bar = tqdm(total=total, desc=desc, unit="patch" if total > 1 else "step", file=sys.stderr,
                       disable=True if getattr(args, "json", False) else None, leave=False)
        bar.update(done - bar.n)

    def close() -> None:
        if bar is not None:
            bar.close()

    return update, close


def _finish(args, mesh, result, extra: dict, title: str):
    from specframe.cli.output import Output

    path = result.result_mesh.save(args.output)
    report = result.report
    data = {"mesh": mesh.source, "output": str(path), **report.to_dict(), **extra}
    lines = [f"wrote {path}: {report.n_unknown:,} vertices estimated by {report.method}"
             + (f", RMSE {report.rmse:.4e} (unit cube)" if np.isfinite(report.rmse) else "")]
    if args.report:
        lines.append(str(report))
    if args.render:
        from specframe.mesh.render import render_comparison
        from specframe_inpainting.inpaint import unit_cube_side

        side = unit_cube_side(mesh.vertices)
        errors = np.linalg.norm(result.vertices - mesh.vertices, axis=1) / side
        out = render_comparison(args.render, mesh.vertices / side, result.vertices / side, mesh.faces, errors,
                                titles=(f"input ({Path(str(args.mesh)).name})", title))
        data["render"] = str(out)
        lines.append(f"wrote {out}")
    return Output(data, "\n".join(lines))


def _random_unknown(mesh, ratio: float, seed: int) -> np.ndarray:
    """``round(ratio · m)`` of the ``m`` vertices faces use (one no face uses has nothing to be
    estimated from), as an ``(n,) bool`` mask; the same set as ``random_unknown(n, ...)`` when every
    vertex is used."""
    from specframe_inpainting.regions import random_unknown

    ids = np.flatnonzero(referenced(mesh.faces, mesh.n_vertices))
    if ids.size == 0:
        from specframe.errors import ParameterError

        raise ParameterError("--missing: the mesh has no face, so no vertex can be estimated from another")
    mask = np.zeros(mesh.n_vertices, dtype=bool)
    mask[ids[random_unknown(ids.size, ratio, seed, what="--missing")]] = True
    return mask


def cmd_inpaint(args):
    from specframe.plugin.hooks import load_mesh
    from specframe.errors import ParameterError
    from specframe_inpainting.inpaint import inpaint
    from specframe_inpainting.regions import read_vertex_file

    if (args.missing is None) == (args.unknown is None):
        raise ParameterError("give --missing RATIO (random unknown vertices) or --unknown FILE (vertex ids), one of them")
    _check_missing(args.missing)
    _check_seed(args.seed)
    _check_fraction(args.fraction)
    _check_files(args, [(args.unknown, "vertex list")])
    kwargs = _pipeline_kwargs(args)
    mesh = load_mesh(args.mesh, args.merge_vertices)
    if args.missing is not None:
        unknown = _random_unknown(mesh, args.missing, args.seed)
    else:
        unknown = read_vertex_file(args.unknown, mesh.n_vertices)
        _check_split(unknown, f"--unknown {args.unknown}")
    update, close = _progress(args, f"inpaint ({args.method})")
    try:
        result = inpaint(mesh, ~unknown, truth=mesh.vertices, progress=update, **kwargs)
    finally:
        close()
    extra = {"missing": args.missing, "seed": args.seed, "unknown_file": args.unknown}
    return _finish(args, mesh, result, extra, f"{args.method}: {int(unknown.sum()):,} unknown")


def cmd_repair(args):
    from specframe.plugin.hooks import load_mesh
    from specframe_inpainting.inpaint import inpaint
    from specframe_inpainting.regions import describe_region, parse_region

    _check_fraction(args.fraction)
    _check_files(args, [(_region_file(args.region), "vertex list")])
    kwargs = _pipeline_kwargs(args)
    mesh = load_mesh(args.mesh, args.merge_vertices)
    region = parse_region(args.region, mesh, allow_all=False)
    update, close = _progress(args, f"repair ({args.method})")
    try:
        result = inpaint(mesh, ~region, truth=mesh.vertices, progress=update, **kwargs)
    finally:
        close()
    return _finish(args, mesh, result, {"region": describe_region(region, mesh)}, f"{args.method}: region replaced")


def cmd_fill_holes(args):
    from specframe.cli.output import Output
    from specframe.plugin.hooks import load_mesh
    from specframe.errors import ParameterError
    from specframe_inpainting.inpaint import fill_and_inpaint

    if args.max_hole_edges is not None and args.max_hole_edges < 3:
        raise ParameterError(f"--max-hole-edges {args.max_hole_edges}: a hole has at least 3 edges; give 3 or more "
                             "(loops with more edges are left open)")
    _check_fraction(args.fraction)
    _check_files(args)
    kwargs = _pipeline_kwargs(args)
    method = kwargs.pop("method")
    if kwargs["mode"] == "auto":  # holes are damaged regions: one local patch each (fill_and_inpaint's default)
        kwargs.pop("mode")
    mesh = load_mesh(args.mesh, args.merge_vertices)
    update, close = _progress(args, f"fill-holes ({method})")
    try:
        result = fill_and_inpaint(mesh, method=method, max_edges=args.max_hole_edges, keep_longest=args.keep_longest,
                                  progress=update, **kwargs)
    finally:
        close()
    path = result.mesh.save(args.output)
    data = {"mesh": mesh.source, "method": method, "output": str(path), **result.to_dict()}
    lines = [f"wrote {path}", result.fill.summary()]
    if args.report and result.estimate is not None:
        lines.append(str(result.estimate))
    if args.render:
        from specframe.mesh.render import render_mesh

        out = render_mesh(args.render, result.mesh.vertices, result.mesh.faces,
                          result.fill.new_vertices.astype(float),
                          title=f"{len(result.fill.filled)} holes filled ({method})")
        data["render"] = str(out)
        lines.append(f"wrote {out}")
    return Output(data, "\n".join(lines))


@hookimpl
def specframe_add_commands(subparsers) -> None:
    """Add ``inpaint``, ``repair`` and ``fill-holes`` to the ``specframe`` sub-parsers."""
    sub, common, fmt = subparsers, common_options(), FORMATTER
    p = sub.add_parser("inpaint", parents=[common], formatter_class=fmt, help="recover missing vertex positions",
                       description="Estimate the positions of unknown vertices from the known ones (chapter 4): "
                                   "sparse recovery in a dictionary built from the connectivity, or a baseline.",
                       epilog=EPILOG_INPAINT)
    _add_mesh_io(p)
    p.add_argument("--missing", type=float, help="ratio of vertices picked at random as unknown, in (0, 1), e.g. 0.2")
    p.add_argument("--seed", type=int, default=0, help="seed of the random choice, 0 to 2**32-1 (default 0)")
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
    p.add_argument("--max-hole-edges", type=int, default=None, help="leave loops with more edges open (3 or more)")
    p.add_argument("--keep-longest", action="store_true", help="leave the longest loop open (an intended boundary)")
    _add_pipeline_options(p)
    from specframe_inpainting.inpaint import DEFAULT_FILL_METHOD, FILL_METHODS

    p.set_defaults(handler=cmd_fill_holes, method=DEFAULT_FILL_METHOD)
    for action in p._actions:  # fill-holes has its own method choices
        if action.dest == "method":
            action.choices = list(FILL_METHODS)
            action.default = DEFAULT_FILL_METHOD
            action.help = (f"{DEFAULT_FILL_METHOD} (default: cotangent fairing of the refined patches), cgal (CGAL's "
                           "refine and fair), or an inpainting method for the inserted vertices: "
                           + ", ".join(m for m in FILL_METHODS if m not in ("fair", "cgal")))
