"""``specframe compress`` and ``specframe decompress``, added to the command line through the hook
``specframe_add_commands`` (entry-point group ``specframe.hooks``)."""

from __future__ import annotations

from pathlib import Path

from specframe.cli.output import FORMATTER, Output, check_outputs, common_options, parse_params
from specframe.errors import ParameterError
from specframe.plugin.hooks import hookimpl
from specframe_compression.format.quantize import DEFAULT_BITS
from specframe_compression.patches import DEFAULT_PATCH_SIZE

EPILOG_COMPRESS = """examples:
  specframe compress cow.obj -o cow.sfc --ratio 0.2 --report
  specframe compress cow.obj -o cow.sfc --bpv 8               # a file of about 8 bits per vertex
  specframe compress cow.obj -o cow.sfc --max-error 0.002     # every vertex within 0.002 (unit area)
  specframe compress horse.ply -o horse.sfc --ratio 0.1 --jobs 2 --error-map err.ply --render err.png
  specframe compress scan.ply -o scan.sfc --keep-order        # keep the input's vertex and face order
  specframe compress gen:bumpy_sphere -o s.sfc --pipeline kg  # Karni-Gotsman
  specframe compress fandisk.obj -o f.sfc --pipeline somp+sgw_mhb   # the dissertation's exact pipeline
  specframe compress fandisk.obj -o f.sfc --dictionary sgw_mhb --solver somp --dictionary-param n_scales=5
  specframe decompress cow.sfc -o cow-decoded.obj

named pipelines (--pipeline): sormp+sgw_mhb (the default: 6 scales from 1/lmax, the best measured),
somp+sgw_mhb (the method as published), kg (Karni-Gotsman), smp+mhb, somp+sgw; or any registered
dictionary + solver whose dictionary is built from connectivity alone (specframe plugins --kind dictionary).

Targets: --ratio is Γ of the method's eq. 3.3.8 (32-bit values and coordinates, index bits included):
it sets each patch's atom budget and the file's size (at most that of the pipeline's code at Γ);
--bpv sets the file's size, --max-error the largest error of any vertex. In every patch the encoder
picks, by rate-distortion (least D + λR), the pipeline's code, a Karni-Gotsman truncation or the
coordinates predicted from neighbours, with a quantized residual where it pays. By default the
vertices and faces are renumbered in the connectivity coder's traversal order (as Draco does);
--keep-order keeps the input's order at a higher connectivity cost. The report gives the real size
by part (connectivity, labels, modes, supports, coefficients, residual) in bits per vertex; errors
are measured on the unit-area mesh."""


def _smoothing(text: str):
    if text == "auto":
        return "auto"
    try:
        return float(text)
    except ValueError:
        raise ParameterError(f"--smoothing takes 'auto' or a strength in [0, 1] (0 = off), got {text!r}") from None


def cmd_compress(args):
    from specframe.plugin.hooks import load_mesh
    from specframe.mesh.render import ERROR_MAP_FORMATS
    from specframe_compression.encode import compress

    check_outputs([args.mesh], [("-o", args.output, "compressed file", (".sfc",)),
                                ("--error-map", args.error_map, "error map", ERROR_MAP_FORMATS),
                                ("--render", args.render, "rendering", (".png",))])
    pipeline = None
    if args.pipeline is not None:
        from specframe_compression.pipeline import NAMED_PIPELINES

        if args.pipeline not in NAMED_PIPELINES:
            from specframe._util.suggest import did_you_mean

            raise ParameterError(f"--pipeline {args.pipeline!r} is not a named pipeline; the names are "
                                 f"{', '.join(NAMED_PIPELINES)}{did_you_mean(args.pipeline, NAMED_PIPELINES)}")
        if args.dictionary or args.solver or args.dictionary_param or args.solver_param:
            raise ParameterError("--pipeline names a whole pipeline: give it without --dictionary, --solver, "
                                 "--dictionary-param and --solver-param")
        pipeline = NAMED_PIPELINES[args.pipeline]
    mesh = load_mesh(args.mesh, args.merge_vertices)
    dparams = parse_params(args.dictionary_param, "dictionary") if args.dictionary_param else None
    sparams = parse_params(args.solver_param, "solver") if args.solver_param else None
    result = compress(mesh, args.ratio, bpv=args.bpv, max_error=args.max_error, keep_order=args.keep_order,
                      dictionary=args.dictionary, solver=args.solver, dictionary_params=dparams,
                      solver_params=sparams, pipeline=pipeline, patch_size=args.patch_size, bits=args.bits,
                      smoothing=_smoothing(args.smoothing), jobs=args.jobs, progress=not args.json,
                      hausdorff=not args.no_hausdorff)
    written = result.save(args.output)
    report = result.report
    data = {"mesh": mesh.source, "output": str(args.output), **report.to_dict()}
    costs = ", ".join(f"{k} {v:.2f}" for k, v in report.section_bpv.items() if v > 0)
    lines = [f"wrote {args.output} ({written:,} bytes, {report.bpv:.2f} bpv: {costs}; {report.vertex_order} "
             f"vertex order)"]
    if args.report:
        lines.append(str(report))
    if report.raw_patches:
        lines.append("stored raw: " + "; ".join(report.raw_reasons))
    errors = result.errors
    if args.error_map:
        from specframe.mesh.render import write_error_map

        path = write_error_map(args.error_map, result.reconstruction.vertices, result.faces, errors)
        data["error_map"] = str(path)
        lines.append(f"wrote {path} (per-vertex error as vertex colours)")
    if args.render:
        from specframe.mesh.render import render_comparison

        path = render_comparison(args.render, result.unit_original, result.unit_reconstruction, result.faces, errors,
                                 titles=(f"original ({Path(str(args.mesh)).name})",
                                         f"{report.pipeline}, {report.bpv:.1f} bpv ({report.target})"))
        data["render"] = str(path)
        lines.append(f"wrote {path}")
    return Output(data, "\n".join(lines))


def cmd_decompress(args):
    from specframe.mesh.io import WRITE_FORMATS
    from specframe_compression.decode import decompress

    check_outputs([args.input], [("-o", args.output, "decoded mesh", WRITE_FORMATS)])
    mesh = decompress(args.input, jobs=args.jobs, progress=not args.json)
    path = mesh.save(args.output)
    data = {"input": str(args.input), "output": str(path), "vertices": mesh.n_vertices, "faces": mesh.n_faces}
    return Output(data, f"wrote {path} ({mesh.n_vertices:,} vertices, {mesh.n_faces:,} faces)")


@hookimpl
def specframe_add_commands(subparsers) -> None:
    """Add ``compress`` and ``decompress`` to the ``specframe`` sub-parsers."""
    sub, common, fmt = subparsers, common_options(), FORMATTER
    p = sub.add_parser("compress", parents=[common], formatter_class=fmt,
                       help="compress a mesh by sparse approximation of its coordinates",
                       description="Compress MESH into a .sfc file: METIS patches, a dictionary per patch built "
                                   "from its graph Laplacian, a sparse code of x, y, z under the atom budget of "
                                   "the target ratio, quantized and entropy coded (chapter 3 of the method).",
                       epilog=EPILOG_COMPRESS)
    p.add_argument("mesh", metavar="MESH", help="mesh file or gen: shape")
    p.add_argument("-o", "--output", required=True, help="the compressed file to write (.sfc)")
    p.add_argument("--ratio", type=float, default=0.2, help="target compression ratio Γ in (0, 1] (default 0.2)")
    p.add_argument("--bpv", type=float, metavar="B", help="target size of the file in bits per vertex (instead of "
                                                         "the ratio's)")
    p.add_argument("--max-error", type=float, metavar="E",
                   help="every vertex within E of its original (Euclidean, on the unit-area mesh); no smoothing")
    p.add_argument("--keep-order", action="store_true",
                   help="keep the input's vertex and face order (default: renumbered in traversal order, cheaper)")
    p.add_argument("--pipeline", metavar="NAME",
                   help="a named pipeline: sormp+sgw_mhb (default), somp+sgw_mhb (as published), kg, smp+mhb, "
                        "somp+sgw")
    p.add_argument("--dictionary", help="dictionary registry name (default sgw_mhb with n_scales=6, lower=1)")
    p.add_argument("--solver", help="solver registry name (default sormp)")
    p.add_argument("--dictionary-param", action="append", metavar="KEY=VALUE",
                   help="a dictionary parameter (repeatable), e.g. n_scales=5")
    p.add_argument("--solver-param", action="append", metavar="KEY=VALUE",
                   help="a solver parameter (repeatable), e.g. correlation_dtype=float32")
    p.add_argument("--patch-size", type=int, default=DEFAULT_PATCH_SIZE,
                   help=f"most vertices per METIS patch (default {DEFAULT_PATCH_SIZE})")
    p.add_argument("--bits", type=int, default=DEFAULT_BITS,
                   help=f"quantization grid: step = unit-area bounding-box diagonal / 2^bits (default {DEFAULT_BITS})")
    p.add_argument("--smoothing", default="auto",
                   help="strength α of the decoder's smoothing filter in [0, 1], 0 = off, or 'auto' (default): "
                        "the encoder picks the α with the smallest combined error")
    p.add_argument("--jobs", type=int, default=1, help="local processes coding patches in parallel (default 1)")
    p.add_argument("--report", action="store_true", help="print the full report (ratios, bpv, errors, timings)")
    p.add_argument("--error-map", metavar="ERR.ply", help="write the reconstruction with per-vertex error colours")
    p.add_argument("--render", metavar="ERR.png", help="draw the original and the reconstruction coloured by error")
    p.add_argument("--no-hausdorff", action="store_true", help="skip the Hausdorff distance in the report")
    p.add_argument("--merge-vertices", action="store_true", help="merge vertices at identical positions first")
    p.set_defaults(handler=cmd_compress)

    p = sub.add_parser("decompress", parents=[common], formatter_class=fmt, help="decode a .sfc file to a mesh",
                       description="Read a file written by `specframe compress`, rebuild every patch dictionary "
                                   "from the connectivity, and write the decoded mesh in its original frame.",
                       epilog="example:\n  specframe decompress cow.sfc -o cow-decoded.obj   (.obj .off .ply .stl)")
    p.add_argument("input", metavar="IN", help="a .sfc file")
    p.add_argument("-o", "--output", required=True, help="mesh file to write (.obj, .off, .ply, .stl)")
    p.add_argument("--jobs", type=int, default=1, help="local processes decoding patches in parallel (default 1)")
    p.set_defaults(handler=cmd_decompress)
