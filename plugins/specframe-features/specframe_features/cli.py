"""``specframe detect`` and ``specframe describe``, added to the command line through the hook
``specframe_add_commands`` (entry-point group ``specframe.hooks``)."""

from __future__ import annotations

import os

from specframe.cli.output import FORMATTER, Output, check_outputs, common_options, parse_params
from specframe.plugin.hooks import hookimpl

from .detect import DEFAULT_DESCRIPTOR, DEFAULT_OVERLAP, DEFAULT_TOP
from .localize import DEFAULT_RADIUS
from .refine import DEFAULT_STEPS
from .regions import Scope
from .sampling import DEFAULT_SAMPLING

EPILOG_SCOPE = """the scope: the biharmonic distance field from --point, on the model scaled to the unit box, is
cut by round(max D / 0.05) contours; --contour N takes the N-th as the region's boundary (1 = nearest
the point; `specframe describe` prints how many there are), --radius R the level R · max D (0 < R < 1).
Regions around other centres take the same fraction of their own largest distance (section 5.5.1)."""

EPILOG_DETECT = """examples:
  specframe detect horse.ply --point 1200 --contour 3 --in horse.ply           # repeated features on one shape
  specframe detect cow.obj --point 100 --radius 0.2 --in cow.obj horse.ply --top 5 --json
  specframe detect q.ply --point 7 --contour 4 --in meshes/*.ply --jobs 2 --render top.png
  specframe detect q.ply --point 7 --radius 0.3 --in a.obj --descriptor patch_spectrum   # a baseline

descriptors: sgw_region (the default: wavelet band sums of the HKS, band-limited to the 300 eigenpairs,
contour perimeters in units of √area and distance distributions, eq. 5.4.9; the method's own setting:
--signal mean_curvature --descriptor-param spectrum=full --descriptor-param lengths=box), d2,
conformal_factor, sdf, patch_spectrum (specframe plugins --kind descriptor).
Scores are descriptor distances to the query region: lower is more similar. Vertex ids are 0-based,
in each file's own order.

""" + EPILOG_SCOPE

EPILOG_DESCRIBE = """examples:
  specframe describe cow.obj --point 100 --contour 3
  specframe describe cow.obj --point 100 --radius 0.25 --descriptor d2 --json

""" + EPILOG_SCOPE


def _scope(args) -> Scope:
    return Scope(contour=args.contour, radius=args.radius)


def _query_shape(spec: str):
    from specframe.plugin.hooks import load_mesh
    from specframe.spectral.shape import Shape

    return Shape(load_mesh(spec))


def cmd_detect(args):
    from .detect import detect

    check_outputs([args.query, *args.inputs], [("--render", args.render, "rendering", (".png",))])
    scope = _scope(args)
    shape = _query_shape(args.query)
    result = detect(shape, os.fspath(args.query), args.point, scope, list(args.inputs), descriptor=args.descriptor,
                    descriptor_params=parse_params(args.descriptor_param, "descriptor"), signal=args.signal,
                    sampling=args.sampling, top=args.top, overlap=args.overlap, jobs=args.jobs,
                    progress=not args.json, refine=args.refine, localize=args.localize)
    data = result.to_dict()
    q = result.query
    lines = [f"query: {q.mesh} point {q.point}, scope {q.level:.4g} ({q.fraction:.0%} of max distance "
             f"{q.max_distance:.4g}), {q.region.vertices.size} vertices; {result.n_candidates} candidates searched "
             f"in {result.seconds:.1f} s"]
    lines += [f"  {d.rank:>3}. {d.mesh}  centre {d.centre}  score {d.score:.4g}  ({d.n_vertices} vertices)"
              for d in result.detections]
    lines += [f"  skipped {m}: {e}" for m, e in result.failures]
    if args.render:
        from .render import render_detections

        path = render_detections(args.render, shape, result)
        data["render"] = str(path)
        lines.append(f"wrote {path}")
    return Output(data, "\n".join(lines))


def cmd_describe(args):
    from .describe import describe_region

    shape = _query_shape(args.mesh)
    data = describe_region(shape, os.fspath(args.mesh), args.point, _scope(args), args.descriptor,
                           parse_params(args.descriptor_param, "descriptor"), args.signal)
    s = data["scope"]
    text = (f"{data['mesh']} point {data['point']}: {s['contours']} contours across the model (max distance "
            f"{s['max_distance']:.4g}); scope {s['level']:.4g} = {s['fraction']:.0%}, {data['n_vertices']} vertices, "
            f"{s['n_bands']} bands\n{data['descriptor']} ({len(data['values'])} values): "
            + " ".join(f"{v:.4g}" for v in data["values"]))
    return Output(data, text)


def _add_scope(p) -> None:
    p.add_argument("--point", type=int, required=True, metavar="V", help="the query vertex (0-based, file order)")
    group = p.add_mutually_exclusive_group(required=True)
    group.add_argument("--contour", type=int, metavar="N", help="the contour that bounds the region (1 = nearest)")
    group.add_argument("--radius", type=float, metavar="R", help="the region's level as a fraction of max D, in (0, 1)")
    p.add_argument("--descriptor", default=DEFAULT_DESCRIPTOR, help=f"descriptor registry name (default {DEFAULT_DESCRIPTOR})")
    p.add_argument("--descriptor-param", action="append", metavar="KEY=VALUE",
                   help="a descriptor parameter (repeatable), e.g. metric=chi2")
    p.add_argument("--signal", default=None,
                   help="the signal sgw_region describes (default hks at 8 times; mean_curvature, the method's, "
                        "gaussian_curvature, ...); the method's own setting: --signal mean_curvature "
                        "--descriptor-param spectrum=full --descriptor-param lengths=box")


@hookimpl
def specframe_add_commands(subparsers) -> None:
    """Add ``detect`` and ``describe`` to the ``specframe`` sub-parsers."""
    common = common_options()
    p = subparsers.add_parser(
        "detect", parents=[common], formatter_class=FORMATTER, help="find regions similar to a query region",
        description="Rank the regions of one or more meshes by their similarity to a region of the query mesh "
                    "(a point and a contour of its biharmonic distance field), as chapter 5 of the method: "
                    "candidate centres by farthest-point sampling, a descriptor per candidate region, overlapping "
                    "detections (over 50%) removed.", epilog=EPILOG_DETECT)
    p.add_argument("query", metavar="QUERY", help="the query mesh (file or gen: shape)")
    _add_scope(p)
    p.add_argument("--in", dest="inputs", nargs="+", required=True, metavar="MESH", help="the meshes to search")
    p.add_argument("--sampling", type=float, default=DEFAULT_SAMPLING,
                   help=f"fraction of vertices taken as candidate centres, in (0, 1] (default {DEFAULT_SAMPLING}; 1 = all)")
    p.add_argument("--top", type=int, default=DEFAULT_TOP, help=f"detections to return (default {DEFAULT_TOP})")
    p.add_argument("--overlap", type=float, default=DEFAULT_OVERLAP,
                   help=f"reject a region sharing more than this fraction with a better one (default {DEFAULT_OVERLAP})")
    p.add_argument("--refine", type=int, default=DEFAULT_STEPS, metavar="STEPS",
                   help=f"move each detection's centre to the best-scoring vertex of its 2-ring, up to STEPS times, "
                        f"so that detections are not bound to the sampled candidates (default {DEFAULT_STEPS}; 0 = off)")
    p.add_argument("--localize", type=float, default=DEFAULT_RADIUS, metavar="R",
                   help=f"then move each detection's centre to the vertex within R·sqrt(area) (along the edges) whose heat "
                        f"kernel signature is nearest the query point's: a region's score is flat near its best "
                        f"centre, a point's signature is not (default {DEFAULT_RADIUS}; 0 = off)")
    p.add_argument("--jobs", type=int, default=1, help="local processes searching meshes in parallel (default 1)")
    p.add_argument("--render", metavar="OUT.png", help="draw the query and the top detections on their meshes")
    p.set_defaults(handler=cmd_detect)

    p = subparsers.add_parser(
        "describe", parents=[common], formatter_class=FORMATTER, help="describe one region of a mesh",
        description="Print the descriptor of the region around --point bounded by a contour of the biharmonic "
                    "distance field (or a radius), with the field's contour count and the region's size.",
        epilog=EPILOG_DESCRIBE)
    p.add_argument("mesh", metavar="MESH", help="mesh file or gen: shape")
    _add_scope(p)
    p.set_defaults(handler=cmd_describe)

