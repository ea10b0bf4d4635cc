"""``specframe match`` and ``specframe features``, added to the command line through the hook
``specframe_add_commands`` (entry-point group ``specframe.hooks``)."""

from __future__ import annotations

import os

from specframe.cli.output import FORMATTER, Output, check_outputs, common_options, parse_params
from specframe.plugin.hooks import hookimpl

from .match import DEFAULT_METHOD, DEFAULT_PARAMS, FLIP_BELOW

DEFAULT_TEXT = f"{DEFAULT_METHOD} guided by {DEFAULT_PARAMS['guide']}"

EPILOG_MATCH = f"""examples:
  specframe match camel-01.off camel-02.off -o map.txt                       # the default pipeline ({DEFAULT_TEXT})
  specframe match a.off b.off -o map.txt --method hierarchical --landmarks pairs.txt
  specframe match a.off b.off -o map.txt --method zoomout --method-param guide=hkt   # HKT features as landmarks
  specframe match a.off b.off -o map.txt --truth a_to_b.txt --json --render map.png

the default pipeline ({DEFAULT_TEXT}: functional maps + ZoomOut with the hkt feature pairs as landmarks,
zoomed out to the 200 eigenfunctions hkt computes, by steps of 5; a map that comes out mirror-flipped is
redone without the landmarks and with the orientation term, the better-oriented kept) is the best measured one
(docs/benchmarks.md#matching); --method zoomout alone is plain ZoomOut, the field's standard (30 → 100).
methods: hierarchical (coarse-to-fine registration by heat-kernel coordinates, section 6.2), hkt (heat-kernel
tensor matching of HKS features, section 6.1: sparse), zoomout (functional maps + ZoomOut through pyFM, the
field's standard; --method-param initial=hierarchical refines that map), any registered matcher
(specframe plugins --kind matcher).

map.txt: one line per vertex of A (in A's order, as read), the 0-based vertex of B it maps to (-1: none).
--landmarks FILE: one known pair 'A_VERTEX B_VERTEX' per line. --truth FILE: a map file of the true
images; --json then adds the mean geodesic error over √area(B) and the fractions within 0.05 and 0.10.
Every run reports the map's orientation: the area fraction of A whose image keeps the surface's
orientation; below {FLIP_BELOW} the map is flagged as an intrinsic-symmetry (left/right) flip."""


def _shape(spec: str, merge: bool):
    from specframe.plugin.hooks import load_mesh
    from specframe.spectral.shape import Shape

    return Shape(load_mesh(spec, merge))


def cmd_match(args):
    from .maps import read_map, write_map
    from .match import run_match
    from .pairs import read_pairs

    check_outputs([args.a, args.b, args.landmarks, args.truth],
                  [("-o", args.output, "map file", (".txt", ".map", ".csv")),
                   ("--render", args.render, "rendering", (".png",))])
    a, b = _shape(args.a, args.merge_vertices), _shape(args.b, args.merge_vertices)
    landmarks = read_pairs(args.landmarks, a.n_vertices, b.n_vertices) if args.landmarks else None
    truth = read_map(args.truth, a.n_vertices, b.n_vertices, what="truth file") if args.truth else None
    result = run_match(a, b, args.method, parse_params(args.method_param, "method"), landmarks=landmarks, truth=truth)
    path = write_map(args.output, result.dense)
    data = {"a": os.fspath(args.a), "b": os.fspath(args.b), "output": path, **result.to_dict()}
    lines = [f"wrote {path}: {data['n_mapped']} of {data['n_vertices']} vertices mapped by {result.method} "
             f"({data['n_pairs']} pairs) in {result.seconds:.1f} s; orientation kept on {result.orientation:.0%} of A"]
    if data["symmetry_flip"]:
        lines.append("warning: the map reverses orientation on most of the surface: an intrinsic-symmetry flip "
                     "(left/right swapped); try --method-param w_orient=1 (zoomout) or landmarks")
    if result.quality is not None:
        q = result.quality
        lines.append(f"mean geodesic error {q.mean:.4f} √area; within 0.05: {q.within[0.05]:.0%}, "
                     f"within 0.10: {q.within[0.10]:.0%} ({q.n_evaluated} vertices)")
    if args.render:
        from .render import render_map

        out = render_map(args.render, a.mesh, b.mesh, result.dense,
                         titles=(os.path.basename(os.fspath(args.a)), os.path.basename(os.fspath(args.b))))
        data["render"] = str(out)
        lines.append(f"wrote {out}")
    return Output(data, "\n".join(lines))


def cmd_features(args):
    from .features import hks_features, write_features

    check_outputs([args.mesh], [("-o", args.output, "feature file", (".txt",))])
    shape = _shape(args.mesh, args.merge_vertices)
    features = hks_features(shape)
    data = {"mesh": os.fspath(args.mesh), "n_features": int(len(features.vertices)), **features.to_dict()}
    text = f"{data['n_features']} HKS features: " + " ".join(str(int(v)) for v in features.vertices)
    if args.output:
        write_features(args.output, features)
        data["output"] = os.fspath(args.output)
        text += f"\nwrote {args.output}"
    return Output(data, text)


@hookimpl
def specframe_add_commands(subparsers) -> None:
    """Add ``match`` and ``features`` to the ``specframe`` sub-parsers."""
    common = common_options()
    p = subparsers.add_parser(
        "match", parents=[common], formatter_class=FORMATTER, help="map every vertex of one shape onto another",
        description="Find a vertex-to-vertex map from A to B (chapter 6 of the method, and functional maps as the "
                    "field's standard), write it, and measure it against a truth map if given.", epilog=EPILOG_MATCH)
    p.add_argument("a", metavar="A", help="the first mesh (file or gen: shape): the map has one line per vertex")
    p.add_argument("b", metavar="B", help="the second mesh")
    p.add_argument("-o", "--output", required=True, help="the map file to write (.txt)")
    p.add_argument("--method", default=None,
                   help=f"matcher registry name (default: the pipeline {DEFAULT_TEXT}, the best measured)")
    p.add_argument("--method-param", action="append", metavar="KEY=VALUE",
                   help="a matcher parameter (repeatable), e.g. n_eigenvectors=200")
    p.add_argument("--landmarks", metavar="FILE", help="known pairs, one 'A_VERTEX B_VERTEX' per line")
    p.add_argument("--truth", metavar="FILE", help="the true map (same format as -o): report geodesic errors")
    p.add_argument("--render", metavar="OUT.png", help="draw both shapes coloured by a function carried by the map")
    p.add_argument("--merge-vertices", action="store_true", help="merge vertices at identical positions first")
    p.set_defaults(handler=cmd_match)

    p = subparsers.add_parser(
        "features", parents=[common], formatter_class=FORMATTER, help="multi-scale HKS feature points of a mesh",
        description="Find the vertices where the heat kernel signature is a local maximum over several time "
                    "scales (the features the hkt matcher pairs up).",
        epilog="examples:\n  specframe features camel-01.off\n  specframe features camel-01.off --json -o features.txt")
    p.add_argument("mesh", metavar="MESH", help="mesh file or gen: shape")
    p.add_argument("-o", "--output", help="write the feature vertices, one per line (.txt)")
    p.add_argument("--merge-vertices", action="store_true", help="merge vertices at identical positions first")
    p.set_defaults(handler=cmd_features)
