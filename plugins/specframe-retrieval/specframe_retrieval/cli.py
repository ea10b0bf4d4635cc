"""``specframe vocabulary``, ``specframe index`` and ``specframe query``, added to the command line through the
hook ``specframe_add_commands`` (entry-point group ``specframe.hooks``)."""

from __future__ import annotations

import os
import sys

from specframe.cli.output import FORMATTER, Output, check_outputs, common_options, parse_params
from specframe.errors import ParameterError
from specframe.plugin.hooks import hookimpl

EPILOG_VOCABULARY = """examples:
  specframe vocabulary shapes/*/*.ply -o vocab.h5                   # 48 words of SI-HKS
  specframe vocabulary train/*.off -o vocab.h5 --words 64 --signal hks --seed 1

The words are k-means centres of point descriptors sampled on every mesh (by area); the same meshes
and seed give the same file. Descriptors that take a vocabulary (bow, ss_bow, fss_bow, bofg) name it
with --vocabulary in `specframe index`."""

#: The shape descriptor of a new index when none is named: the best measured (docs/benchmarks.md#retrieval).
DEFAULT_DESCRIPTOR = "bow"

EPILOG_INDEX = """examples:
  specframe index shapes/*/*.ply -o index.h5 --descriptor shapedna
  specframe index shapes/*/*.ply -o index.h5 --descriptor bofg --vocabulary vocab.h5 --jobs 4
  specframe index new/*.ply -o index.h5                       # add to it, with the index's own descriptor
  specframe index shapes/*/*.ply -o big.h5 --descriptor d2 --descriptor-param bins=128 \\
      --executor dask --scheduler tcp://10.0.0.5:8786

An existing -o is added to: meshes already indexed with the same bytes (SHA-256) are skipped, a changed
file gets its row replaced, and a descriptor, parameter or vocabulary other than the index's is refused.
A mesh that cannot be read or described is reported and skipped. Descriptors: bow, ss_bow, fss_bow,
bofg, si_hks, shapedna, d2 (specframe plugins --kind shape_descriptor). A new index without --descriptor
uses bow (with the built-in generic vocabulary unless --vocabulary is given): the best measured
(docs/benchmarks.md#retrieval: mAP 0.99 with a generic vocabulary, 0.98 with a held-out one; ss_bow
the same; bofg, the method's proposal, 0.94 / 0.91; si_hks 0.97; shapedna 0.90; d2 0.91)."""

EPILOG_QUERY = """examples:
  specframe query index.h5 cat-query.ply --top 5
  specframe query index.h5 q1.ply q2.obj --json
  specframe query index.h5 --all --top 3 --figures figures/      # every mesh against the rest; PR curve

Each query mesh is described with the index's own descriptor and parameters; distances are the
descriptor's own (smaller is closer). --json prints
{"queries": [{"query": PATH, "results": [{"rank": 1, "mesh": PATH-AS-INDEXED, "distance": D}, ...]}]}.
With --all every indexed mesh is a query, itself excluded; --figures then also prints the PSB measures
(NN, FT, ST, E, DCG, mAP) with labels from folder names (--labels folders) or a mesh,label CSV, and
writes pr.png and distances.png. Above 20,000 indexed meshes a Euclidean descriptor is searched with
faiss (approximate; pip install 'specframe-retrieval[faiss]'), unless --method exact."""


def _shapes(specs) -> tuple[list, list[tuple[str, str]]]:
    from specframe.errors import SpecframeError
    from specframe.plugin.hooks import load_mesh
    from specframe.spectral.shape import Shape

    shapes, failed = [], []
    for spec in specs:
        try:
            shapes.append(Shape(load_mesh(spec)))
        except SpecframeError as exc:
            failed.append((spec, str(exc)))
    return shapes, failed


def _failures(failed) -> list[str]:
    return [f"  skipped {m}: {e}" for m, e in failed]


def cmd_vocabulary(args):
    check_outputs(list(args.meshes), [("-o", args.output, "vocabulary", (".h5",))])
    from .vocabulary import train_vocabulary

    shapes, failed = _shapes(args.meshes)
    if not shapes:
        raise ParameterError("no mesh could be read: " + "; ".join(f"{m}: {e}" for m, e in failed[:3]))
    vocabulary = train_vocabulary(shapes, words=args.words, signal=args.signal, n_eigenvectors=args.eigenvectors,
                                  sample_per_shape=args.samples, seed=args.seed)
    path = vocabulary.save(args.output)
    words = vocabulary.words
    data = {"vocabulary": str(path), "words": int(words.shape[0]), "dimension": int(words.shape[1]),
            "signal": vocabulary.signal, "digest": vocabulary.digest, "trained_on": len(shapes),
            "failed": [{"mesh": m, "error": e} for m, e in failed]}
    text = (f"{path}: {words.shape[0]} words of {vocabulary.signal} (dimension {words.shape[1]}) from "
            f"{len(shapes)} meshes; digest {vocabulary.digest[:12]}")
    return Output(data, "\n".join([text, *_failures(failed)]))


def _index_spec(args):
    """The descriptor the index command asks for; None: the existing index's own."""
    from .index import DescriptorSpec, RetrievalIndex

    params = parse_params(args.descriptor_param, "descriptor")
    if args.vocabulary:
        params["vocabulary"] = args.vocabulary
    if args.descriptor:
        return DescriptorSpec.of(args.descriptor, params)
    if not os.path.exists(args.output):
        return DescriptorSpec.of(DEFAULT_DESCRIPTOR, params)
    if not params:
        return None
    old = RetrievalIndex.load(args.output).spec
    return DescriptorSpec.of(old.name, {**old.params, **params})


def cmd_index(args):
    from .index import build_index

    check_outputs([*args.meshes, args.vocabulary], [("-o", args.output, "retrieval index", (".h5",))])
    if args.scheduler and args.executor != "dask":
        raise ParameterError("--scheduler goes with --executor dask (local processes: --jobs N)")
    update = build_index(args.meshes, args.output, _index_spec(args), jobs=args.jobs, executor=args.executor,
                         scheduler=args.scheduler, progress=not args.json)
    index, spec = update.index, update.index.spec
    data = {"index": str(update.path), "descriptor": spec.name, "descriptor_params": spec.params,
            "vocabulary_digest": spec.vocabulary_digest, "n_meshes": len(index), "dimension": int(index.rows.shape[1]),
            "added": update.added, "replaced": update.replaced, "unchanged": update.unchanged,
            "failed": [{"mesh": m, "error": e} for m, e in update.failed]}
    text = (f"{update.path}: {len(index)} meshes, descriptor {spec.name} (d = {index.rows.shape[1]}): "
            f"{len(update.added)} added, {len(update.replaced)} replaced, {len(update.unchanged)} unchanged, "
            f"{len(update.failed)} failed")
    return Output(data, "\n".join([text, *_failures(update.failed)]))


#: How the measures are printed.
MEASURE_NAMES = {"nn": "NN", "ft": "FT", "st": "ST", "e_measure": "E", "dcg": "DCG", "map": "mAP"}


def _figures(args, index) -> list[str]:
    """With ``--figures``: draw them and return the lines that report them."""
    from .figures import retrieval_figures
    from .task import labels_of

    if args.figures is None:
        return []
    written, scores = retrieval_figures(index, labels_of(index.paths, args.labels), args.figures)
    means = scores.means()
    return [f"PSB measures over {len(index)} queries: " + ", ".join(f"{MEASURE_NAMES[k]} {v:.4f}" for k, v in means.items()),
            "wrote " + " and ".join(str(w) for w in written)]


def cmd_query(args):
    from specframe.plugin.hooks import load_mesh

    from .index import RetrievalIndex, describe_mesh
    from .neighbours import nearest

    check_outputs([args.index, *args.meshes], [])
    if args.all == bool(args.meshes):
        raise ParameterError("give the query meshes or --all (every indexed mesh against the rest), not both")
    if args.figures is not None and (not args.all or os.path.isfile(args.figures)):
        raise ParameterError(f"--figures {args.figures}: " + ("is a file: give a folder" if args.all else
                             "needs --all (the measures rank every indexed mesh against the rest)"))
    if args.top < 1:
        raise ParameterError(f"--top must be at least 1, got {args.top}")
    index = RetrievalIndex.load(args.index)
    if args.all:
        descriptor = index.descriptor(args.vocabulary) if args.vocabulary else index.spec.create()
        names, queries, exclude = list(index.paths), index.rows, list(range(len(index)))
    else:
        descriptor = index.descriptor(args.vocabulary)
        names = [os.fspath(m) for m in args.meshes]
        queries, exclude = [describe_mesh(descriptor, load_mesh(m)) for m in names], None
    found = nearest(descriptor, queries, index.rows, args.top, exclude=exclude, method=args.method)
    out = [{"query": q, "results": [{"rank": r + 1, "mesh": index.paths[j], "distance": float(d)}
                                    for r, (j, d) in enumerate(zip(idx, dist)) if j >= 0]}
           for q, idx, dist in zip(names, found.indices, found.distances)]
    lines = []
    for q in out:
        lines.append(f"{q['query']} ({len(index)} indexed, {index.spec.name}, {found.method} search):")
        lines += [f"  {r['rank']:>3}. {r['mesh']}  {r['distance']:.6g}" for r in q["results"]]
    more = _figures(args, index)
    if args.json and more:  # --json prints exactly the documented object: the figures' report goes to stderr
        print("\n".join(more), file=sys.stderr)
    return Output({"queries": out}, "\n".join(lines + more))


def _add_executor(p) -> None:
    p.add_argument("--jobs", type=int, default=1, help="local processes describing meshes (default 1)")
    p.add_argument("--executor", choices=("processes", "dask"), default="processes",
                   help="where meshes are described: local processes (default) or a Dask cluster")
    p.add_argument("--scheduler", metavar="ADDRESS", help="the Dask scheduler, e.g. tcp://10.0.0.5:8786")


@hookimpl
def specframe_add_commands(subparsers) -> None:
    """Add ``vocabulary``, ``index`` and ``query`` to the ``specframe`` sub-parsers."""
    common = common_options()
    p = subparsers.add_parser(
        "vocabulary", parents=[common], formatter_class=FORMATTER, help="learn geometric words from meshes",
        description="Learn a vocabulary of geometric words (k-means centres of point descriptors, section 6.3) "
                    "from a collection of meshes, into an HDF5 file.", epilog=EPILOG_VOCABULARY)
    p.add_argument("meshes", nargs="+", metavar="MESH", help="the training meshes (files or gen: shapes)")
    p.add_argument("-o", "--output", required=True, metavar="VOCAB.h5", help="the vocabulary file to write")
    p.add_argument("--words", type=int, default=48, help="how many words (default 48)")
    p.add_argument("--signal", default="si_hks", help="the point descriptor: si_hks (default) or hks")
    p.add_argument("--eigenvectors", type=int, default=100, help="eigenpairs of the point descriptor (default 100)")
    p.add_argument("--samples", type=int, default=2000, help="points drawn per mesh (default 2000)")
    p.add_argument("--seed", type=int, default=0, help="sampling and k-means seed (default 0)")
    p.set_defaults(handler=cmd_vocabulary)

    p = subparsers.add_parser(
        "index", parents=[common], formatter_class=FORMATTER, help="index meshes by a shape descriptor",
        description="Describe each mesh by a whole-shape descriptor and store the rows in an HDF5 index "
                    "(created, or added to when it exists).", epilog=EPILOG_INDEX)
    p.add_argument("meshes", nargs="+", metavar="MESH", help="meshes to index (files or gen: shapes)")
    p.add_argument("-o", "--output", required=True, metavar="INDEX.h5", help="the index file (added to if it exists)")
    p.add_argument("--descriptor", help=f"shape descriptor registry name (a new index: default {DEFAULT_DESCRIPTOR}; "
                                        "an existing one: its own)")
    p.add_argument("--vocabulary", metavar="VOCAB.h5", help="the vocabulary of bow, ss_bow, fss_bow or bofg")
    p.add_argument("--descriptor-param", action="append", metavar="KEY=VALUE",
                   help="a descriptor parameter (repeatable), e.g. k=30 (shapedna)")
    _add_executor(p)
    p.set_defaults(handler=cmd_index)

    p = subparsers.add_parser(
        "query", parents=[common], formatter_class=FORMATTER, help="find the indexed meshes nearest to a query",
        description="Rank the meshes of an index by their descriptor distance to each query mesh (or, with --all, "
                    "to each indexed mesh).", epilog=EPILOG_QUERY)
    p.add_argument("index", metavar="INDEX.h5", help="an index written by `specframe index`")
    p.add_argument("meshes", nargs="*", metavar="MESH", help="query meshes (files or gen: shapes)")
    p.add_argument("--all", action="store_true", help="query every indexed mesh against the rest (itself excluded)")
    p.add_argument("--top", type=int, default=10, help="results per query (default 10)")
    p.add_argument("--method", choices=("auto", "exact", "faiss"), default="auto",
                   help="auto (default): exact up to 20,000 indexed meshes, faiss above for Euclidean descriptors")
    p.add_argument("--vocabulary", metavar="VOCAB.h5", help="the index's vocabulary, if it moved (same digest)")
    p.add_argument("--figures", metavar="DIR", help="with --all: write pr.png and distances.png there, print the measures")
    p.add_argument("--labels", default="folders", help="classes for --figures: folders (default) or a mesh,label CSV")
    p.set_defaults(handler=cmd_query)
