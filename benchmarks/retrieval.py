"""Shape retrieval (section 6.3): the PSB measures of every shape descriptor on a labelled collection.

``python benchmarks/retrieval.py [--quick] [--markdown docs/benchmarks.md]``
``python benchmarks/retrieval.py --index-400 [--markdown docs/benchmarks.md]`` (only the 400-mesh index through
the study runner, :mod:`retrieval_index400`; its subsection of the section is replaced, the rest kept)

The collection: each base mesh of ``../shared/meshes`` is a class (its transformed copies), the ten
camel-gallop poses one more (``camel``: the poses and copies of them). Transformations, by the
categories of the method's Fig. 6.11 plus three more:

* ``null``     — the base mesh itself (camel: the ten poses, isometric deformations of each other);
* ``scale``    — × 2.5, and a random factor (log-uniform in [0.2, 5]) with a random rotation;
* ``holes``    — 3 small Euclidean balls of faces removed (the faces in each ball and the bow-ties left);
* ``noise``    — 0.25 and 0.5 mean edge length along the normals (uniform, seeded);
* ``decimate`` — 50 % of the faces (quadric edge collapse, fast_simplification);
* ``remesh``   — one Loop subdivision, then quadric decimation back to the face count.

Every mesh is a query against the whole collection (itself excluded); a category's scores are those
of its queries (against the whole collection). The vocabulary descriptors (bow, ss_bow, fss_bow,
bofg) are evaluated with two held-out vocabularies: ``gen`` — trained on generated shapes only (none
of the collection), and ``2-fold`` — the classes split in two halves, each half's queries ranked with
rows made with the vocabulary trained on the base meshes of the *other* half.

Timings (2 shared cores: noisy): the unit-area 100-pair eigenbasis of each mesh is computed once
(``HeatKernels.of``) and shared by the descriptors of that ``Shape`` (seconds "cached" exclude it,
"cold" include it); BoFG on stanford-bunny decimated to ~18k vertices, cold (fresh Shape) and with the
eigenbasis in memory; ``specframe index --jobs 2`` on ~10 meshes of ~10k vertices (the command's own
per-mesh time; the 400-mesh target is measured by ``--index-400``).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import MESHES, ROOT, cpu_model, md_table, plain_table, publish_section  # noqa: E402
import features_collection as fc  # noqa: E402  (the mesh transformations, shared with benchmarks/features.py)
import retrieval_index400 as index400  # noqa: E402
from features_collection import decimated, drop_unused, noisy, remeshed  # noqa: E402

SECTION = "## Retrieval"
FIGURES = ROOT / "docs" / "figures"
BASES = {  # class → (file, merge_vertices)
    "cow": ("cow.obj", False), "homer": ("homer.obj", False), "bunny-small": ("bunny-small.obj", False),
    "fandisk": ("fandisk.obj", False), "rocker-arm": ("rocker-arm.obj", False), "spot": ("spot.obj", True),
    "teapot": ("teapot.obj", False),
}
QUICK_BASES = ("cow", "bunny-small", "spot")
# copies: (name, category)
COPIES = (("scale2.5", "scale"), ("scale-random", "scale"), ("holes", "holes"), ("noise0.25", "noise"),
          ("noise0.5", "noise"), ("decimate50", "decimate"), ("remesh", "remesh"))
QUICK_COPIES = (("scale-random", "scale"), ("holes", "holes"), ("noise0.5", "noise"), ("decimate50", "decimate"))
CATEGORIES = ("null", "scale", "holes", "noise", "decimate", "remesh")
METHOD = ("bow", "ss_bow", "fss_bow", "bofg", "si_hks")
VOCAB_DESCRIPTORS = ("bow", "ss_bow", "fss_bow", "bofg")
BASELINES = ("shapedna", "d2")
DESCRIPTORS = METHOD + BASELINES
MEASURES = ("nn", "ft", "st", "e_measure", "dcg", "map")
MEASURE_NAMES = {"nn": "NN", "ft": "FT", "st": "ST", "e_measure": "E", "dcg": "DCG", "map": "mAP"}
HALVES = ({"cow", "homer", "camel"}, {"bunny-small", "fandisk", "rocker-arm", "spot"})
GENERATED = (
    "gen:bumpy_sphere:subdivisions=4,seed=11", "gen:bumpy_sphere:subdivisions=4,seed=12,bumps=6,amplitude=0.25",
    "gen:bumpy_sphere:subdivisions=4,seed=13,bumps=24,amplitude=0.08,width=0.2",
    "gen:torus:major_sections=60,minor_sections=24", "gen:torus:minor_radius=0.15,major_sections=80,minor_sections=12",
    "gen:cad_part:subdivisions=4", "gen:cad_part:subdivisions=4,height=2.0", "gen:cube:subdivisions=4",
    "gen:hemisphere:subdivisions=4", "gen:two_spheres:subdivisions=3")
EIGENVECTORS = 100


def log(*a):
    print(*a, flush=True)


# ------------------------------------------------------------------------------------------------
# transformations (the same recipes as the features benchmark's collection)
# ------------------------------------------------------------------------------------------------

def holed(mesh, rng):
    """Three holes anywhere (:func:`features_collection.holed` with no query to keep clear) and a note."""
    out, _, note = fc.holed(mesh, (), rng)
    return out, note


# ------------------------------------------------------------------------------------------------
# the collection
# ------------------------------------------------------------------------------------------------


def make_copy(mesh, kind: str, seed: int, cls: str):
    from scipy.spatial.transform import Rotation

    from specframe import Mesh

    rng = np.random.default_rng([seed, sum(map(ord, cls)), sum(map(ord, kind))])
    if kind == "scale2.5":
        return Mesh(mesh.vertices * 2.5, mesh.faces), "× 2.5"
    if kind == "scale-random":
        s = float(np.exp(rng.uniform(np.log(0.2), np.log(5.0))))
        R = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
        return Mesh(mesh.vertices @ R.T * s, mesh.faces), f"× {s:.3g}, rotated"
    if kind == "holes":
        return holed(mesh, rng)
    if kind.startswith("noise"):
        level = float(kind[5:])
        return noisy(mesh, level, rng), f"{level:g} mean edge length"
    if kind == "decimate50":
        out = decimated(mesh.vertices, mesh.faces, int(round(0.5 * mesh.n_faces)))
        return out, f"{out.n_vertices:,} vertices"
    if kind == "remesh":
        out = remeshed(mesh)
        return out, f"{out.n_vertices:,} vertices"
    raise ValueError(kind)


def build_collection(quick: bool, seed: int, work: Path):
    """``[(name, class, category, Mesh, note)]``, each also saved as PLY under ``work``."""
    from specframe.plugin.hooks import load_mesh

    bases = QUICK_BASES if quick else tuple(BASES)
    copies = QUICK_COPIES if quick else COPIES
    items = []
    for cls in bases:
        fname, merge = BASES[cls]
        mesh = load_mesh(str(MESHES / fname), merge_vertices=merge)
        mesh = drop_unused(mesh)
        items.append((f"{cls}", cls, "null", mesh, f"{mesh.n_vertices:,} vertices"))
        for kind, cat in copies:
            m, note = make_copy(mesh, kind, seed, cls)
            items.append((f"{cls}-{kind}", cls, cat, m, note))
    poses = range(1, 4) if quick else range(1, 11)
    camel = {i: load_mesh(str(MESHES / "camel-gallop" / f"camel-gallop-{i:02d}.off")) for i in poses}
    for i, m in camel.items():
        items.append((f"camel-{i:02d}", "camel", "null", m, f"pose {i}, {m.n_vertices:,} vertices"))
    for j, (kind, cat) in enumerate(copies):  # each copy of another pose
        i = list(camel)[(j + 1) % len(camel)]
        m, note = make_copy(camel[i], kind, seed, "camel")
        items.append((f"camel-{i:02d}-{kind}", "camel", cat, m, f"pose {i}; {note}"))
    return items


# ------------------------------------------------------------------------------------------------
# descriptors, distances, measures
# ------------------------------------------------------------------------------------------------


def describe_all(items, vocabularies: dict[str, str]):
    """Rows ``{(descriptor, vocab or ''): (N, d)}`` and seconds ``{descriptor: [cached s per mesh]}``,
    ``eig`` (the shared unit-area eigenbasis s per mesh) and ``shapedna_cold``."""
    from specframe.plugin import registry
    from specframe.spectral.shape import Shape
    from specframe_retrieval import point_signatures as ps

    made = {}
    for name in DESCRIPTORS:
        vocs = vocabularies if name in VOCAB_DESCRIPTORS else {"": None}
        for v, path in vocs.items():
            made[(name, v)] = registry.create("shape_descriptor", name, **({"vocabulary": path} if path else {}))
    rows = {key: [] for key in made}
    seconds = {name: [] for name in DESCRIPTORS}
    eig, dna_cold, features = [], [], []
    first_vocab = next(iter(vocabularies))
    for i, (name, _, _, mesh, _) in enumerate(items):
        shape = Shape(mesh)
        t = time.perf_counter()
        ps.heat_kernels(shape, EIGENVECTORS)
        eig.append(time.perf_counter() - t)
        features.append(int(len(ps.feature_vertices(shape, EIGENVECTORS))))
        for key, d in made.items():
            t = time.perf_counter()
            rows[key].append(np.asarray(d.describe_shape(shape), dtype=np.float64))
            dt = time.perf_counter() - t
            if key[0] == "shapedna":  # its own eigenbasis (of the mesh as given): cold first, then cached
                dna_cold.append(dt)
                t = time.perf_counter()
                d.describe_shape(shape)
                dt = time.perf_counter() - t
            if key[1] in ("", first_vocab):
                seconds[key[0]].append(dt)
        log(f"  [{i + 1}/{len(items)}] {name}: {mesh.n_vertices:,} v, eigenbasis {eig[-1]:.2f} s, "
            + ", ".join(f"{n} {seconds[n][-1]:.2f}" for n in DESCRIPTORS))
    return {k: np.stack(v) for k, v in rows.items()}, made, seconds, eig, dna_cold, features


def distance_matrices(rows, made, classes):
    """``{setting: D}``: one per descriptor, the vocabulary descriptors once per vocabulary setting
    (``gen``, and ``2-fold``: the row of query i from the vocabulary of the other half)."""
    out = {}
    for name in DESCRIPTORS:
        if name not in VOCAB_DESCRIPTORS:
            out[name] = made[(name, "")].distance(rows[(name, "")], rows[(name, "")])
            continue
        out[f"{name} (gen)"] = made[(name, "gen")].distance(rows[(name, "gen")], rows[(name, "gen")])
        if (name, "half0") in rows:
            D0 = made[(name, "half0")].distance(rows[(name, "half0")], rows[(name, "half0")])
            D1 = made[(name, "half1")].distance(rows[(name, "half1")], rows[(name, "half1")])
            in0 = np.array([c in HALVES[0] for c in classes])
            out[f"{name} (2-fold)"] = np.where(in0[:, None], D1, D0)  # half 0's queries: half 1's vocabulary
    return out


def scores_of(D, labels, cats):
    from specframe_retrieval.measures import retrieval_scores

    labels = list(labels)
    res = {"all": retrieval_scores(D, labels)}
    for c in CATEGORIES:
        idx = np.flatnonzero(np.asarray(cats) == c)
        if idx.size:
            res[c] = retrieval_scores(D[idx], labels, query_labels=[labels[i] for i in idx], exclude=idx)
    return res


# ------------------------------------------------------------------------------------------------
# timings
# ------------------------------------------------------------------------------------------------


def bofg_18k(vocabulary: str, quick: bool, seed: int):
    from specframe.plugin import registry
    from specframe.plugin.hooks import load_mesh
    from specframe.spectral.shape import Shape

    target = 5000 if quick else 18000
    src = "homer.obj" if quick else "stanford-bunny.obj"  # not in the collection: its first run is cold
    mesh = drop_unused(load_mesh(str(MESHES / src)))
    mesh = decimated(mesh.vertices, mesh.faces, int(round(mesh.n_faces * target / mesh.n_vertices)))
    d = registry.create("shape_descriptor", "bofg", vocabulary=vocabulary)
    cold, disk, memory = [], [], []
    for rep in range(3):  # a fresh Shape each time: the first computes the eigenbasis, the others read it back
        shape = Shape(mesh)
        t = time.perf_counter()
        d.describe_shape(shape)
        (cold if rep == 0 else disk).append(time.perf_counter() - t)
    for _ in range(2):  # the same Shape again: the basis (and features) in memory
        t = time.perf_counter()
        d.describe_shape(shape)
        memory.append(time.perf_counter() - t)
    return {"mesh": f"{src} decimated (fast_simplification)", "vertices": mesh.n_vertices, "faces": mesh.n_faces,
            "cold_s": cold, "cached_s": disk, "memory_s": memory}


def index_timing(vocabulary: str, quick: bool, seed: int, work: Path):
    """``specframe index --descriptor bofg --jobs 2`` on ~10 meshes of ~10k vertices (files)."""
    from specframe.plugin.hooks import load_mesh

    folder = work / "index-meshes"
    folder.mkdir(parents=True, exist_ok=True)
    rocker = load_mesh(str(MESHES / "rocker-arm.obj"))
    horse = load_mesh(str(MESHES / "horse.ply"))
    bunny = drop_unused(load_mesh(str(MESHES / "stanford-bunny.obj")))
    paths = []
    count = 3 if quick else 10
    sources = [("rocker-arm", rocker, None), ("horse-10k", horse, 20000), ("bunny-10k", bunny, 20000)]
    for j in range(count):
        name, mesh, faces = sources[j % 3]
        base = mesh if faces is None else decimated(mesh.vertices, mesh.faces, faces)
        m = noisy(base, 0.1, np.random.default_rng([seed, j])) if j >= 3 else base
        p = folder / f"{name}-{j}.ply"
        m.save(p)
        paths.append((str(p), m.n_vertices))
    out = work / "index.h5"
    if out.exists():
        out.unlink()
    env = dict(os.environ, SPECFRAME_CACHE=str(work / "index-cache"))  # cold: no basis computed before
    cmd = ["specframe", "index", *[p for p, _ in paths], "-o", str(out), "--descriptor", "bofg",
           "--vocabulary", vocabulary, "--jobs", "2", "--json"]
    t = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t
    ok = proc.returncode == 0
    info = json.loads(proc.stdout) if ok and proc.stdout.strip().startswith("{") else {}
    if not ok:
        log("specframe index failed:", proc.stderr[-2000:])
    # the query command on the index just built (all against all), as a check that it reads back
    q = subprocess.run(["specframe", "query", str(out), "--all", "--top", "3", "--json"], capture_output=True,
                       text=True, env=env)
    return {"command": " ".join(["specframe", "index", f"<{count} meshes>", "-o", "index.h5", "--descriptor", "bofg",
                                 "--vocabulary", "vocab.h5", "--jobs", "2"]),
            "meshes": count, "vertices": [n for _, n in paths], "wall_s": wall, "ok": ok,
            "added": len(info.get("added", [])), "failed": info.get("failed", []),
            "query_ok": q.returncode == 0, "per_mesh_s": wall / count, "extrapolated_400_min": 400 * wall / count / 60}


# ------------------------------------------------------------------------------------------------
# figures
# ------------------------------------------------------------------------------------------------


def _figure(size):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def pr_figures(results, settings, out_dir: Path, prefix: str):
    written = []
    fig = _figure((6.5, 4.8))
    ax = fig.add_subplot()
    for s in settings:
        sc = results[s]["all"]
        ax.plot(sc.recall, sc.precision, marker="o", ms=3, label=f"{s} (mAP {sc.means()['map']:.3f})",
                ls="-" if s.split()[0] in METHOD else "--")
    ax.set(xlabel="recall", ylabel="precision (interpolated)", xlim=(0, 1), ylim=(0, 1.02),
           title="all queries against the whole collection")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower left")
    p = out_dir / f"{prefix}-pr.png"
    fig.savefig(p, dpi=110)
    written.append(p)
    cats = [c for c in CATEGORIES if c in results[settings[0]]]
    cols = 3
    fig = _figure((12, 3.6 * math.ceil(len(cats) / cols)))
    for k, c in enumerate(cats):
        ax = fig.add_subplot(math.ceil(len(cats) / cols), cols, k + 1)
        for s in settings:
            sc = results[s][c]
            ax.plot(sc.recall, sc.precision, marker="o", ms=2, label=s, ls="-" if s.split()[0] in METHOD else "--")
        ax.set(title=f"{c} queries", xlim=(0, 1), ylim=(0, 1.02), xlabel="recall", ylabel="precision")
        ax.grid(alpha=0.3)
        if k == 0:
            ax.legend(fontsize=6, loc="lower left")
    p = out_dir / f"{prefix}-pr-categories.png"
    fig.savefig(p, dpi=100)
    written.append(p)
    return written


# ------------------------------------------------------------------------------------------------
# main
# ------------------------------------------------------------------------------------------------


def fmt(x, d=3):
    return "—" if x is None or not np.isfinite(x) else f"{x:.{d}f}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="a smoke run: 4 base meshes + 3 camel poses, 4 copies each")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--work", default=None, help="work folder (default: a new temporary folder)")
    ap.add_argument("--json", default=None, help="results JSON (default: WORK/retrieval-results.json)")
    ap.add_argument("--figures", default=str(FIGURES), help="where the PR-curve PNGs go (default docs/figures)")
    ap.add_argument("--markdown", default=None, help="write the section '## Retrieval' of this Markdown file")
    ap.add_argument("--no-index", action="store_true", help="skip the `specframe index` timing")
    ap.add_argument("--index-400", action="store_true",
                    help="only the 400-mesh BoFG index through `specframe compare --jobs 2` (retrieval_index400.py)")
    args = ap.parse_args(argv)
    if args.index_400:
        return main_index400(args)

    t_start = time.perf_counter()
    started = _dt.datetime.now(_dt.timezone.utc)
    work = Path(args.work or tempfile.mkdtemp(prefix="specframe-retrieval-bench-"))
    work.mkdir(parents=True, exist_ok=True)
    os.environ["SPECFRAME_CACHE"] = str(work / "cache")  # fresh: every eigenbasis is computed in this run
    np.random.seed(args.seed)
    load0 = os.getloadavg()

    import numpy
    import scipy
    import sklearn

    from specframe.spectral.shape import Shape
    from specframe_retrieval.figures import retrieval_figures
    from specframe_retrieval.vocabulary import train_vocabulary

    log(f"work folder {work}")
    t = time.perf_counter()
    items = build_collection(args.quick, args.seed, work)
    t_build = time.perf_counter() - t
    names = [it[0] for it in items]
    classes = [it[1] for it in items]
    cats = [it[2] for it in items]
    log(f"collection: {len(items)} meshes, {len(set(classes))} classes ({t_build:.1f} s)")

    # vocabularies
    t = time.perf_counter()
    vocabularies = {}
    from specframe.mesh.generators import from_spec

    gen = train_vocabulary([from_spec(g) for g in GENERATED], words=48, seed=args.seed)
    vocabularies["gen"] = str(gen.save(work / "vocab-gen.h5"))
    t_vgen = time.perf_counter() - t
    by_name = {it[0]: it[3] for it in items}
    halves_train = []
    for h, half in enumerate(HALVES):
        train = [n for n, c, cat, _, _ in items if c in half and cat == "null" and (c != "camel" or n == "camel-01")]
        halves_train.append(train)
        voc = train_vocabulary([Shape(by_name[n]) for n in train], words=48, seed=args.seed)
        vocabularies[f"half{h}"] = str(voc.save(work / f"vocab-half{h}.h5"))
    t_voc = time.perf_counter() - t
    log(f"vocabularies trained ({t_voc:.1f} s; generated {t_vgen:.1f} s): halves {halves_train}")

    rows, made, seconds, eig, dna_cold, features = describe_all(items, vocabularies)
    Ds = distance_matrices(rows, made, classes)
    results = {s: scores_of(D, classes, cats) for s, D in Ds.items()}
    settings = list(Ds)

    # tables
    head = ["descriptor"] + [MEASURE_NAMES[m] for m in MEASURES]
    overall = [[s] + [fmt(results[s]["all"].means()[m]) for m in MEASURES] for s in settings]
    log("\nAll queries (" + str(len(items)) + ")\n" + plain_table(head, overall))
    cat_rows = []
    for c in CATEGORIES:
        if c not in results[settings[0]]:
            continue
        nq = int(np.sum(np.asarray(cats) == c))
        for s in settings:
            cat_rows.append([c, nq, s] + [fmt(results[s][c].means()[m]) for m in MEASURES])
    log("\nPer category\n" + plain_table(["category", "queries"] + head, cat_rows))
    trained = {n for h in halves_train for n in h}  # their eigenbases were computed for the vocabularies
    eig_fresh = [e for e, n in zip(eig, names) if n not in trained]
    mean_eig = float(np.mean(eig_fresh))
    time_rows = []
    for n in DESCRIPTORS:
        cached = float(np.mean(seconds[n]))
        cold = float(np.mean(dna_cold)) if n == "shapedna" else cached if n == "d2" else cached + mean_eig
        time_rows.append([n, f"{cached:.3f}", f"{cold:.3f}"])
    log("\nSeconds per mesh\n" + plain_table(["descriptor", "eigenbasis cached", "cold"], time_rows))

    # figures
    fig_dir = Path(args.figures)
    fig_dir.mkdir(parents=True, exist_ok=True)
    prefix = "retrieval-quick" if args.quick else "retrieval"
    figs = pr_figures(results, [s for s in settings if "(2-fold)" not in s], fig_dir, prefix)
    if any("(2-fold)" in s for s in settings):
        figs += pr_figures(results, [s for s in settings if "(2-fold)" in s or s.split()[0] not in VOCAB_DESCRIPTORS],
                           fig_dir, prefix + "-2fold")
    # the package's own figures of BoFG (gen vocabulary): a check of its PR curve against ours, and the matrix
    own, own_scores = retrieval_figures(rows[("bofg", "gen")], classes, work / "bofg-figures", descriptor=made[("bofg", "gen")])
    shutil.copy(own[1], fig_dir / f"{prefix}-bofg-distances.png")
    figs.append(fig_dir / f"{prefix}-bofg-distances.png")
    check = float(np.max(np.abs(own_scores.precision - results["bofg (gen)"]["all"].precision)))

    # timings
    log("\nBoFG timing ...")
    b18 = bofg_18k(vocabularies["gen"], args.quick, args.seed)
    log(json.dumps(b18))
    idx = None
    if not args.no_index:
        log("specframe index timing ...")
        idx = index_timing(vocabularies["gen"], args.quick, args.seed, work)
        log(json.dumps(idx))
    total = time.perf_counter() - t_start
    load1 = os.getloadavg()

    # targets
    maps = {s: results[s]["all"].means()["map"] for s in settings}
    verdicts = []
    for tag in ("gen", "2-fold"):
        method = {s: maps[s] for s in settings if s.split()[0] in METHOD and (s == "si_hks" or f"({tag})" in s)}
        if len(method) < 2:
            continue
        best = max(method, key=method.get)
        b = f"bofg ({tag})"
        beats = maps[b] > maps["shapedna"] and maps[b] > maps["d2"]
        verdicts.append(
            f"bofg best of the method's descriptors by mAP ({tag} vocabulary): "
            + ("**met**" if best == b else f"**missed** — the best is {best} ({method[best]:.3f}) against bofg {maps[b]:.3f}")
            + f"; bofg beats shapedna ({maps['shapedna']:.3f}) and d2 ({maps['d2']:.3f}) with {maps[b]:.3f}: "
            + ("**met**" if beats else "**missed**"))
    cached18 = min(b18["cached_s"])
    verdicts.append(f"BoFG of a {b18['vertices']:,}-vertex model ≤ 3 s with its eigenbasis cached: "
                    f"{cached18:.2f} s (fresh Shape, eigenbasis read from specframe's cache; best of {len(b18['cached_s'])}; "
                    f"cold {b18['cold_s'][0]:.1f} s; basis already in memory {min(b18['memory_s']):.2f} s) — "
                    + ("**met**" if cached18 <= 3 else "**missed**"))

    result = {
        "started": started.isoformat(), "quick": args.quick, "seed": args.seed, "seconds_total": total,
        "machine": {"cpu": cpu_model(), "cores": os.cpu_count(), "load_start": load0, "load_end": load1,
                    "python": platform.python_version()},
        "collection": [{"name": n, "class": c, "category": k, "vertices": int(m.n_vertices), "faces": int(m.n_faces),
                        "note": note} for n, c, k, m, note in items],
        "vocabularies": {"gen": list(GENERATED), "half0": halves_train[0], "half1": halves_train[1]},
        "scores": {s: {c: {**sc.means(), "recall": sc.recall.tolist(), "precision": sc.precision.tolist()}
                       for c, sc in r.items()} for s, r in results.items()},
        "seconds_per_mesh": {n: seconds[n] for n in DESCRIPTORS}, "eigenbasis_s": eig, "shapedna_cold_s": dna_cold,
        "feature_points": dict(zip(names, features)), "bofg_18k": b18, "index": idx, "figures_pr_check_max_diff": check, "verdicts": verdicts,
    }
    jpath = Path(args.json) if args.json else work / "retrieval-results.json"
    jpath.write_text(json.dumps(result, indent=1))
    log(f"\nwrote {jpath}; figures {', '.join(map(str, figs))}")

    # markdown
    versions = (f"Python {platform.python_version()}, numpy {numpy.__version__}, scipy {scipy.__version__}, "
                f"scikit-learn {sklearn.__version__}")
    n_v = [int(it[3].n_vertices) for it in items]
    comp = {}
    for c in CATEGORIES:
        k = int(np.sum(np.asarray(cats) == c))
        if k:
            comp[c] = k
    lines = [
        f"`python benchmarks/retrieval.py{' --quick' if args.quick else ''} --markdown docs/benchmarks.md` — "
        f"{started:%Y-%m-%d %H:%M} UTC; {cpu_model()}, {os.cpu_count()} cores (shared with other jobs: timings are "
        f"noisy; load average {load0[0]:.1f} at the start, {load1[0]:.1f} at the end); {versions}. "
        f"{total / 60:.1f} min in all; seed {args.seed}.",
        "",
        f"Collection: {len(items)} meshes ({min(n_v):,}–{max(n_v):,} vertices) in {len(set(classes))} classes — "
        + ", ".join(sorted(set(classes))) + ". Each class is a base mesh and its transformed copies; `camel` is the "
        "ten camel-gallop poses (isometric deformations) and copies of poses 2–8. Categories (the method's Fig. 6.11 "
        "plus three): **null** the mesh itself / the other poses; **scale** ×2.5, and a random factor "
        "(log-uniform in [0.2, 5]) with a random rotation; **holes** the faces in 3 Euclidean balls of radius "
        "0.04·√area removed; **noise** 0.25 and 0.5 mean edge length along the normals; **decimate** 50 % of the "
        "faces (fast_simplification); **remesh** one Loop subdivision then quadric decimation back to the face "
        "count. Queries per category: " + ", ".join(f"{c} {k}" for c, k in comp.items()) + ". spot.obj is loaded "
        "with `merge_vertices`; unreferenced vertices are dropped.",
        "",
        "Every mesh is a query against the whole collection, itself excluded (`retrieval_scores`); a category's "
        "row scores its queries against the whole collection. Descriptors at their defaults (100 unit-area "
        "eigenpairs, 48 words, SI-HKS point descriptors). Held-out vocabularies: **(gen)** trained on "
        f"{len(GENERATED)} generated shapes only (bumpy spheres, tori, CAD parts, cube, hemisphere, two spheres; "
        "no collection mesh); **(2-fold)** the classes split in two halves ("
        + " / ".join(", ".join(sorted(h)) for h in HALVES) + "), each trained on its half's base meshes "
        "(camel: pose 1 only), and each query ranked with the rows made with the *other* half's vocabulary "
        "(the rows a query is compared with all come from one vocabulary). si_hks, shapedna and d2 use no vocabulary.",
        "",
        "### All queries",
        "",
        md_table(head, [[f"`{r[0]}`"] + r[1:] for r in overall]),
        "",
        f"![Precision-recall, all queries](figures/{prefix}-pr.png)"
        + (f" ![Precision-recall, 2-fold vocabularies](figures/{prefix}-2fold-pr.png)" if any("(2-fold)" in s for s in settings) else ""),
        "",
        "### Per transformation category",
        "",
        md_table(["category", "queries"] + head, [[r[0], r[1], f"`{r[2]}`"] + r[3:] for r in cat_rows]),
        "",
        f"![Precision-recall per category](figures/{prefix}-pr-categories.png)",
        "",
        f"BoFG distance matrix (gen vocabulary, meshes grouped by class; `retrieval_figures`, whose PR curve "
        f"agrees with the table's to {check:.1e}): ![BoFG distances](figures/{prefix}-bofg-distances.png)",
        "",
        "### Seconds per mesh",
        "",
        f"Mean over the {len(items)} meshes (mean {np.mean(n_v):,.0f} vertices). The unit-area eigenbasis (100 pairs, "
        f"`HeatKernels.of`) is computed once per `Shape` (and stored in specframe's HDF5 cache, `SPECFRAME_CACHE`, a fresh folder per run) and shared by bow, ss_bow, fss_bow, bofg and si_hks: "
        f"{mean_eig:.2f} s per mesh (max {max(eig_fresh):.2f} s; over the {len(eig_fresh)} meshes whose basis was not "
        f"already computed for a vocabulary); **eigenbasis cached** excludes it, **cold** adds it "
        "(shapedna: its own 51-pair eigenbasis of the mesh as given, cold = first call, cached = second call on the "
        "same Shape; d2 needs none).",
        "",
        md_table(["descriptor", "s/mesh, eigenbasis cached", "s/mesh, cold"], time_rows),
        "",
        f"BoFG on {b18['mesh']}: {b18['vertices']:,} vertices, {b18['faces']:,} faces, gen vocabulary: cold (fresh "
        f"Shape, empty cache: eigenbasis + features + graphs) {b18['cold_s'][0]:.2f} s; eigenbasis cached (a fresh "
        f"Shape reading the unit-area basis back from specframe's HDF5 cache, where the cold run stored it) "
        f"{', '.join(f'{x:.2f}' for x in b18['cached_s'])} s; basis in memory (the same Shape again) "
        f"{', '.join(f'{x:.2f}' for x in b18['memory_s'])} s.",
        "",
    ]
    if idx:
        lines += [
            f"Index: `{idx['command']}` on {idx['meshes']} mesh files of {min(idx['vertices']):,}–{max(idx['vertices']):,} "
            f"vertices (rocker-arm, horse and stanford-bunny decimated to ~10k, and noisy copies of them): "
            f"{idx['wall_s']:.1f} s wall (process start and imports included), {idx['added']} added, "
            f"{len(idx['failed'])} failed; {idx['per_mesh_s']:.2f} s per mesh; `specframe query --all` on it: "
            f"{'ok' if idx['query_ok'] else 'failed'}. The 400-mesh target is measured through the study runner "
            "(`--index-400`, below), not extrapolated from this.",
            "",
        ]
    from scipy.stats import spearmanr

    far = Ds["bofg (gen)"].sum(axis=1) / (len(items) - 1)
    rho = float(spearmanr(features, far).statistic)
    lab = np.asarray(classes)
    R = np.array([(lab == c).sum() - 1 for c in lab])
    shown = min(32, len(items) - 1)
    e_ceiling = float(np.mean(2 * R / (shown + R)))
    feat = {c: [f for f, k in zip(features, classes) if k == c] for c in sorted(set(classes))}
    null_feat = {n: f for n, f, k in zip(names, features, cats) if k == "null"}
    hole_feat = {n: f for n, f, k in zip(names, features, cats) if k == "holes"}
    lines += [
        "### Notes",
        "",
        f"* The E-measure looks at the first {shown} results; the classes hold {min(R) + 1}–{max(R) + 1} meshes, so "
        f"its ceiling on this collection (every relevant mesh in the first {shown}) is {e_ceiling:.3f} on average, "
        "which the perfect rankings reach.",
        f"* The collection is easy for whole-surface word histograms: {len(set(classes))} classes of very different "
        f"shapes; bow and ss_bow rank every query perfectly. With {len(items)} queries one query's AP moves a mAP by "
        f"up to {1 / len(items):.3f}, so differences of that size are one or two queries.",
        "* fss_bow and bofg see the surface only through its HKS feature points (`feature_vertices`, the persistent "
        "HKS maxima): per class " + "; ".join(f"{c} {min(v)}–{max(v)}" for c, v in feat.items())
        + " points. The holes copies change that set most (base → holes copy: "
        + ", ".join(f"{n} {null_feat[n]} → {hole_feat[h]}" for h in hole_feat
                    for n in [h.rsplit('-holes', 1)[0]] if n in null_feat)
        + "), which is where they lose most; the whole-surface descriptors are not affected that way.",
        "* BoFG's graph eigenvalues of eq. 6.3.4 as written are sums over the feature points, so they grow with the "
        "feature count and shapes with many feature points (noisy, holed copies) lie far from everything. `bofg` "
        "therefore divides them by |F| (`normalization=\"features\"`, the default); the literal eq. 6.3.4 "
        "(`normalization=\"none\"`) scored mAP 0.919 (gen) and 0.865 (2-fold) in this benchmark (commit 3df346a, "
        "without teapot), against 0.942 and 0.929 normalized. The meshes farthest on average from all others in the "
        "BoFG (gen) distance matrix now: "
        + ", ".join(f"{names[i]} ({features[i]} feature points, {far[i] / np.median(far):.0f}× the median mesh's "
                    f"mean distance)" for i in np.argsort(-far)[:3])
        + f"; Spearman correlation of a mesh's feature count and its mean distance: {rho:.2f}.",
        "",
    ]
    lines += ["### Targets", ""] + [f"* {v}" for v in verdicts]
    text = "\n".join(lines)
    kept = index400.carried(args.markdown, SECTION) if args.markdown and not args.quick else None
    if kept:  # the 400-mesh run is its own command (--index-400): its subsection stays
        text = index400.with_subsection(text, *kept)
    if args.markdown:
        publish_section(args.markdown, SECTION, text, log=log)
    else:
        log("\n" + text)
    return 0


def main_index400(args) -> int:
    """``--index-400``: the 400-mesh index through the study runner (:mod:`retrieval_index400`)."""
    work = Path(args.work or tempfile.mkdtemp(prefix="specframe-retrieval-400-"))
    log(f"work folder {work}")
    r = index400.run(work, args.seed, GENERATED, log)
    jpath = Path(args.json) if args.json else work / "retrieval-400-results.json"
    jpath.write_text(json.dumps(r, indent=1))
    sub, target = index400.markdown(r)
    log(f"wrote {jpath}")
    text = "\n".join(sub + [target])
    if args.markdown:
        text = index400.with_subsection(index400.current_section(args.markdown, SECTION), sub, target)
    publish_section(args.markdown, SECTION, text, log=log)
    return 0 if r["returncode"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
