"""Benchmark: feature description and detection (chapter 5) — Table 5.1, Table 5.2, isometry, noise.

    python benchmarks/features.py [--quick] [--jobs 2] [--markdown docs/benchmarks.md]
                                  [--work /tmp/specframe-features-bench] [--fresh] [--seed 0]
    python benchmarks/features.py --timing-only | --wavelet-check | --render  [--markdown ...]

1. **Table 5.1 of the method** (time to describe one model): per mesh, in a fresh process each, the
   eigenbasis and spectral embedding (``BiharmonicField.of``: 300 eigenpairs of the cotangent
   Laplacian), ``W_f`` (``wavelet_magnitudes``: the SGW coefficients of the default signal, 5 scales),
   the candidate centres at 20 % sampling (``candidate_centres``) and the ``sgw_region`` rows of all
   candidates (``SGWRegion(radius=0.2).describe``). Once with an empty ``SPECFRAME_CACHE`` (from
   scratch), then twice more on the same cache (cached: the eigenbasis, embedding, ``W_f`` and the
   candidates are read back). Meshes: cow, fandisk, homer, rocker-arm, the horse decimated to 18,000
   vertices (the size the method quotes) and the horse. Targets (issue): an 18k-vertex model in ≤ 3 s
   cached and ≤ 8 s from scratch on 2 cores. Each run also records its process's CPU seconds (one BLAS
   thread: about the wall time on an idle core, readable when the shared machine is loaded). With
   ``--timing-only``, also the **query reuse**: ``detect`` over cow, fandisk, homer, rocker-arm and
   horse-18k from an empty cache, then a second query at another point with the same ``--radius`` (the
   candidates' rows read back) and a third with another radius (rows recomputed), each in a fresh
   process on the same cache; target: a second query ≤ 1/5 of the first.
2. **Table 5.2 on a transformed collection** (``benchmarks/features_collection.py``): copies of each
   base mesh (cow, bunny-small, fandisk) under a rigid motion, scaling × 2.5, noise of 0.5 mean edge
   length, 50 % decimation, remeshing and small holes, plus camel-gallop poses 02–10 (copies of pose
   01). Queries: per base mesh the two biharmonic end points of largest ``‖E_i‖²`` and one seeded random
   vertex (camel pose 01: three end points and two random vertices), ``Scope(radius=0.2)``, 20 %
   sampling. The collection of every query is all copies of all base meshes (the other meshes are
   distractors); the targets are the query point's counterparts on the copies of its own mesh;
   precision at k = number of targets (``specframe_features.evaluation.precision_at_k``: a detection
   hits when its centre is within 0.05·√area of a target). Per transformation: how often that copy is
   among the hits, and where each copy's own best candidate lies.
3. **Isometry** on camel-gallop: queries on pose 01, the ten poses searched; for each other pose J,
   whether the best detection on J is within 0.05·√area of the counterpart (ground truth through the
   maps, :class:`features_collection.CamelMaps`). Target ≥ 90 %.
4. **Noise**: per noise level (0, 0.1, 0.25, 0.5, 1.0 mean edge length) a collection of two noisy
   copies of every base mesh; precision at 2 for every descriptor but patch_spectrum (its rows cost
   about 10 s per 1,000 vertices); ``docs/figures/features-noise.png``.

Every descriptor (``sgw_region`` and the baselines ``d2``, ``conformal_factor``, ``sdf``,
``patch_spectrum``; ``sgw_region+mean_curvature+full+box`` is the method's own setting, and ``--descriptors``
takes any ``sgw_region+TOKEN+...`` variant: ``full`` the whole spectrum, ``box`` unit-box perimeters,
``scaling`` the scaling-function channel too, another token a signal) searches
the same candidates. A candidate's row depends only on the mesh and the descriptor's settings (the
query's fraction, and for ``sgw_region`` its ``n_bands``), so the rows of each mesh are computed once
per setting with ``detect``'s own per-mesh step and ranked with its own ``rank``; one query per
descriptor is also run through ``detect()`` itself and must give the same detections.

Prints plain tables and the Markdown section "## Feature detection"; ``--markdown PATH`` writes it into
PATH; every number goes to ``docs/figures/features-results.json``, from which ``--render`` rebuilds the
section. ``--timing-only`` reruns Table 5.1 alone (a quieter machine) and adds it to that file;
``--wavelet-check`` redoes the check of sgw_region's inputs on the copies. ``--quick``: cow, camel poses
03/05, two queries, noise 0 and 0.5, no patch_spectrum (a smoke run of a few minutes; its figure and
numbers go to the work folder).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shlex
import shutil
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import MESHES, ROOT, cpu_model, md_table, plain_table, publish_section  # noqa: E402

SECTION = "## Feature detection"
FIG = ROOT / "docs" / "figures"
FIG_REL = "figures"
RESULTS = FIG / "features-results.json"
DESCRIPTORS = ("sgw_region", "sgw_region+mean_curvature+full+box", "sgw_region+box", "sgw_region+mean_curvature",
               "sgw_region+full", "sgw_region+gaussian_curvature", "d2", "conformal_factor", "sdf", "patch_spectrum")
#: The registered descriptors and sgw_region's variants (:func:`variant_params`): the default is HKS, band-limited;
#: ``sgw_region+mean_curvature+full+box`` the method's setting (mean curvature, the whole spectrum, unit-box lengths).
OPTIONAL = ("sgw_region+box", "sgw_region+mean_curvature", "sgw_region+full", "sgw_region+gaussian_curvature")
PLAIN = ("sgw_region", "d2", "conformal_factor", "sdf", "patch_spectrum")
BASELINES = PLAIN[1:]
HKS_TIMES = 8
SAMPLING = 0.2
RADIUS = 0.2
TOLERANCE = 0.05
TIMING_MESHES = ("cow", "fandisk", "homer", "rocker-arm", "horse-18k", "horse")
HORSE_18K = 18000
NOISE_LEVELS = (0.0, 0.1, 0.25, 0.5, 1.0)
TIME_TARGETS = {"cached": 3.0, "scratch": 8.0}
PRECISION_TARGET = 0.9
TARGET_KINDS = ("rigid", "scale", "noise", "pose")
DASH = "—"

FULL = {"bases": ["cow", "bunny-small", "fandisk"], "end_points": 2, "random": 1,
        "camel_poses": list(range(2, 11)), "camel_end_points": 3, "camel_random": 2,
        "noise_levels": NOISE_LEVELS, "noise_copies": 2, "timing": TIMING_MESHES, "cached_repeats": 2}
QUICK = {"bases": ["cow"], "end_points": 1, "random": 1, "camel_poses": [3, 5],
         "camel_end_points": 1, "camel_random": 0, "noise_levels": (0.0, 0.5), "noise_copies": 1,
         "timing": ("cow",), "cached_repeats": 1}
FILES = {"cow": "cow.obj", "bunny-small": "bunny-small.obj", "fandisk": "fandisk.obj", "homer": "homer.obj",
         "rocker-arm": "rocker-arm.obj", "horse": "horse.ply", "spot": "spot.obj", "teapot": "teapot.obj"}


def log(msg: str) -> None:
    print(msg, flush=True)


def elapsed(t0: float) -> str:
    return f"[{(time.perf_counter() - t0) / 60:5.1f} min]"


def load_text() -> str:
    a, b, c = os.getloadavg()
    return f"{a:.1f} / {b:.1f} / {c:.1f}"


def pct(x) -> str:
    return DASH if x is None or not np.isfinite(x) else f"{100 * x:.1f} %"


def pts(x) -> str:
    return DASH if x is None or not np.isfinite(x) else f"{100 * x:+.1f} pts"


def secs(x) -> str:
    return DASH if x is None or not np.isfinite(x) else (f"{x:.2f}" if x < 100 else f"{x:.0f}")


def failed_text(message: str) -> str:
    return message if message.startswith("not run") else f"failed: {message}"


def show(title: str, header, rows) -> None:
    log(f"\n{title}\n{plain_table(header, rows)}\n")


# --------------------------------------------------------------------------------------------
# 1. Table 5.1: one model at a time, in a fresh process
# --------------------------------------------------------------------------------------------


def mesh_file(name: str, work: Path) -> str:
    if name == "horse-18k":
        target = work / "horse-18k.ply"
        if not target.exists():
            from features_collection import decimated
            from specframe.plugin.hooks import load_mesh

            horse = load_mesh(MESHES / "horse.ply")
            faces = int(round(horse.n_faces * HORSE_18K / horse.n_vertices))
            decimated(horse.vertices, horse.faces, faces).save(target)
        return str(target)
    return str(MESHES / FILES[name])


def timing_child(path: str) -> None:
    """Print the JSON timings of one model (run as ``features.py --timing-child PATH``)."""
    t_start = time.perf_counter()
    from specframe import Shape
    from specframe._util.threads import limited_blas
    from specframe.plugin.hooks import load_mesh
    from specframe_features.field import BiharmonicField
    from specframe_features.sampling import candidate_centres
    from specframe_features.sgw_region import SGWRegion
    from specframe_features.wavelets import wavelet_magnitudes

    t_import = time.perf_counter() - t_start
    out = {"import": t_import}
    with limited_blas():
        t = time.perf_counter()
        cpu = time.process_time()
        shape = Shape(load_mesh(path))
        out["load"] = time.perf_counter() - t
        out["n"] = shape.n_vertices
        t = time.perf_counter()
        field = BiharmonicField.of(shape)
        out["eigen"] = time.perf_counter() - t
        desc = SGWRegion(radius=RADIUS)
        t = time.perf_counter()
        wavelet_magnitudes(field.shape, desc.signal, desc.signal_parameters(), desc.n_scales, desc.lower, desc.upper, desc.laplacian,
                           desc.spectrum, desc.n_eigenvectors)
        out["wf"] = time.perf_counter() - t
        t = time.perf_counter()
        centres = candidate_centres(field, SAMPLING)
        out["sampling"] = time.perf_counter() - t
        t = time.perf_counter()
        rows = desc.describe(shape, centres)
        out["describe"] = time.perf_counter() - t
        out["cpu"] = time.process_time() - cpu          # this process's CPU seconds for the same stages
    out["candidates"] = int(len(centres))
    out["dimension"] = int(rows.shape[1])
    out["total"] = out["load"] + out["eigen"] + out["wf"] + out["sampling"] + out["describe"]
    print("RESULT " + json.dumps(out))


def run_child(path: str, cache: Path) -> dict:
    env = dict(os.environ, SPECFRAME_CACHE=str(cache))
    proc = subprocess.run([sys.executable, __file__, "--timing-child", path], capture_output=True, text=True, env=env)
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    raise RuntimeError(f"timing of {path} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}")


def table_51(names, work: Path, repeats: int, t0: float) -> dict:
    """Table 5.1's timings (see the module doc): per model, from scratch and cached (best of ``repeats``)."""
    models = {}
    for name in names:
        path = mesh_file(name, work)
        cache = work / f"timing-cache-{name}"
        shutil.rmtree(cache, ignore_errors=True)
        cache.mkdir(parents=True)
        scratch = run_child(path, cache)
        cached = [run_child(path, cache) for _ in range(repeats)]
        best = min(cached, key=lambda r: r["total"])
        models[name] = {"scratch": scratch, "cached": best, "cached_all": cached, "load_average": load_text()}
        log(f"{elapsed(t0)} Table 5.1 {name} ({scratch['n']:,} vertices, {scratch['candidates']} candidates): "
            f"from scratch {scratch['total']:.2f} s (eigen {scratch['eigen']:.2f}, W_f {scratch['wf']:.2f}, sampling "
            f"{scratch['sampling']:.2f}, rows {scratch['describe']:.2f}); cached {best['total']:.2f} s; load {load_text()}")
        shutil.rmtree(cache, ignore_errors=True)
    return {"models": models, "repeats": repeats}


def timing_table(t51: dict) -> tuple[list, list]:
    header = ["model", "vertices", "candidates", "eigenbasis s", "W_f s", "sampling s", "rows s", "total s",
              "cached: eigenbasis s", "cached: W_f s", "cached: rows s", "cached: total s",
              "s per 1k vertices (scratch / cached)"]
    with_cpu = all("cpu" in r["scratch"] for r in t51["models"].values())
    if with_cpu:
        header += ["CPU s (scratch / cached)"]
    rows = []
    for name, r in t51["models"].items():
        s, c = r["scratch"], r["cached"]
        rows.append([name, f"{s['n']:,}", f"{s['candidates']:,}", secs(s["eigen"]), secs(s["wf"]), secs(s["sampling"]),
                     secs(s["describe"]), secs(s["total"]), secs(c["eigen"]), secs(c["wf"]), secs(c["describe"]),
                     secs(c["total"]), f"{1000 * s['total'] / s['n']:.2f} / {1000 * c['total'] / c['n']:.2f}"]
                    + ([f"{secs(s['cpu'])} / {secs(c['cpu'])}"] if with_cpu else []))
    return header, rows


def at_18k(t51: dict) -> tuple[dict, list[str]]:
    """The seconds of an 18k-vertex model (measured on horse-18k; interpolated between the models that
    bracket it) and the sentences saying so."""
    models = t51["models"]
    ns = {k: r["scratch"]["n"] for k, r in models.items()}
    notes, out = [], {}
    below = [k for k in models if ns[k] <= HORSE_18K and k != "horse-18k"]
    above = [k for k in models if ns[k] >= HORSE_18K and k != "horse-18k"]
    if below and above:
        lo, hi = max(below, key=lambda k: ns[k]), min(above, key=lambda k: ns[k])
        w = (HORSE_18K - ns[lo]) / (ns[hi] - ns[lo])
        inter = {m: models[lo][m]["total"] + w * (models[hi][m]["total"] - models[lo][m]["total"])
                 for m in ("scratch", "cached")}
        out["interpolated"] = inter
        notes.append(f"interpolated linearly in n between {lo} ({ns[lo]:,}) and {hi} ({ns[hi]:,}): "
                     f"{inter['scratch']:.1f} s from scratch, {inter['cached']:.1f} s cached")
    if "horse-18k" in models:
        r = models["horse-18k"]
        out["measured"] = {m: r[m]["total"] for m in ("scratch", "cached")}
        notes.append(f"measured on horse-18k ({r['scratch']['n']:,} vertices): {out['measured']['scratch']:.1f} s "
                     f"from scratch, {out['measured']['cached']:.1f} s cached" + _cpu_note(r))
        if "cpu" in r["scratch"]:
            out["cpu"] = {m: r[m]["cpu"] for m in ("scratch", "cached")}
    return out, notes


def _cpu_note(r: dict) -> str:
    if "cpu" not in r["scratch"]:
        return ""
    return (f" (CPU seconds of the process: {r['scratch']['cpu']:.1f} / {r['cached']['cpu']:.1f}; one BLAS thread, "
            "so on an idle core the wall time is about the CPU time)")


def timing_verdicts(t51: dict, label: str = "") -> list[str]:
    values, _ = at_18k(t51)
    use = values.get("measured") or values.get("interpolated")
    if not use:
        return []
    src = "horse-18k" if "measured" in values else "interpolated"
    out = []
    for mode, target in (("cached", TIME_TARGETS["cached"]), ("scratch", TIME_TARGETS["scratch"])):
        v = use[mode]
        what = "with the eigenbasis cached" if mode == "cached" else "from scratch"
        cpu = values.get("cpu", {}).get(mode) if src == "horse-18k" else None
        out.append(f"18k-vertex model {what}{label} ({src}): {v:.1f} s"
                   + (f" ({cpu:.1f} CPU s)" if cpu is not None else "") + f", target ≤ {target:g} s: "
                   + ("**met**" if v <= target else f"**missed** ({v / target:.1f}× the target)"))
    return out


#: Query reuse: a collection searched from an empty cache, then again (fresh processes, same cache).
REUSE_QUERY = "cow"
REUSE_COLLECTION = ("cow", "fandisk", "homer", "rocker-arm", "horse-18k")
REUSE_RUNS = (("first query (empty cache)", 0, 0.2), ("second query, another point, the same --radius", 1, 0.2),
              ("third query, another point and --radius 0.25", 2, 0.25))


def query_child(spec: str) -> None:
    """Print the JSON seconds of one ``detect`` (run as ``features.py --query-child JSON``)."""
    from specframe import Shape
    from specframe.plugin.hooks import load_mesh
    from specframe_features.detect import detect
    from specframe_features.regions import Scope

    job = json.loads(spec)
    t, cpu = time.perf_counter(), time.process_time()
    shape = Shape(load_mesh(job["query"]))
    point = int(job["which"]) * (shape.n_vertices // 3)
    res = detect(shape, job["query"], point, Scope(radius=job["radius"]), job["collection"], top=10, jobs=1)
    print("RESULT " + json.dumps({"seconds": time.perf_counter() - t, "cpu": time.process_time() - cpu,
                                  "detect": res.seconds, "point": point,
                                  "candidates": res.n_candidates, "timings": res.timings,
                                  "top": [[d.mesh, d.centre] for d in res.detections]}))


def query_reuse(work: Path, t0: float) -> dict:
    """The seconds of the queries of :data:`REUSE_RUNS` over :data:`REUSE_COLLECTION`, one fresh process each
    on one cache (emptied first)."""
    cache = work / "query-reuse-cache"
    shutil.rmtree(cache, ignore_errors=True)
    cache.mkdir(parents=True)
    collection = [mesh_file(n, work) for n in REUSE_COLLECTION]
    env = dict(os.environ, SPECFRAME_CACHE=str(cache))
    runs = []
    for label, which, radius in REUSE_RUNS:
        spec = json.dumps({"query": mesh_file(REUSE_QUERY, work), "which": which, "radius": radius,
                           "collection": collection})
        proc = subprocess.run([sys.executable, __file__, "--query-child", spec], capture_output=True, text=True,
                              env=env)
        line = next((x for x in proc.stdout.splitlines() if x.startswith("RESULT ")), None)
        if line is None:
            raise RuntimeError(f"query {label!r} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}")
        runs.append({"label": label, "radius": radius, "load_average": load_text(), **json.loads(line[7:])})
        log(f"{elapsed(t0)} query reuse: {label}: {runs[-1]['seconds']:.2f} s; load {load_text()}")
    shutil.rmtree(cache, ignore_errors=True)
    return {"query": REUSE_QUERY, "collection": list(REUSE_COLLECTION), "runs": runs,
            "vertices": sum(_vertex_count(p) for p in collection)}


def _vertex_count(path: str) -> int:
    from specframe.plugin.hooks import load_mesh

    return int(load_mesh(path).n_vertices)


def reuse_lines(reuse: dict) -> list[str]:
    """The query-reuse paragraph of Table 5.1's section and its verdicts."""
    first = reuse["runs"][0]["seconds"]
    text = (f"Queries over a collection ({', '.join(reuse['collection'])}: {reuse['vertices']:,} vertices; query on "
            f"{reuse['query']}, `Scope(radius=R)`, top 10, one process): " + "; ".join(
                f"{r['label']}: {r['seconds']:.2f} s ({r['seconds'] / first:.0%} of the first; {r['cpu']:.2f} CPU s, "
                f"load {r['load_average']})" for r in reuse["runs"])
            + ". A second query reads each mesh's eigenbasis, embedding, W_f and candidates from the cache, and "
            "the candidates' rows too when its descriptor settings (the scope fraction, n_bands) are those of an "
            "earlier query; the region vertex sets are recomputed from the distances.")
    return [text]


def reuse_verdicts(reuse: dict) -> list[str]:
    first = reuse["runs"][0]["seconds"]
    out = []
    for r in reuse["runs"][1:]:
        ratio = r["seconds"] / first
        out.append(f"{r['label']}: {r['seconds']:.2f} s = {ratio:.0%} of the first ({first:.2f} s), target ≤ 20 %: "
                   + ("**met**" if ratio <= 0.2 else "**missed**"))
    return out


# --------------------------------------------------------------------------------------------
# the collections, the queries and the candidate rows
# --------------------------------------------------------------------------------------------


class Query:
    def __init__(self, base: str, label: str, point: int, shape, q):
        self.base, self.label, self.point, self.shape, self.q = base, label, int(point), shape, q
        self._anchors: dict = {}

    def anchor(self, desc):
        """detect's point signature of the query point (for localization), once per basis size."""
        from specframe_features.localize import PointSignature

        m = int(getattr(desc, "n_eigenvectors", 300))
        if m not in self._anchors:
            self._anchors[m] = PointSignature(self.shape, self.point, n_eigenvectors=m)
        return self._anchors[m]

    @property
    def name(self) -> str:
        return f"{self.base} {self.label}"


def choose_points(shape, n_end: int, n_random: int, seed: int, base: str) -> list[tuple[str, int]]:
    """The ``n_end`` end points of largest ``‖E_i‖²`` and ``n_random`` seeded random used vertices."""
    from specframe.mesh.topology import referenced
    from specframe_features.field import BiharmonicField
    from specframe_features.sampling import end_points

    field = BiharmonicField.of(shape)
    ends = end_points(field)
    size = np.einsum("ij,ij->i", field.embedding, field.embedding)
    order = ends[np.argsort(-size[ends], kind="stable")]
    out = [(f"end {i + 1} (v{int(v)})", int(v)) for i, v in enumerate(order[:n_end])]
    rng = np.random.default_rng([seed, 7, sum(map(ord, base))])
    used = np.flatnonzero(referenced(shape.mesh.faces, shape.n_vertices))
    taken = {v for _, v in out}
    while len(out) < n_end + n_random:
        v = int(rng.choice(used))
        if v not in taken:
            taken.add(v)
            out.append((f"random (v{v})", v))
    return out


def make_queries(base: str, shape, points) -> list[Query]:
    from specframe_features.detect import make_query
    from specframe_features.regions import Scope

    return [Query(base, label, v, shape, make_query(shape, base, v, Scope(radius=RADIUS))) for label, v in points]


def variant_params(name: str) -> dict:
    """sgw_region's settings of a variant ``sgw_region+A+B``: ``full`` the method's spectrum, ``box`` its
    unit-box perimeters, ``scaling`` the SGW scaling-function channel too, any other token a registered
    signal (``hks`` with ``HKS_TIMES`` times)."""
    from specframe.plugin.registry import create

    params: dict = {}
    for token in name.split("+")[1:]:
        if token == "full":
            params["spectrum"] = "full"
        elif token == "box":
            params["lengths"] = "box"
        elif token == "scaling":
            params["scaling"] = True
        else:
            params["signal"] = create("signal", "hks", n_times=HKS_TIMES) if token == "hks" else token
    return params


def descriptor_for(name: str, q):
    from specframe_features.detect import make_descriptor

    if name.startswith("sgw_region+"):
        return make_descriptor("sgw_region", variant_params(name), fraction=q.fraction, n_bands=q.n_bands)
    return make_descriptor(name, None, fraction=q.fraction, n_bands=q.n_bands)


def descriptor_key(desc) -> tuple:
    """A descriptor's name and settings; floats to 12 digits (a query's fraction ``S_s / max D`` is 0.2 up to
    rounding, so that every query with ``Scope(radius=0.2)`` shares one set of rows)."""
    params = desc.get_params() if hasattr(desc, "get_params") else {}
    norm = {k: (float(f"{v:.12g}") if isinstance(v, float) else v) for k, v in params.items()}
    return (desc.name, tuple(sorted((k, repr(v)) for k, v in norm.items())))


def _timed_search(path: str, desc, rate: float):
    from specframe_features.detect import _search_mesh

    t = time.perf_counter()
    r = _search_mesh(path, desc, rate, reuse=False)       # the rows' own cost, never cached rows
    return r, time.perf_counter() - t


class Rows:
    """The candidates of every mesh, per descriptor setting: ``centres``, ``rows``, region ``masks``."""

    def __init__(self, jobs: int, t0: float, refine: int, localize: float):
        self.jobs, self.t0, self.refine, self.localize = jobs, t0, refine, localize
        self.data: dict = {}              # (digest, key) -> result dict
        self.seconds: dict = {}           # (digest, key) -> seconds
        self.digest: dict[str, str] = {}  # path -> mesh digest
        self.size: dict[str, int] = {}
        self.masks: dict = {}             # digest -> masks (shared by every descriptor: same field, same fraction)
        self.failed: dict[str, str] = {}  # descriptor label -> message
        self.label: dict = {}             # descriptor key -> label

    def add_meshes(self, meshes: dict) -> None:
        for path, mesh in meshes.items():
            self.digest[path] = mesh.digest
            self.size[mesh.digest] = mesh.n_vertices

    def compute(self, work: list) -> None:
        """Rows for each ``(descriptor, paths)`` of ``work`` (meshes not computed before with that setting)."""
        from specframe._util.pool import map_local

        for label, desc, paths in work:
            key = descriptor_key(desc)
            self.label[key] = label
            if label in self.failed:
                continue
            todo = {}
            for path in paths:
                dig = self.digest[path]
                if (dig, key) not in self.data and dig not in todo:
                    todo[dig] = path
            if not todo:
                continue
            order = sorted(todo, key=lambda d: -self.size[d])
            t = time.perf_counter()
            try:
                found = map_local(_timed_search, [(todo[d], desc, SAMPLING) for d in order], jobs=self.jobs)
            except Exception as exc:  # a baseline that cannot run at all: reported in the tables
                self.failed[label] = f"{type(exc).__name__}: {exc}".splitlines()[0][:200]
                log(f"{elapsed(self.t0)} {label}: failed ({self.failed[label]})")
                continue
            errors = 0
            for d, (r, s) in zip(order, found):
                if "error" not in r:
                    if d not in self.masks:
                        self.masks[d] = r["masks"]
                    r = {"centres": r["centres"], "rows": r["rows"]}
                else:
                    errors += 1
                self.data[(d, key)] = r
                self.seconds[(d, key)] = s
            extra = f" n_bands={desc.n_bands}" if hasattr(desc, "n_bands") else ""
            log(f"{elapsed(self.t0)} rows of {label}{extra}: {len(order)} meshes in {time.perf_counter() - t:.1f} s "
                f"({sum(s for _, s in found):.1f} s of work){f', {errors} failed' if errors else ''}; load {load_text()}")

    def search(self, query: Query, name: str, collection: list[str], top: int):
        """``detect``'s ranking of ``collection`` for ``query`` with descriptor ``name`` (rows from here)."""
        from specframe_features.detect import Detection, _offset, load_shape, refined_ranking

        desc = descriptor_for(name, query.q)
        key = descriptor_key(desc)
        if name in self.failed:
            raise RuntimeError(self.failed[name])
        if hasattr(desc, "describe_regions"):
            qrow = desc.describe_regions(query.shape, [query.q.region])
        else:
            qrow = desc.describe(query.shape, np.array([query.q.point]))
        qrow = np.asarray(qrow, dtype=np.float64)
        good, failures = [], []
        for path in collection:
            d = self.digest[path]
            r = self.data[(d, key)]
            if "error" in r:
                failures.append((path, r["error"]))
            elif len(r["centres"]):
                good.append((path, r, self.masks[d]))
        if not good:
            return [], failures, {}
        rows = np.vstack([r["rows"] for _, r, _ in good])
        mesh_of = np.concatenate([np.full(len(r["centres"]), i) for i, (_, r, _) in enumerate(good)])
        scores = np.asarray(desc.distance(qrow, rows), dtype=np.float64)[0]
        centres = np.concatenate([r["centres"] for _, r, _ in good])
        anchor = query.anchor(desc) if self.localize > 0 else None
        kept = refined_ranking(scores, mesh_of, centres, [m for _, _, m in good], desc, qrow, rows,
                               lambda m: load_shape(good[m][0]), top=top, steps=self.refine, anchor=anchor,
                               localize=self.localize)
        out = [Detection(place, good[f.mesh][0], f.centre, f.score, np.flatnonzero(np.unpackbits(f.mask)))
               for place, f in enumerate(kept, 1)]
        best = {}                         # each mesh's best candidate: its first detection in the ranking
        for m, (path, r, _) in enumerate(good):
            lo = _offset(mesh_of, m)
            j = lo + int(np.argmin(scores[lo:lo + len(r["centres"])]))
            best[path] = (int(centres[j]), float(scores[j]))
        return out, failures, best

    def seconds_per_kvertex(self, name: str) -> float:
        total = sum(s for (d, key), s in self.seconds.items() if self.label[key] == name)
        verts = sum(self.size[d] for (d, key) in self.seconds if self.label[key] == name)
        return 1000.0 * total / verts if verts else float("nan")


def check_against_detect(rows: Rows, query: Query, collection: list[str], jobs: int) -> dict:
    """Run ``detect()`` itself for ``query`` with every descriptor; compare with :meth:`Rows.search`."""
    from specframe_features.detect import detect
    from specframe_features.regions import Scope

    out = {}
    for name in PLAIN:
        if name in rows.failed:
            out[name] = {"status": failed_text(rows.failed[name])}
            continue
        try:
            res = detect(query.shape, query.base, query.point, Scope(radius=RADIUS), collection, descriptor=name,
                         sampling=SAMPLING, top=10, jobs=jobs, refine=rows.refine,
                         localize=rows.localize)
        except Exception as exc:
            out[name] = {"status": f"failed: {type(exc).__name__}: {exc}".splitlines()[0][:200]}
            continue
        mine, _, _ = rows.search(query, name, collection, top=10)
        theirs = [(d.mesh, d.centre) for d in res.detections]
        same = theirs == [(d.mesh, d.centre) for d in mine]
        close = same and np.allclose([d.score for d in res.detections], [d.score for d in mine], rtol=1e-9, atol=1e-12)
        out[name] = {"status": "identical" if close else ("same order, scores differ" if same else "DIFFERENT"),
                     "seconds": res.seconds, "timings": res.timings, "n_candidates": res.n_candidates,
                     "detect": theirs, "benchmark": [(d.mesh, d.centre) for d in mine]}
        log(f"  detect() check {name}: {out[name]['status']} ({res.seconds:.1f} s, {res.n_candidates} candidates)")
    return out


# --------------------------------------------------------------------------------------------
# scoring
# --------------------------------------------------------------------------------------------


def group(kind: str) -> str:
    """A copy's transformation type (the camel poses are one type)."""
    return "pose" if kind.startswith("pose") else kind


def mean(values) -> float:
    values = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.mean(values)) if values else float("nan")


def table_52(rows: Rows, queries: list[Query], copies: dict, meshes: dict, camel_truth: dict) -> dict:
    """Precision at k (k = the query's targets) over the whole collection, per query and descriptor."""
    from specframe_features.evaluation import Target, hits, precision_at_k

    collection = [c.path for cs in copies.values() for c in cs]
    per_query = []
    for query in queries:
        targets, kinds = [], []
        for c in copies[query.base]:
            v = camel_truth[(query.point, c.kind)] if query.base == "camel" else int(c.truth[query.point])
            if v < 0:
                continue
            targets.append(Target(c.path, v))
            kinds.append(c.kind)
        k = len(targets)
        entry = {"query": query.name, "base": query.base, "point": query.point, "k": k, "n_bands": query.q.n_bands,
                 "region_vertices": int(query.q.region.vertices.size), "descriptors": {}}
        for name in DESCRIPTORS:
            if name in rows.failed:
                continue
            dets, fails, best = rows.search(query, name, collection, top=max(k, 10))
            p = precision_at_k(dets, targets, meshes, k=k, tolerance=TOLERANCE)
            per_kind = {kind: bool(any(hits(dets[:k], [t], meshes, TOLERANCE))) for kind, t in zip(kinds, targets)}
            # the best candidate of each copy (its first detection, whatever its rank): distance to the counterpart
            dist = {}
            for kind, t in zip(kinds, targets):
                if t.mesh in best:
                    m = meshes[t.mesh]
                    dist[kind] = float(np.linalg.norm(m.vertices[best[t.mesh][0]] - m.vertices[t.vertex])
                                       / math.sqrt(m.area))
            # mesh level: of the k meshes whose best candidates score best, how many are copies of the query's mesh
            ranked = sorted(best, key=lambda path: best[path][1])[:k]
            relevant = {t.mesh for t in targets}
            entry["descriptors"][name] = {
                "precision": p, "hits": per_kind, "failures": fails, "best_distance": dist,
                "mesh_precision": sum(path in relevant for path in ranked) / k if k else float("nan"),
                "top": [{"mesh": Path(d.mesh).name, "centre": d.centre, "score": d.score} for d in dets[:k]]}
        per_query.append(entry)
    return summarize_52(per_query)


def summarize_52(per_query: list) -> dict:
    bases = list(dict.fromkeys(e["base"] for e in per_query))
    names = [n for n in DESCRIPTORS if any(n in e["descriptors"] for e in per_query)]
    summary = {}
    for name in names:
        es = [e for e in per_query if name in e["descriptors"]]
        sm = {b: mean([e["descriptors"][name]["precision"] for e in es if e["base"] == b]) for b in bases}
        sm["all"] = mean([e["descriptors"][name]["precision"] for e in es])
        sm["mesh_precision"] = mean([e["descriptors"][name]["mesh_precision"] for e in es])
        hit, dist = {}, {}
        for e in es:
            for kind, h in e["descriptors"][name]["hits"].items():
                hit.setdefault(group(kind), []).append(float(h))
            for kind, d in e["descriptors"][name]["best_distance"].items():
                dist.setdefault(group(kind), []).append(d)
        sm["kinds"] = {k: mean(v) for k, v in hit.items()}
        sm["median_distance"] = {k: float(np.median(v)) for k, v in dist.items()}
        sm["best_hit"] = {k: mean([float(x <= TOLERANCE) for x in v]) for k, v in dist.items()}
        summary[name] = sm
    return {"per_query": per_query, "summary": summary, "bases": bases,
            "counts": {b: sum(1 for e in per_query if e["base"] == b) for b in bases},
            "k": {b: next(e["k"] for e in per_query if e["base"] == b) for b in bases}}


def isometry(rows: Rows, queries: list[Query], poses: dict, meshes: dict, camel_truth: dict, agreement: dict) -> dict:
    """Best detection on each pose J ≠ 01 against the counterpart of the query point."""
    from specframe_features.evaluation import Target, hits

    collection = list(poses.values())
    out = {}
    for name in DESCRIPTORS:
        if name in rows.failed:
            continue
        pairs = []
        for query in queries:
            dets, _, _ = rows.search(query, name, collection, top=20 * len(collection))
            for J, path in poses.items():
                if J == 1:
                    continue
                on = [d for d in dets if d.mesh == path]
                target = Target(path, camel_truth[(query.point, f"pose {J:02d}")])
                first = bool(on) and hits(on[:1], [target], meshes, TOLERANCE)[0]
                second = bool(on) and any(hits(on[:2], [target], meshes, TOLERANCE))
                m = meshes[path]
                far = (float(np.linalg.norm(m.vertices[on[0].centre] - m.vertices[target.vertex]) / math.sqrt(m.area))
                       if on else float("nan"))
                pairs.append({"query": query.name, "pose": J, "top1": bool(first), "top2": bool(second),
                              "reliable": agreement[(query.point, J)] > 0.5, "distance": far,
                              "centre": on[0].centre if on else None, "target": target.vertex})
        rel = [p for p in pairs if p["reliable"]]
        out[name] = {"pairs": pairs, "top1": mean([p["top1"] for p in rel]), "top2": mean([p["top2"] for p in rel]),
                     "top1_all": mean([p["top1"] for p in pairs]), "n_reliable": len(rel), "n_pairs": len(pairs)}
    return out


def noise_curve(rows: Rows, queries: list[Query], levels, noisy: dict, meshes: dict, t0: float,
                names: list[str]) -> dict:
    from specframe_features.evaluation import Target, precision_at_k

    out = {n: {} for n in names}
    for level in levels:
        collection = [c.path for b in noisy for c in noisy[b][level]]
        for name in out:
            values = []
            for query in queries:
                targets = [Target(c.path, query.point) for c in noisy[query.base][level]]
                dets, _, _ = rows.search(query, name, collection, top=max(len(targets), 10))
                values.append(precision_at_k(dets, targets, meshes, tolerance=TOLERANCE))
            out[name][f"{level:g}"] = mean(values)
        log(f"{elapsed(t0)} noise {level:g}: " + ", ".join(f"{n} {pct(out[n][f'{level:g}'])}" for n in out))
    return out


def plot_noise(curve: dict, levels, folder: Path = FIG) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=120)
    for name, values in curve.items():
        ax.plot(list(levels), [100 * values[f"{lv:g}"] for lv in levels], marker="o",
                linewidth=2.5 if name == "sgw_region" else 1.3, label=name)
    ax.set_xlabel("noise amplitude (mean edge lengths, along normals)")
    ax.set_ylabel("precision at k (%)")
    ax.set_ylim(-2, 102)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title("Detection precision against noise")
    fig.tight_layout()
    fig.savefig(folder / "features-noise.png")
    plt.close(fig)
    log(f"wrote {folder / 'features-noise.png'}")


# --------------------------------------------------------------------------------------------
# the Markdown section, from the results alone
# --------------------------------------------------------------------------------------------


def bold(name: str) -> str:
    return f"**{name}**" if name == "sgw_region" else name


def shown(results: dict) -> list[str]:
    """The descriptors in the tables: those run, or failed (not those left out with --descriptors)."""
    failed = results["failed"]
    return [n for n in DESCRIPTORS if not failed.get(n, "").startswith("not run")]


def diff_row(values: dict, columns, label="sgw_region − best baseline") -> list:
    """``values[name][column]``: sgw_region minus the best baseline per column, naming the baseline."""
    base = [n for n in BASELINES if n in values]
    if "sgw_region" not in values or not base:
        return []
    row = [label]
    for col in columns:
        got = [n for n in base if np.isfinite(values[n].get(col, np.nan))]
        if not got or not np.isfinite(values["sgw_region"].get(col, np.nan)):
            row.append(DASH)
            continue
        best = max(got, key=lambda n: values[n][col])
        row.append(f"{pts(values['sgw_region'][col] - values[best][col])} (vs {best})")
    return row


def render(results: dict) -> str:
    """The section "## Feature detection" from the results dictionary (what features-results.json holds)."""
    cfg, failed = results["config"], results["failed"]
    names = shown(results)

    def missing(n, width):
        return [bold(n), failed_text(failed[n])] + [""] * (width - 1)

    v = results["versions"]
    head = (f"`{results['command']}` — {results['date'][:16].replace('T', ' ')} UTC; {results['cpu']}, "
            f"{results['cores']} cores, no GPU (shared with other jobs: timings are noisy; load average "
            f"{results['load_average']['start']} at the start, {results['load_average']['end']} at the end); Python "
            f"{results['python']}, " + ", ".join(f"{k} {x}" for k, x in v.items())
            + f"; specframe at commit {results.get('commit', '?')}. {results['minutes']:.1f} min in all (Table 5.1 "
            f"{results['seconds']['timing'] / 60:.1f} min, candidate rows {results['seconds']['rows'] / 60:.1f} min). "
            f"Numbers: [{FIG_REL}/features-results.json]({FIG_REL}/features-results.json)."
            + (" `--quick`: cow, camel poses 03/05, two queries, noise 0 and 0.5, no patch_spectrum."
               if results["quick"] else ""))
    parts = [SECTION, head]

    # --- Table 5.1
    t51 = results.get("table_5_1")
    alone = results.get("table_5_1_alone")
    if t51 or alone:
        md = ["### Table 5.1: time to describe one model", "",
              "Per model, in a fresh process (imports not counted), under the library's BLAS policy (one thread, as "
              "`detect` runs each mesh): **eigenbasis** = `BiharmonicField.of(shape)` (300 eigenpairs of the cotangent "
              "Laplacian of the unit-box shape, and the spectral embedding), **W_f** = `wavelet_magnitudes` (mean "
              "curvature, 5 SGW scales, Chebyshev filtering of the whole spectrum), **sampling** = "
              "`candidate_centres(field, 0.2)` (end points + farthest-point sampling to 20 %; cached per mesh, hence "
              "0 s in the cached runs), **rows** = `SGWRegion(radius=0.2).describe(shape, centres)` (every "
              "candidate's row: band sums, perimeters, distance distributions); total includes reading the file. From "
              "scratch: empty `SPECFRAME_CACHE`; cached: the same cache again (eigenbasis, embedding, W_f and "
              "candidates read back; best of the repeats). horse-18k is `horse.ply` decimated by quadric edge collapse "
              "(fast-simplification) to 18,000 vertices, the method's average model size (SHREC 2007). Where there are "
              "two tables, they differ by the machine's load and possibly by the code (each names its commit)."]
        for label, data in (("In the full run", t51), ("Alone", alone)):
            if not data:
                continue
            header, rows = timing_table(data)
            _, notes = at_18k(data)
            intro = (f"{label} (best of {data['repeats']} cached runs"
                     + (f"; `{data['command']}`, {data['date'][:16].replace('T', ' ')} UTC, load average "
                        f"{data['load_average']['start']} → {data['load_average']['end']}, commit {data.get('commit', '?')}"
                        if "command" in data else "") + "):")
            md += ["", intro, "", md_table(header, rows), "", "An 18,000-vertex model: " + "; ".join(notes) + "."]
            if data.get("query_reuse"):
                md += [""] + reuse_lines(data["query_reuse"])
        md += ["", "The method (Table 5.1; a 3.5 GHz i7, CUDA for the wavelets): 0.38 min = 23 s per 18k model "
               "(SHREC 2007), dinosaur 14K 0.33 min (eigen 0.17, W_f 0.14), dog 26K 0.69, armadillo 34K 0.97, "
               "Santa 75K 2.32; its total is about eigen + W_f, i.e. building the candidates' descriptors is not "
               "its cost. Here eigen + W_f of horse-18k take "
               + "; ".join(f"{secs(d['models']['horse-18k']['scratch']['eigen'] + d['models']['horse-18k']['scratch']['wf'])} s"
                           f" ({lbl})" for lbl, d in (("full run", t51), ("alone", alone))
                           if d and "horse-18k" in d["models"])
               + ". The rows of the candidates are the rest. Each region's work is proportional to the region: "
               "a block of nearby candidates (the leaf order of a kd-tree on their first embedding coordinates) takes "
               "a lower bound of the biharmonic distance from the first 16 embedding coordinates to find a superset "
               "of its regions' vertices and an upper bound (the rest's norms) to find each centre's farthest vertex, "
               "both first on clusters of vertices (kd-tree leaves with centroid, radius and largest tail) and then "
               "on the members of the clusters they keep, then exact distances only on those vertices and their "
               "one-ring, whose faces it takes through a vertex-to-face incidence; the contour statistics handle "
               "each crossing of a face and a level once, from the face's corner on its own side of the level "
               "(`specframe_features.neighbourhoods`, `specframe_features.contours`). Rows equal those of the "
               "whole-field computation up to round-off (`plugins/specframe-features/tests/test_neighbourhoods.py`). "
               "The commit of the full run above predates this (its rows computed every candidate's distances to "
               "every vertex)."]
        parts.append("\n".join(md))

    # --- Table 5.2
    t52 = results["table_5_2"]
    summ, bases = t52["summary"], t52["bases"]
    setup = (
        "### Table 5.2: precision on a transformed collection\n\n"
        "Base meshes " + ", ".join(f"{b} ({results['base_vertices'][b]:,})" for b in cfg["bases"])
        + " and camel-gallop pose 01 (4,999). Copies of each base mesh (`benchmarks/features_collection.py`, seed "
        f"{results['seed']}): **rigid** (random rotation, translation by one bounding-box diagonal), **scale** (× 2.5), "
        "**noise** (each vertex along its normal by U(−1, 1) × 0.5 mean edge length), **decimate** (quadric edge "
        "collapse to 50 % of the faces, fast-simplification), **remesh** (one Loop subdivision, trimesh, then quadric "
        "edge collapse back to the original face count), **holes** (3 Euclidean balls of radius 0.04·√area, at least "
        "0.25·√area from every query point and from each other, their faces removed); the camel's copies are poses "
        + ", ".join(f"{J:02d}" for J in cfg["camel_poses"]) + ". Counterparts: the same vertex id (rigid, scale, "
        "noise), the copy's vertex nearest to the original position (decimate, remesh, holes: the copies keep the "
        f"original frame), the camel maps (see Isometry). Queries: per base mesh the {cfg['end_points']} biharmonic "
        f"end point(s) of largest ‖E_i‖² (`end_points` of the field) and {cfg['random']} seeded random vertex; camel: "
        f"{cfg['camel_end_points']} end points and {cfg['camel_random']} random vertices; `Scope(radius={RADIUS})`, "
        f"`sampling={SAMPLING}`, default descriptor parameters (sgw_region: HKS at 8 times, wavelets band-limited to the 300 eigenpairs, automatic ω; perimeters in units of √area; sgw_region+mean_curvature+full+box: the method's setting, mean curvature, the whole spectrum and unit-box perimeters). One "
        f"collection for every query: all {results['collection_size']} copies. **Precision at k**, k = the query's "
        f"relevant regions (its mesh's copies): a detection hits when its centre is within {TOLERANCE}·√area of a "
        "counterpart, each counterpart once (`evaluation.precision_at_k`). **Mesh level**: of the k meshes whose best "
        "candidates score best, the share that are copies of the query's mesh, wherever on them (closer to the "
        "method's relevance: \"retrieved models that contain partial regions that match the query region\"). The "
        "method's Table 5.2 (SHREC 2007, precision at 15/30 on ant heads): ours 93.3 %/63.3 %, best baseline PS "
        "80.0 %/60.0 %.")
    chk = results["detect_check"]
    rows_note = ("Candidate rows are computed once per mesh and descriptor setting with detect's per-mesh step and "
                 "ranked with detect's `refined_ranking` (the rows depend on the query only through its fraction "
                 "and, for sgw_region, `n_bands`; " + (f"refinement: {cfg.get('refine')} descent steps over the 2-ring "
                 "of each of the first 2k candidates, as detect's default" if cfg.get("refine")
                 else "no refinement: the sampled candidates") + "; " + (
                     f"localization: each within {cfg['localize']:g}·√area to the vertex whose heat kernel signature "
                     "is nearest the query point's, as detect's default" if cfg.get("localize")
                     else "no localization") + "). Check against `detect()` itself (query "
                 f"{chk['query']}, collection = the {chk['collection_size']} {chk['base']} copies, top 10, "
                 f"jobs={results['jobs']}): " + ", ".join(
                     f"{n}: {c['status']}" + (f" ({c['seconds']:.1f} s)" if "seconds" in c else "")
                     for n, c in chk["descriptors"].items() if n in names)
                 + ". Row cost, seconds of work per 1,000 vertices of the searched mesh (all its candidates; the "
                 "first computation of a mesh includes its eigenbasis and per-mesh signal): "
                 + ", ".join(f"{n} {x:.2f}" for n, x in results["row_seconds_per_1k_vertices"].items()) + ".")
    header = ["descriptor"] + [f"{b} ({t52['counts'][b]} q, k={t52['k'][b]})" for b in bases] + [
        "mean (all queries)", "mesh level (mean)"]
    table = []
    for n in names:
        if n in summ:
            table.append([bold(n)] + [pct(summ[n][b]) for b in bases] + [pct(summ[n]["all"]), pct(summ[n]["mesh_precision"])])
        else:
            table.append(missing(n, len(header) - 1))
    d = diff_row(summ, bases + ["all", "mesh_precision"])
    if d:
        table.append(d)
    kinds = list(dict.fromkeys(k for n in summ for k in summ[n]["kinds"]))
    ktable = [[bold(n)] + [pct(summ[n]["kinds"].get(k)) for k in kinds] if n in summ else missing(n, len(kinds))
              for n in names]
    d = diff_row({n: summ[n]["kinds"] for n in summ}, kinds)
    if d:
        ktable.append(d)
    btable = [[bold(n)] + [f"{pct(summ[n]['best_hit'].get(k))} ({100 * summ[n]['median_distance'][k]:.1f} %)"
                           if k in summ[n]["median_distance"] else DASH for k in kinds] for n in names if n in summ]
    d = diff_row({n: summ[n]["best_hit"] for n in summ}, kinds)
    if d:
        btable.append(d)
    pq = t52["per_query"]
    qnames = [n for n in names if n in summ]
    qheader = ["query", "k", "n_bands", "region vertices"] + qnames
    qtable = [[e["query"], e["k"], e["n_bands"], e["region_vertices"]]
              + [pct(e["descriptors"][n]["precision"]) for n in qnames] for e in pq]
    parts += [setup, rows_note, md_table(header, table),
              "By transformation — the share of the (query, copy) pairs of that type whose copy is hit among the "
              "query's first k detections (pose: the camel poses of each camel query); the mean over all pairs is "
              "the precision:", md_table(["descriptor"] + kinds, ktable),
              "The same pairs, ranking left out: how often the copy's own best candidate (its first detection, "
              f"whatever its rank among all meshes) is within {TOLERANCE}·√area of the counterpart, and in "
              "parentheses the median distance in % of √area (at 20 % sampling the nearest candidate can be up to "
              "about 4.5 % away):", md_table(["descriptor"] + kinds, btable),
              "<details><summary>Per query</summary>\n\n" + md_table(qheader, qtable) + "\n\n</details>"]

    # --- isometry
    iso, im = results["isometry"], results["isometry_meta"]
    iso_text = ("### Isometry (camel-gallop)\n\n"
                f"Queries on pose 01 ({len(im['queries'])}: {', '.join(im['queries'])}), collection = the poses "
                f"{', '.join(f'{J:02d}' for J in im['poses'])}; for each other pose J, is the best detection on J "
                f"within {TOLERANCE}·√area of the counterpart? The stored maps have isolated wrong entries (a round "
                "trip 1 → 3 → 1 moves 17 % of the vertices by more than 5 % of √area, scattered over the whole body; "
                "pose 01 has maps to 03, 05 and 07 only), so a hop takes the medoid of the images of the vertex's "
                "two-ring and the counterpart is the medoid over every path of at most three hops; the "
                f"{im['unreliable']} of {im['pairs']} pairs where no majority of the paths lands within "
                f"{TOLERANCE}·√area of that medoid are left out of the first two columns ({im['single']} pairs have a "
                "single path, so nothing to check them against). The second table: sgw_region per query and pose "
                "(✓ the best detection on the pose hits, (✓) the second best does, ✗ neither; ? ambiguous ground truth).")
    header = ["descriptor", "best on pose J is the counterpart", "one of the two best on J", "all pairs (top 1)"]
    table = []
    for n in names:
        if n in iso:
            o = iso[n]
            table.append([bold(n), f"{pct(o['top1'])} ({sum(p['top1'] for p in o['pairs'] if p['reliable'])}/"
                                   f"{o['n_reliable']})", pct(o["top2"]), pct(o["top1_all"])])
        else:
            table.append(missing(n, 3))
    d = diff_row(iso, ["top1", "top2", "top1_all"])
    if d:
        table.append(d)
    per = {}
    if "sgw_region" in iso:
        for p in iso["sgw_region"]["pairs"]:
            per.setdefault(p["query"], []).append(("✓" if p["top1"] else ("(✓)" if p["top2"] else "✗"))
                                                  + ("" if p["reliable"] else "?"))
    pheader = ["query (sgw_region)"] + [f"{J:02d}" for J in im["poses"] if J != 1]
    parts += [iso_text, md_table(header, table), md_table(pheader, [[q] + x for q, x in per.items()])]

    # --- noise
    curve, levels = results["noise"], cfg["noise_levels"]
    noise_text = ("### Robustness to noise\n\n"
                  f"Per level, a collection of {cfg['noise_copies']} noisy copies (their own seeds) of each base mesh; "
                  f"the queries of Table 5.2 (not the camel's); precision at {cfg['noise_copies']}. Noise along the "
                  "normals, U(−1, 1) × level × mean edge length (level 0: the mesh itself).\n\n"
                  f"![precision against noise]({FIG_REL}/features-noise.png)")
    header = ["descriptor"] + [f"{lv:g} ℓ" for lv in levels] + ["mean"]
    table = []
    for n in names:
        if n in curve:
            table.append([bold(n)] + [pct(curve[n][f"{lv:g}"]) for lv in levels]
                         + [pct(mean(list(curve[n].values())))])
        else:
            why = failed.get(n, f"not run in the curve (rows of about {results['row_seconds_per_1k_vertices'].get(n, 0):.0f} s per 1,000 vertices)")
            table.append([n, failed_text(why)] + [""] * len(levels))
    vals = {n: {**{f"{lv:g}": curve[n][f"{lv:g}"] for lv in levels}, "mean": mean(list(curve[n].values()))} for n in curve}
    d = diff_row(vals, [f"{lv:g}" for lv in levels] + ["mean"])
    if d:
        table.append(d)
    parts += [noise_text, md_table(header, table)]

    # --- targets
    verdicts = []
    if t51:
        verdicts += timing_verdicts(t51, " in the full run")
    if alone:
        verdicts += timing_verdicts(alone, " alone")
        if alone.get("query_reuse"):
            verdicts += reuse_verdicts(alone["query_reuse"])
    if "sgw_region" in summ:
        others = {n: summ[n]["all"] for n in BASELINES if n in summ}
        beaten = [n for n, x in others.items() if summ["sgw_region"]["all"] > x]
        verdicts.append("sgw_region above every baseline on average (Table 5.2, mean precision "
                        f"{pct(summ['sgw_region']['all'])} vs " + ", ".join(f"{n} {pct(x)}" for n, x in others.items())
                        + "): " + ("**met**" if others and len(beaten) == len(others)
                                   else f"**missed** (above {len(beaten)} of {len(others)})"))
        for kind in TARGET_KINDS:
            if kind in summ["sgw_region"]["kinds"]:
                x = summ["sgw_region"]["kinds"][kind]
                verdicts.append(f"sgw_region ≥ 90 % on the {kind} copies (hit among the first k): {pct(x)} — "
                                + ("**met**" if x >= PRECISION_TARGET else "**missed**")
                                + f" (the copy's own best candidate at the counterpart: "
                                  f"{pct(summ['sgw_region']['best_hit'].get(kind))})")
    if "sgw_region" in iso:
        x = iso["sgw_region"]["top1"]
        verdicts.append(f"isometry (camel, the best detection on each pose within 5 % of √area of the counterpart): "
                        f"{pct(x)} of {iso['sgw_region']['n_reliable']} (query, pose) pairs — "
                        + ("**met**" if x >= PRECISION_TARGET else "**missed**") + " (target ≥ 90 %)")
    if "sgw_region" in curve:
        m = {n: mean(list(c.values())) for n, c in curve.items()}
        best = max((n for n in m if n in BASELINES), key=lambda n: m[n], default=None)
        if best:
            verdicts.append(f"noise curve: sgw_region {pct(m['sgw_region'])} on average over the levels, the best "
                            f"baseline {best} {pct(m[best])}")
    parts += ["### Targets", "\n".join("* " + x for x in verdicts)]
    if results.get("notes"):
        parts += ["### Reading the results", results["notes"]]
    return "\n\n".join(parts) + "\n"


# --------------------------------------------------------------------------------------------
# main
# --------------------------------------------------------------------------------------------


def versions() -> dict:
    from importlib.metadata import version

    out = {}
    for p in ("numpy", "scipy", "trimesh", "fast-simplification", "potpourri3d", "embreex"):
        try:
            out[p] = version(p)
        except Exception:
            out[p] = "?"
    return out


def commit() -> str:
    """The short commit, with ``+ uncommitted changes`` when a tracked file of the library, its plugins or
    the benchmarks differs from it (the figures then come from a working tree, not from that commit)."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT,
                              check=False).stdout.strip() or "?"
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "specframe", "plugins",
                                "benchmarks"], capture_output=True, text=True, cwd=ROOT, check=False).stdout.strip()
    except OSError:
        return "?"
    return f"{head} + uncommitted changes" if dirty else head


def write_results(results: dict, path: Path = RESULTS) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(results, indent=1, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)),
                    encoding="utf-8")
    log(f"wrote {path}")


#: The two sgw_region settings whose inputs :func:`wavelet_check` compares on the copies.
WAVELET_SETTINGS = {"method": {"signal": "mean_curvature", "spectrum": "full", "lengths": "box"}, "default": {}}


def wavelet_check(base: str, work: Path, seed: int) -> dict:
    """How the copies change sgw_region's inputs on ``base``, for the method's setting (mean curvature, the
    whole spectrum) and the default (:data:`WAVELET_SETTINGS`): the correlation with the original, at the
    copy's vertex nearest to each original vertex, of the signal (mean over its channels) and of |W_f| per
    scale (coarsest first, mean over channels), and the ratio of the finest scale's median |W_f|."""
    from scipy.spatial import cKDTree

    from specframe import Shape
    from specframe.plugin.hooks import load_mesh
    from specframe_features.field import BiharmonicField
    from specframe_features.sgw_region import SGWRegion
    from specframe_features.wavelets import signal_values, wavelet_magnitudes

    def inputs(mesh, d):
        shape = BiharmonicField.of(Shape(mesh)).shape
        params = d.signal_parameters()
        w = wavelet_magnitudes(shape, d.signal, params, d.n_scales, d.lower, d.upper, d.laplacian,
                               d.spectrum, d.n_eigenvectors)
        return signal_values(shape, d.signal, params), w.reshape(-1, d.n_scales, w.shape[1])  # (n, c), (c, J, n)

    def corr(a, b):
        return float(np.corrcoef(a, b)[0, 1])

    original = load_mesh(MESHES / FILES[base])
    out = {}
    for setting, params in WAVELET_SETTINGS.items():
        d = SGWRegion(**params)
        h0, w0 = inputs(original, d)
        kinds = {}
        for kind in ("decimate", "remesh", "noise", "holes"):
            copy = load_mesh(work / f"{base}-{kind}-s{seed}.ply")
            h, w = inputs(copy, d)
            near = cKDTree(copy.vertices).query(original.vertices)[1]
            kinds[kind] = {
                "signal_correlation": float(np.mean([corr(h0[:, c], h[near, c]) for c in range(h0.shape[1])])),
                "wf_correlation": [float(np.mean([corr(w0[c, j], w[c, j][near]) for c in range(w0.shape[0])]))
                                   for j in range(d.n_scales)],
                "wf_median_ratio": [float(np.mean(np.median(w[:, j], axis=1) / np.median(w0[:, j], axis=1)))
                                    for j in range(d.n_scales)]}
        out[setting] = {"params": {"signal": d.signal, "spectrum": d.spectrum}, "kinds": kinds}
    return {"base": base, "seed": seed, "settings": out}


def reading(results: dict) -> str:
    """What the tables say, with their numbers (the mechanisms are stated, not measured, where marked)."""
    summ = results["table_5_2"]["summary"]
    iso = results["isometry"]
    if "sgw_region" not in summ:
        return ""
    s = summ["sgw_region"]
    out = []
    order = sorted(s["kinds"], key=lambda k: -s["kinds"][k])
    broken = {n: [k for k in summ[n]["kinds"] if summ[n]["kinds"][k] < 0.25] for n in summ}
    out.append("* Which transformations break which descriptor (first-k hit rates in the table above): sgw_region "
               + ", ".join(f"{k} {pct(s['kinds'][k])}" for k in order) + "; below 25 %: "
               + "; ".join(f"{n} {', '.join(b) if b else 'none'}" for n, b in broken.items()) + ". Rigid motion and "
               "scaling leave every descriptor's rows unchanged (the field and every row live on the unit-box "
               "shape), so their misses are ranking or sampling effects, not the descriptors'.")
    wc = results.get("wavelet_check")
    if wc and "settings" in wc:
        def inputs_text(k):
            return "; ".join(f"{kind}: {x['signal_correlation']:.2f}, {x['wf_correlation'][0]:.2f} → "
                             f"{x['wf_correlation'][-1]:.2f}, {x['wf_median_ratio'][-1]:.1f}×" for kind, x in k.items())

        method, default = wc["settings"]["method"], wc["settings"]["default"]
        out.append("* sgw_region's inputs on the copies (" + wc["base"] + ", the copy's vertex nearest to each original "
                   "vertex): correlation with the original of the signal and of |W_f| at the coarsest → finest scale, "
                   "and the finest scale's median |W_f| against the original's. The method's setting (mean curvature, "
                   "wavelets over the whole spectrum, scales t = 2/λmax … 40/λmax) — " + inputs_text(method["kinds"])
                   + ". λmax of the cotangent Laplacian grows as 1/h² with the edge length h, so on a decimated copy "
                   "every band sits at other frequencies of the surface; a remeshed copy keeps the vertex count but not "
                   "the triangulation the discrete mean curvature is computed on; noise replaces the fine scales. The "
                   "default (HKS at 8 times, wavelets band-limited to the 300 eigenpairs, t = 2/λ_300 … 40/λ_300) — "
                   + inputs_text(default["kinds"]) + ": the same surface gives the same bands at any resolution.")
    if "pose" in s["kinds"] and "sgw_region" in iso:
        miss = [p["distance"] for p in iso["sgw_region"]["pairs"]
                if p["reliable"] and not p["top1"] and np.isfinite(p.get("distance", np.nan))]
        where = ""
        if miss:
            where = (f"; of its {len(miss)} misses, {pct(np.mean(np.array(miss) < 2 * TOLERANCE))} are within "
                     f"{2 * TOLERANCE:g}·√area of the counterpart (near misses) and {pct(np.mean(np.array(miss) > 0.3))} "
                     "beyond 0.3·√area (another part of the body)")
        out.append(f"* Poses: sgw_region is the best descriptor on the camel (pose copies {pct(s['kinds']['pose'])}, "
                   f"isometry {pct(iso['sgw_region']['top1'])}, one of the two best on the pose "
                   f"{pct(iso['sgw_region']['top2'])}) but far from 90 %{where}.")
    cfg = results.get("config", {})
    moved = (f"detect's refinement ({cfg.get('refine')} steps) and localization ({cfg.get('localize'):g}·√area) move "
             "the detections off the candidates" if cfg.get("refine") and cfg.get("localize") else
             "this run kept the candidates as sampled or only refined them")
    out.append("* Sampling: a query at a random vertex is not a candidate of its own mesh; at 20 % sampling the "
               "nearest candidate can be 4.5 % of √area away (bunny-small) and the next ones just past the 5 % "
               f"tolerance, so without a move a near miss there is a miss; {moved}.")
    baselines = [n for n in summ if not n.startswith("sgw_region")]
    lead = max(baselines, key=lambda n: summ[n]["mesh_precision"], default=None)
    out.append("* Precision at k counts two detections on one copy (a symmetric part, or a neighbouring candidate whose "
               "region overlaps the first by less than 50 %) as one hit and one miss; the mesh-level column ignores "
               "positions" + (f" (the best baseline there: {lead}, {pct(summ[lead]['mesh_precision'])})" if lead else "")
               + ".")
    ps = results["row_seconds_per_1k_vertices"].get("patch_spectrum")
    if ps:
        out.append(f"* patch_spectrum costs {ps:.0f} s of work per 1,000 vertices (a Lanczos solve per candidate region; "
                   "a radius of 0.2 of the largest biharmonic distance covers about a fifth of the mesh, ~1,000 "
                   "vertices per region on the camel, ~23 ms each), so it is left out of the noise curve.")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="cow, 2 camel poses, 2 queries, no patch_spectrum (a smoke run)")
    ap.add_argument("--jobs", type=int, default=2, help="processes computing the candidate rows (default 2)")
    ap.add_argument("--markdown", metavar="PATH", help=f"write the section {SECTION!r} into PATH")
    ap.add_argument("--work", default=str(Path(os.environ.get("TMPDIR", "/tmp")) / "specframe-features-bench"),
                    help="folder for the transformed copies and the cache (outside the repository)")
    ap.add_argument("--fresh", action="store_true", help="empty the work folder's cache first")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--refine", type=int, default=None, metavar="STEPS",
                    help="detect's refinement steps (default detect's own; 0: the candidates as sampled)")
    ap.add_argument("--localize", type=float, default=None, metavar="R",
                    help="detect's localization radius in units of √area (default detect's own; 0: off)")
    ap.add_argument("--skip-timing", action="store_true", help="leave Table 5.1 out")
    ap.add_argument("--timing-only", action="store_true",
                    help=f"run Table 5.1 alone and add it to {RESULTS.name} (as a second Table 5.1)")
    ap.add_argument("--render", action="store_true", help=f"only rebuild the section from {RESULTS.name}")
    ap.add_argument("--wavelet-check", action="store_true",
                    help=f"only redo the check of sgw_region's inputs on the copies and add it to {RESULTS.name}")
    ap.add_argument("--descriptors", nargs="+", choices=DESCRIPTORS,
                    help="descriptors to compare (default: all but the optional sgw_region variants; --quick: also without "
                         "patch_spectrum)")
    ap.add_argument("--noise-descriptors", nargs="+", choices=DESCRIPTORS,
                    help="descriptors of the noise curve (default: those run but patch_spectrum, whose rows cost "
                         "about 10 s per 1,000 vertices)")
    ap.add_argument("--timing-child", metavar="PATH", help=argparse.SUPPRESS)
    ap.add_argument("--query-child", metavar="JSON", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.timing_child:
        timing_child(args.timing_child)
        return 0
    if args.query_child:
        query_child(args.query_child)
        return 0
    cfg = QUICK if args.quick else FULL
    command = "python benchmarks/features.py" + "".join(
        f" {shlex.quote(a)}" for a in (argv if argv is not None else sys.argv[1:]))
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)

    def publish(results):
        results["notes"] = reading(results)
        text = render(results)
        (work / "features-section.md").write_text(text, encoding="utf-8")
        publish_section(args.markdown, SECTION, text, log=log)

    if args.render:
        publish(json.loads(RESULTS.read_text(encoding="utf-8")))
        return 0
    if args.wavelet_check:
        os.environ["SPECFRAME_CACHE"] = str(work / "cache")
        results = json.loads(RESULTS.read_text(encoding="utf-8"))
        results["wavelet_check"] = wavelet_check(results["config"]["bases"][0], work, results["seed"])
        write_results(results)
        publish(results)
        return 0
    started = datetime.now(timezone.utc)
    t0 = time.perf_counter()
    load_start = load_text()
    if args.timing_only:
        t51 = table_51(cfg["timing"], work, cfg["cached_repeats"], t0)
        t51["query_reuse"] = query_reuse(work, t0)
        t51.update(command=command, date=started.isoformat(timespec="seconds"), commit=commit(),
                   load_average={"start": load_start, "end": load_text()})
        results = json.loads(RESULTS.read_text(encoding="utf-8")) if RESULTS.exists() else None
        if results is None:
            log("no earlier results to add Table 5.1 to; run the whole benchmark first")
            return 1
        results["table_5_1_alone"] = t51
        write_results(results)
        publish(results)
        return 0

    cache = work / "cache"
    if args.fresh:
        shutil.rmtree(cache, ignore_errors=True)
    os.environ["SPECFRAME_CACHE"] = str(cache)
    descriptors = list(args.descriptors or [n for n in DESCRIPTORS if n not in OPTIONAL
                                            and not (args.quick and n == "patch_spectrum")])
    noise_descriptors = [n for n in (args.noise_descriptors or [n for n in descriptors if n != "patch_spectrum"])
                         if n in descriptors]
    log(f"work folder {work}; cache {cache}; load average {load_start}")

    from features_collection import CamelMaps, Copy, build_copies, noise_copies
    from specframe import Shape
    from specframe.plugin.hooks import load_mesh

    # --- 1. Table 5.1
    t51 = None
    if not args.skip_timing:
        log("\n== 1. Table 5.1 ==")
        t51 = table_51(cfg["timing"], work, cfg["cached_repeats"], t0)
        show("Table 5.1 (seconds; one fresh process per run; from scratch = empty cache)", *timing_table(t51))
    t_timing = time.perf_counter() - t0

    # --- the queries and the collections
    log("\n== queries and collections ==")
    queries: list[Query] = []
    copies: dict[str, list] = {}
    noisy: dict[str, dict] = {}
    meshes: dict = {}
    base_vertices = {}
    for base in cfg["bases"]:
        path = str(MESHES / FILES[base])
        shape = Shape(load_mesh(path))
        base_vertices[base] = shape.n_vertices
        points = choose_points(shape, cfg["end_points"], cfg["random"], args.seed, base)
        queries += make_queries(base, shape, points)
        copies[base] = build_copies(base, path, [v for _, v in points], work, args.seed)
        noisy[base] = noise_copies(base, path, cfg["noise_levels"], cfg["noise_copies"], work, args.seed)
        for c in copies[base] + [c for cs in noisy[base].values() for c in cs]:
            meshes[c.path] = c.mesh
        log(f"{elapsed(t0)} {base} ({shape.n_vertices:,} vertices): queries {[lbl for lbl, _ in points]}; copies "
            + "; ".join(f"{c.kind} ({c.note})" for c in copies[base]))
    camel = CamelMaps(MESHES / "camel-gallop")
    shape1 = Shape(camel.meshes[1])
    points = choose_points(shape1, cfg["camel_end_points"], cfg["camel_random"], args.seed, "camel")
    camel_queries = make_queries("camel", shape1, points)
    poses = {1: camel.paths[1], **{J: camel.paths[J] for J in cfg["camel_poses"]}}
    for J, p in poses.items():
        meshes[p] = camel.meshes[J]
    copies["camel"] = [Copy(camel.paths[J], "camel", f"pose {J:02d}", camel.meshes[J], np.empty(0, dtype=np.int64))
                       for J in cfg["camel_poses"]]
    camel_truth, agreement, single = {}, {}, 0
    for q in camel_queries:
        for J in cfg["camel_poses"]:
            v, agree, n_paths = camel.target(q.point, J, tolerance=TOLERANCE)
            camel_truth[(q.point, f"pose {J:02d}")] = v
            agreement[(q.point, J)] = agree
            single += n_paths == 1
    unreliable = sum(1 for a in agreement.values() if a <= 0.5)
    log(f"{elapsed(t0)} camel: queries {[lbl for lbl, _ in points]} on pose 01; poses {sorted(poses)}; ground truth: "
        f"{len(agreement) - unreliable}/{len(agreement)} (query, pose) pairs with a majority of the paths within "
        f"{TOLERANCE}·√area of the medoid ({single} pairs have one path only)")
    all_queries = queries + camel_queries
    table_collection = [c.path for cs in copies.values() for c in cs]
    log(f"{len(all_queries)} queries; Table 5.2 collection: {len(table_collection)} meshes; "
        f"{len(meshes)} meshes in all; n_bands of the queries: {sorted({q.q.n_bands for q in all_queries})}")

    # --- candidate rows, computed for the meshes each descriptor setting is searched on
    log("\n== candidate rows ==")
    from specframe_features.refine import DEFAULT_STEPS

    from specframe_features.localize import DEFAULT_RADIUS

    refine = DEFAULT_STEPS if args.refine is None else args.refine
    localize = DEFAULT_RADIUS if args.localize is None else args.localize
    rows = Rows(args.jobs, t0, refine, localize)
    rows.add_meshes(meshes)
    for name in DESCRIPTORS:
        if name not in descriptors:
            rows.failed[name] = "not run (--descriptors)"
    needs = {id(q): list(dict.fromkeys(table_collection + list(poses.values()))) for q in camel_queries}
    for q in queries:
        needs[id(q)] = list(table_collection)
    noise_paths = [c.path for b in noisy for cs in noisy[b].values() for c in cs]
    t = time.perf_counter()
    for name in descriptors:
        work_list: dict = {}
        try:
            for q in all_queries:
                d = descriptor_for(name, q.q)
                entry = work_list.setdefault(descriptor_key(d), [d, []])
                entry[1] += needs[id(q)] + (noise_paths if name in noise_descriptors and q.base != "camel" else [])
        except Exception as exc:
            rows.failed[name] = f"{type(exc).__name__}: {exc}".splitlines()[0][:200]
            log(f"{name}: failed ({rows.failed[name]})")
            continue
        rows.compute([(name, d, list(dict.fromkeys(paths))) for d, paths in work_list.values()])
    t_rows = time.perf_counter() - t

    # --- the check against detect() itself, on the smallest base mesh's copies
    log("\n== detect() check ==")
    small = min(cfg["bases"], key=lambda b: base_vertices[b])
    check_query = next(q for q in queries if q.base == small)
    check_collection = [c.path for c in copies[small]]
    check = {"query": check_query.name, "base": small, "collection_size": len(check_collection),
             "descriptors": check_against_detect(rows, check_query, check_collection, args.jobs)}

    # --- 2-4
    log("\n== 2. Table 5.2 ==")
    t52 = table_52(rows, all_queries, copies, meshes, camel_truth)
    log("\n== 3. Isometry ==")
    iso = isometry(rows, camel_queries, poses, meshes, camel_truth, agreement)
    log("\n== 4. Noise ==")
    curve = noise_curve(rows, queries, cfg["noise_levels"], noisy, meshes, t0,
                        [n for n in noise_descriptors if n not in rows.failed])
    # a smoke run leaves the committed figure and numbers alone
    plot_noise(curve, cfg["noise_levels"], work if args.quick else FIG)
    wcheck = wavelet_check(cfg["bases"][0], work, args.seed)

    results = {
        "command": command, "date": started.isoformat(timespec="seconds"), "cpu": cpu_model(),
        "cores": os.cpu_count(), "python": platform.python_version(), "versions": versions(), "commit": commit(),
        "quick": args.quick, "seed": args.seed, "jobs": args.jobs,
        "load_average": {"start": load_start, "end": load_text()}, "minutes": (time.perf_counter() - t0) / 60,
        "seconds": {"timing": t_timing, "rows": t_rows},
        "config": {**{k: list(v) if isinstance(v, tuple) else v for k, v in cfg.items()}, "refine": refine, "localize": localize},
        "base_vertices": base_vertices, "collection_size": len(table_collection),
        "table_5_1": t51, "table_5_2": t52, "isometry": iso, "noise": curve, "detect_check": check,
        "wavelet_check": wcheck,
        "isometry_meta": {"queries": [q.label for q in camel_queries], "poses": sorted(poses), "unreliable": unreliable,
                          "pairs": len(agreement), "single": single},
        "row_seconds_per_1k_vertices": {n: rows.seconds_per_kvertex(n) for n in DESCRIPTORS if n not in rows.failed},
        "failed": rows.failed,
        "camel_ground_truth": {f"{p} pose {J:02d}": {"vertex": camel_truth[(p, f'pose {J:02d}')], "agreement": a}
                               for (p, J), a in agreement.items()},
    }
    write_results(results, work / RESULTS.name if args.quick else RESULTS)
    publish(results)
    log(f"done in {results['minutes']:.1f} min")
    return 0


if __name__ == "__main__":
    sys.exit(main())
