"""Benchmark: shape correspondence (sections 6.1-6.2) — geodesic-error curves, flips, seconds.

    python benchmarks/matching.py [--quick] [--markdown docs/benchmarks.md] [--camel-others 6]
                                  [--meshes cow bunny-small] [--report-only] [--seed 0] [--jobs 1]

Pairs (every one seeded):

1. **camel-gallop** poses with their ground-truth maps (``maps/I_to_J``: line v is the vertex of pose J
   matching vertex v of pose I). The three maps that keep the camel's orientation (3_to_1, 5_to_1,
   7_to_1) and ``--camel-others`` of the others drawn with the seed. The orientation of every truth map
   (``specframe_matching.evaluation.orientation``) and the fraction of its edges whose end points land
   more than 0.05·√area apart (a torn, left/right-swapping map) are measured for all 30 maps.
2. **Copies of shared meshes** (``--meshes``): per mesh a *deformed* copy (a smooth bend of 45° about
   the mesh's third principal axis: the first principal coordinate is wrapped onto a circular arc of
   radius L/θ, L the mesh's extent along that axis — near-isometric, the edge-length changes are
   reported), a *remeshed* copy (``fast_simplification.simplify`` to 25 % of the faces, then one
   ``trimesh`` loop subdivision) and a *decimated* copy (``fast_simplification.simplify``,
   ``target_reduction=0.5``). Every copy is then moved rigidly (a seeded rotation and translation) and
   its vertices are renumbered by a seeded permutation. Truth: the deformed copy keeps every vertex
   (the permutation is the map); for the other two, the vertex of the copy nearest to the original
   vertex position (before the rigid motion).

Pipelines, all through ``specframe_matching.match.run_match`` on the same ``Shape`` objects:
``hkt`` (sparse: only its pairs are evaluated), ``hierarchical`` (initial=hkt), ``zoomout``,
``zoomout`` with ``w_orient=1``, ``zoomout`` with ``guide="hkt"``, the same zoomed out to 200
eigenfunctions by steps of 5 (the default of ``specframe match``), ``zoomout`` with
``initial="hierarchical"``, and — an oracle reference, not a pipeline users have — ``hierarchical`` with
10 ground-truth landmarks (farthest-point samples of A, paired through the truth map); last, plain ``zoomout``
on pyFM's engine (``engine="pyfm"``), the peer the specframe engine is compared with on every pair. Before the
pipelines of a pair the eigenbases of both shapes are built once (their seconds are reported apart),
so the per-pipeline seconds are with eigenbases in memory.

Errors: ``specframe_matching.evaluation.map_quality(..., sample=1000)`` (geodesic distance on B by the
heat method between the image and the true image, over √area(B); Kim et al. 2011); the curve is the
fraction of vertices with error ≤ r for r in [0, 0.25]. A map with orientation < 0.5 is a flip.

Timing target: a 15k-vertex pair (horse.ply decimated to 15,000 vertices by ``fast_simplification``,
against its bent, moved and renumbered copy) matched by the best pipeline in a fresh process, once
with an empty ``SPECFRAME_CACHE`` (cold) and once more with new ``Shape`` objects on that cache.

Prints plain tables and the Markdown section "## Matching"; ``--markdown PATH`` writes it into PATH; the
numbers go to ``docs/figures/matching-results.json`` and the curves to ``docs/figures/matching-curves.png``.
``--no-peer``: without the pyFM-engine row. ``--jobs N``: N pairs at once, each in its own process (the seconds per pipeline then share the cores).
``--quick``: one continuous camel pair and the decimated bunny-small (a smoke run; its JSON and PNG go to
the temporary folder); ``--report-only``
rebuilds the tables and figure from the JSON file; ``--resume`` (with the interrupted run's arguments) keeps the
pairs that run saved (the JSON is written after every pair) and runs only the others.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shlex
import subprocess
import sys
import tempfile
import time
import warnings
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import MESHES, ROOT, cpu_model, md_table, plain_table, publish_section  # noqa: E402

SECTION = "## Matching"
FIG = ROOT / "docs" / "figures"
RESULTS = FIG / "matching-results.json"
CURVES_PNG = FIG / "matching-curves.png"
CAMEL = MESHES / "camel-gallop"
CONTINUOUS = ("3_to_1", "5_to_1", "7_to_1")
SAMPLE = 1000
N_LANDMARKS = 10
BEND_DEGREES = 45.0
TIMING_N = 15000
FLIP_BELOW = 0.5
DASH = "—"
#: (label, matcher, params, oracle landmarks?)
PIPELINES = (
    ("hkt", "hkt", {}, False),
    ("hierarchical", "hierarchical", {}, False),
    ("zoomout", "zoomout", {}, False),
    ("zoomout w_orient=1", "zoomout", {"w_orient": 1.0}, False),
    ("zoomout guide=hkt", "zoomout", {"guide": "hkt"}, False),
    ("zoomout guide=hkt to 200", "zoomout", {"guide": "hkt", "n_eigenvectors": 200, "iterations": 34, "step": 5},
     False),
    ("zoomout guide=hkt to 200 unflip (default)", "zoomout",
     {"guide": "hkt", "n_eigenvectors": 200, "iterations": 34, "step": 5, "unflip": True}, False),
    ("zoomout initial=hierarchical", "zoomout", {"initial": "hierarchical"}, False),
    ("hierarchical + 10 true landmarks (oracle)", "hierarchical", {}, True),
    ("zoomout engine=pyfm (peer)", "zoomout", {"engine": "pyfm"}, False),
)
ORACLE = PIPELINES[-2][0]
PEER = PIPELINES[-1][0]
SPARSE = "hkt"
BASELINE = "zoomout"
TARGET_BEATS = 0.8
TARGET_SECONDS = {"cold": 20.0, "cached": 5.0}


# --- pairs ----------------------------------------------------------------------------------------

def _rigid(V, rng):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return V @ q.T + rng.normal(size=3) * np.ptp(V, axis=0).max()


def _bend(V, degrees=BEND_DEGREES):
    """A smooth bend: the first principal coordinate wrapped onto an arc of angle ``degrees``."""
    c = V.mean(axis=0)
    _, _, axes = np.linalg.svd(V - c, full_matrices=False)
    X = (V - c) @ axes.T
    u, w = X[:, 0], X[:, 1]
    theta = math.radians(degrees)
    u0 = 0.5 * (u.min() + u.max())
    R = (u.max() - u.min()) / theta
    phi = (u - u0) / R
    Y = X.copy()
    Y[:, 0] = u0 + (R - w) * np.sin(phi)
    Y[:, 1] = R - (R - w) * np.cos(phi)
    return Y @ axes + c


def _edge_change(V0, V1, F):
    E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    a = np.linalg.norm(V0[E[:, 0]] - V0[E[:, 1]], axis=1)
    b = np.linalg.norm(V1[E[:, 0]] - V1[E[:, 1]], axis=1)
    ratio = np.abs(b / a - 1.0)
    return float(np.median(ratio)), float(np.quantile(ratio, 0.95))


def _simplify(V, F, reduction):
    import fast_simplification

    out = fast_simplification.simplify(np.array(V, np.float64, order="C"), np.array(F, np.int64, order="C"),
                                       target_reduction=reduction)
    return _clean(out[0], out[1])


def _clean(V, F):
    """Drop unreferenced vertices."""
    used = np.unique(F)
    remap = np.full(len(V), -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    return np.asarray(V)[used], remap[F]


def make_copy(mesh, kind: str, seed: int):
    """``(copy Mesh, truth (n_A,), notes)`` for a shared mesh (module doc)."""
    import trimesh
    from scipy.spatial import cKDTree

    from specframe import Mesh

    rng = np.random.default_rng(seed)
    V = np.asarray(mesh.vertices, np.float64)
    F = np.asarray(mesh.faces, np.int64)
    notes = {}
    if kind == "deformed":
        W, G = _bend(V), F.copy()
        notes["edge_change_median"], notes["edge_change_p95"] = _edge_change(V, W, F)
        truth = np.arange(len(V))
    else:
        if kind == "remeshed":
            W, G = _simplify(V, F, 0.75)
            try:
                W, G = trimesh.remesh.subdivide_loop(W, G, iterations=1)
                notes["subdivision"] = "loop"
            except ValueError:  # a non-manifold edge left by the decimation: loop subdivision refuses it
                W, G = trimesh.remesh.subdivide(W, G)
                notes["subdivision"] = "midpoint (loop refused a non-manifold edge)"
            W, G = np.asarray(W), np.asarray(G, np.int64)
        elif kind == "decimated":
            W, G = _simplify(V, F, 0.5)
        else:
            raise ValueError(kind)
        truth = cKDTree(W).query(V)[1]
    perm = rng.permutation(len(W))  # new id of old vertex i is inv[i]
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(W))
    W = W[perm]
    G = inv[G]
    truth = inv[truth]
    W = _rigid(W, rng)
    return Mesh(W, G), truth, notes


def truth_map_stats(mesh_a, mesh_b, truth):
    """Orientation of a truth map and the fraction of A's edges torn (> 0.05·√area(B) apart on B)."""
    from specframe_matching.evaluation import orientation

    F = np.asarray(mesh_a.faces)
    E = np.unique(np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1), axis=0)
    VB = np.asarray(mesh_b.vertices)
    d = np.linalg.norm(VB[truth[E[:, 0]]] - VB[truth[E[:, 1]]], axis=1) / math.sqrt(mesh_b.area)
    return {"orientation": orientation(mesh_a, mesh_b, truth), "torn_edges": float((d > 0.05).mean())}


def farthest_points(V, k, seed):
    rng = np.random.default_rng(seed)
    chosen = [int(rng.integers(len(V)))]
    d = np.linalg.norm(V - V[chosen[0]], axis=1)
    for _ in range(k - 1):
        chosen.append(int(np.argmax(d)))
        d = np.minimum(d, np.linalg.norm(V - V[chosen[-1]], axis=1))
    return np.asarray(chosen)


# --- running ----------------------------------------------------------------------------------------

def run_pair(name, group, mesh_a, mesh_b, truth, seed, log=print):
    from specframe import Shape
    from specframe_matching.evaluation import map_quality
    from specframe_matching.match import run_match
    from specframe_matching.spectral import HeatKernels

    shape_a, shape_b = Shape(mesh_a), Shape(mesh_b)
    start = time.perf_counter()
    for s in (shape_a, shape_b):
        HeatKernels.of(s, 200)
        HeatKernels.of(s, 150)
    eig_s = time.perf_counter() - start
    ok = np.flatnonzero(truth >= 0)
    lm_a = ok[farthest_points(np.asarray(mesh_a.vertices)[ok], N_LANDMARKS, seed)]
    landmarks = np.stack([lm_a, truth[lm_a]], axis=1).astype(np.int64)
    out = {"pair": name, "group": group, "n_a": int(mesh_a.n_vertices), "n_b": int(mesh_b.n_vertices),
           "eigenbases_s": eig_s, "pipelines": {}}
    log(f"\n{name} [{group}]: {mesh_a.n_vertices} -> {mesh_b.n_vertices} vertices, eigenbases {eig_s:.1f} s")
    for label, method, params, oracle in PIPELINES:
        row = {}
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = run_match(shape_a, shape_b, method, dict(params), landmarks=landmarks if oracle else None)
            q = map_quality(mesh_b, r.dense, truth, sample=SAMPLE, seed=seed)
            row = {"seconds": r.seconds, "orientation": _num(r.orientation), "mean": _num(q.mean),
                   "within_0.05": _num(q.within[0.05]), "within_0.10": _num(q.within[0.1]),
                   "curve": [_num(c) for c in q.curve], "n_evaluated": q.n_evaluated,
                   "n_pairs": int(r.correspondence.n_pairs)}
            log(f"  {label:45s} {r.seconds:7.2f} s  mean {q.mean:.4f}  ≤0.05 {q.within[0.05]:.3f}  "
                f"≤0.10 {q.within[0.1]:.3f}  orient {r.orientation:.3f}  n_eval {q.n_evaluated}")
        except Exception as exc:  # a pipeline that fails is reported, the others go on
            row = {"failed": f"{type(exc).__name__}: {exc}".splitlines()[0][:300]}
            log(f"  {label:45s} failed: {row['failed']}")
        out["pipelines"][label] = row
    return out


def run_job(job, seed, log=None):
    """One pair of :func:`main`'s list (``("camel", group, name)`` or ``("copy", mesh, kind, copy seed)``):
    ``(result, log text)``."""
    from specframe import Mesh

    lines = []
    say = log or lines.append
    if job[0] == "camel":
        a, b, truth = load_camel(job[2])
        return run_pair(job[2], job[1], a, b, truth, seed, log=say), "\n".join(lines)
    _, mname, kind, copy_seed = job
    a = Mesh.load(next(MESHES.glob(mname + ".*")))
    b, truth, notes = make_copy(a, kind, copy_seed)
    out = run_pair(f"{mname} → {kind}", "copy", a, b, truth, seed, log=say)
    out["notes"] = notes
    return out, "\n".join(lines)


def job_key(job):
    """The (pair, group) a job's result is recorded under."""
    return (job[2], job[1]) if job[0] == "camel" else (f"{job[1]} → {job[2]}", "copy")


def resumed_pairs(path, command, jobs):
    """``({job index: result}, earlier runs)`` for the pairs an interrupted run with the same command already
    saved in ``path`` (nothing when the file is absent or from other arguments); the earlier runs' minutes,
    dates, loads and pair counts are kept for the report."""
    try:
        old = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return {}, []
    meta = old.get("meta", {})
    if meta.get("command") != command:
        print(f"not resumed: {path} is from another command ({meta.get('command')!r})", flush=True)
        return {}, []
    saved = {(p["pair"], p["group"]): p for p in old.get("pairs", [])}
    earlier = list(meta.get("earlier", [])) + [{"minutes": meta.get("minutes", 0.0), "date": meta.get("date"),
                                                  "load": meta.get("load"), "pairs": len(saved)}]
    return {i: saved[job_key(job)] for i, job in enumerate(jobs) if job_key(job) in saved}, earlier


def _num(x):
    x = float(x)
    return None if math.isnan(x) else x


def camel_pairs(n_others, seed):
    names = sorted(p.name for p in (CAMEL / "maps").iterdir())
    others = [n for n in names if n not in CONTINUOUS]
    rng = np.random.default_rng(seed)
    picked = [others[i] for i in sorted(rng.choice(len(others), size=min(n_others, len(others)), replace=False))]
    return names, picked


def load_camel(name):
    from specframe import Mesh

    i, j = name.split("_to_")
    a = Mesh.load(CAMEL / f"camel-gallop-{int(i):02d}.off")
    b = Mesh.load(CAMEL / f"camel-gallop-{int(j):02d}.off")
    truth = np.loadtxt(CAMEL / "maps" / name, dtype=np.int64)
    return a, b, truth


def timing_worker(method_label, cache_dir, out_path, seed):
    """In a fresh process (cache set before import): the 15k pair, cold then cached."""
    from specframe import Mesh, Shape
    from specframe_matching.evaluation import map_quality
    from specframe_matching.match import run_match

    label = next(p for p in PIPELINES if p[0] == method_label)
    horse = Mesh.load(MESHES / "horse.ply")
    V, F = _simplify(horse.vertices, horse.faces, 1.0 - TIMING_N / horse.n_vertices)
    a = Mesh(V, F)
    b, truth, _ = make_copy(a, "deformed", seed)
    res = {"n_a": int(a.n_vertices), "n_b": int(b.n_vertices), "pipeline": method_label}
    for phase in ("cold", "cached"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = run_match(Shape(a), Shape(b), label[1], dict(label[2]))
        res[phase] = r.seconds
        if phase == "cold":
            q = map_quality(b, r.dense, truth, sample=SAMPLE, seed=seed)
            res["mean"], res["orientation"] = _num(q.mean), _num(r.orientation)
        print(f"15k pair, {method_label}, {phase}: {r.seconds:.2f} s", flush=True)
    Path(out_path).write_text(json.dumps(res))


def time_large(label, seed, log=print):
    with tempfile.TemporaryDirectory(prefix="specframe-matching-bench-") as tmp:
        env = dict(os.environ, SPECFRAME_CACHE=str(Path(tmp) / "cache"))
        out = Path(tmp) / "timing.json"
        cmd = [sys.executable, __file__, "--timing-worker", label, "--timing-out", str(out), "--seed", str(seed)]
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
        log(proc.stdout.strip())
        if proc.returncode != 0 or not out.exists():
            return {"pipeline": label, "failed": (proc.stderr.strip().splitlines() or ["?"])[-1][:300]}
        return json.loads(out.read_text())


# --- reporting ----------------------------------------------------------------------------------------

def _fmt(x, digits=3):
    return DASH if x is None else f"{x:.{digits}f}"


def summarize(pairs, labels):
    """Per pipeline: means over the pairs it did not fail on, flips, seconds, failures."""
    rows = {}
    for label in labels:
        got = [p["pipelines"].get(label, {}) for p in pairs]
        good = [g for g in got if "failed" not in g and g.get("mean") is not None]
        failed = [g["failed"] for g in got if "failed" in g]
        orient = [g["orientation"] for g in good if g.get("orientation") is not None]
        rows[label] = {
            "n": len(good), "failed": failed,
            "mean": float(np.mean([g["mean"] for g in good])) if good else None,
            "w05": float(np.mean([g["within_0.05"] for g in good])) if good else None,
            "w10": float(np.mean([g["within_0.10"] for g in good])) if good else None,
            "flips": (sum(o < FLIP_BELOW for o in orient), len(orient)),
            "seconds": float(np.mean([g["seconds"] for g in good])) if good else None,
            "curve": np.mean([g["curve"] for g in good], axis=0).tolist() if good else None,
        }
        beats = []
        for p in pairs:
            mine, base = p["pipelines"].get(label, {}), p["pipelines"].get(BASELINE, {})
            if mine.get("mean") is not None and base.get("mean") is not None and "failed" not in mine:
                beats.append(-1 if abs(mine["mean"] - base["mean"]) <= 1e-9 else int(mine["mean"] < base["mean"]))
        rows[label]["beats"] = (sum(b == 1 for b in beats), len(beats))
        rows[label]["ties"] = sum(b == -1 for b in beats)
        rows[label]["losses"] = sum(b == 0 for b in beats)
    return rows


def summary_table(rows, labels):
    header = ["pipeline", "pairs", "mean geodesic error", "≤ 0.05", "≤ 0.10", "flips (orientation < 0.5)",
              "beats zoomout (pairs; ties: the same error)", "s / pair"]
    table = []
    for label in labels:
        r = rows[label]
        if r["n"] == 0:
            msg = "failed: " + (r["failed"][0] if r["failed"] else "no result")
            table.append([label, 0, msg, DASH, DASH, DASH, DASH, DASH])
            continue
        fl = f"{r['flips'][0]}/{r['flips'][1]}" if r["flips"][1] else "n/a (sparse)"
        beats = DASH if label == BASELINE else f"{r['beats'][0]}/{r['beats'][1]}" + (f" ({r['ties']} ties)" if r["ties"] else "")
        if label == SPARSE and label != BASELINE:
            beats += " (own pairs only)"
        n = f"{r['n']}" + (f" ({len(r['failed'])} failed)" if r["failed"] else "")
        table.append([label, n, _fmt(r["mean"], 4), _fmt(r["w05"]), _fmt(r["w10"]), fl, beats, _fmt(r["seconds"], 2)])
    return header, table


def per_pair_table(pairs, labels):
    header = ["pair", "n_A → n_B"] + labels
    table = []
    for p in pairs:
        cells = []
        for label in labels:
            g = p["pipelines"].get(label, {})
            if "failed" in g:
                cells.append("failed")
            elif g.get("mean") is None:
                cells.append(DASH)
            else:
                o = g.get("orientation")
                cells.append(f"{g['mean']:.3f}" + (" (flip)" if o is not None and o < FLIP_BELOW else ""))
        table.append([p["pair"], f"{p['n_a']:,} → {p['n_b']:,}"] + cells)
    return header, table


def best_pipeline(rows):
    cands = [(r["mean"], r["flips"][0] / max(r["flips"][1], 1), r["seconds"], label) for label, r in rows.items()
             if label not in (ORACLE, SPARSE, PEER) and r["mean"] is not None]
    return min(cands)[-1] if cands else None


def draw(groups, labels, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from specframe_matching.evaluation import CURVE

    fig, axes = plt.subplots(1, len(groups), figsize=(5.2 * len(groups), 4.2), squeeze=False)
    for ax, (title, pairs) in zip(axes[0], groups):
        rows = summarize(pairs, labels)
        for label in labels:
            c = rows[label]["curve"]
            if c is None:
                continue
            style = "--" if label in (ORACLE, SPARSE) else "-"
            ax.plot(CURVE, c, style, label=f"{label} ({rows[label]['mean']:.3f})")
        ax.set_title(f"{title} ({len(pairs)} pairs)")
        ax.set_xlabel("geodesic error / √area")
        ax.set_ylim(0, 1)
        ax.set_xlim(0, CURVE[-1])
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    axes[0][0].set_ylabel("fraction of vertices")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def report(data, markdown=None, log=print):
    pairs = data["pairs"]
    labels = [p[0] for p in PIPELINES if any(p[0] in q["pipelines"] for q in pairs)]
    camel = [p for p in pairs if p["group"].startswith("camel")]
    cont = [p for p in camel if p["group"] == "camel-continuous"]
    copies = [p for p in pairs if p["group"] == "copy"]
    groups = [(t, g) for t, g in (("all pairs", pairs), ("camel-gallop, all", camel),
                                  ("camel-gallop, continuous truth", cont), ("shared-mesh copies", copies)) if g]
    draw(groups[1:] if len(groups) > 1 else groups, labels, CURVES_PNG)
    rows_all = summarize(pairs, labels)
    best = best_pipeline(rows_all)
    md = []
    meta = data["meta"]
    md.append(f"`{meta['command']}` — {meta['date']}; {meta['cpu']}, {meta['cores']} cores (shared with other heavy "
              f"jobs, load average {meta['load']}: timings are noisy); Python {meta['python']}, numpy "
              f"{meta['numpy']}, pyFM {meta['pyfm']}. {len(pairs)} pairs, {meta['minutes']:.1f} min in all."
              + "".join(f" Resumed (`--resume`) after a run of {e['minutes']:.1f} min that had saved {e['pairs']} "
                        f"pairs ({e['date']}, load average {e['load']}); the rest and the timing in this run."
                        for e in meta.get("earlier", ())))
    md.append("")
    md.append("Pairs: camel-gallop poses with their ground-truth maps (the three continuous maps 3_to_1, 5_to_1, "
              f"7_to_1 and {len(camel) - len(cont)} others drawn with seed {meta['seed']}), and per shared mesh "
              f"({', '.join(meta['meshes'])}) a **deformed** copy (a smooth {BEND_DEGREES:.0f}° bend: the first "
              "principal coordinate wrapped onto a circular arc of radius L/θ; near-isometric, edge-length change "
              "median / 95th percentile given below), a **remeshed** copy (`fast_simplification.simplify` to 25 % "
              "of the faces, then one trimesh loop subdivision, midpoint subdivision where loop refuses a non-manifold edge) and a **decimated** copy "
              "(`fast_simplification.simplify`, `target_reduction=0.5`); every copy is moved rigidly and renumbered "
              "(seeded). Truth for copies: the bend keeps every vertex; otherwise the copy's vertex nearest to the "
              "original vertex position before the rigid motion. Errors: `map_quality(..., sample=1000)` — geodesic "
              "distance on B (heat method) between image and true image over √area(B), Kim et al. 2011; "
              "\"≤ 0.05\", \"≤ 0.10\": fraction of vertices within; a flip is a map with `orientation` < 0.5. "
              "`hkt` is sparse: only its own pairs are evaluated (its errors are not comparable with the dense "
              "maps'). Means are over pairs. Seconds: `MatchResult.seconds` with both eigenbases already in memory "
              "(built once per pair before the pipelines, mean "
              f"{np.mean([p['eigenbases_s'] for p in pairs]):.1f} s per pair, not included). The oracle row "
              "(10 ground-truth landmarks, farthest-point samples of A) is a reference, not a pipeline users have.")
    md.append("")
    if data.get("truth_maps"):
        tm = data["truth_maps"]
        md.append("### The camel-gallop truth maps")
        md.append("")
        md.append("Orientation of each truth map (`specframe_matching.evaluation.orientation`) and the fraction of "
                  "the source's edges whose two ends land more than 0.05·√area apart on the target (torn edges):")
        md.append("")
        names = sorted(tm, key=lambda n: tuple(int(x) for x in n.split("_to_")))
        header = ["map", "orientation", "torn edges", "map", "orientation", "torn edges", "map", "orientation",
                  "torn edges"]
        cells = [[n, f"{tm[n]['orientation']:.3f}", f"{100 * tm[n]['torn_edges']:.1f} %"] for n in names]
        third = math.ceil(len(cells) / 3)
        rows = []
        for i in range(third):
            row = []
            for k in range(3):
                j = i + k * third
                row += cells[j] if j < len(cells) else ["", "", ""]
            rows.append(row)
        md.append(md_table(header, rows))
        md.append("")
    for title, g in groups:
        rows = summarize(g, labels)
        md.append(f"### {title[0].upper() + title[1:]} ({len(g)} pairs)")
        md.append("")
        h, t = summary_table(rows, labels)
        md.append(md_table(h, t))
        md.append("")
        log(f"\n{title} ({len(g)} pairs)\n" + plain_table(h, t))
    h, t = per_pair_table(pairs, labels)
    md.append("### Per pair: mean geodesic error")
    md.append("")
    md.append(md_table(h, t))
    md.append("")
    log("\nper pair\n" + plain_table(h, t))
    notes = [f"{p['pair']}: edge-length change median {100 * p['notes']['edge_change_median']:.1f} %, 95th "
             f"percentile {100 * p['notes']['edge_change_p95']:.1f} %" for p in copies
             if "edge_change_median" in p.get("notes", {})]
    if notes:
        md.append("Bent copies: " + "; ".join(notes) + ".")
        md.append("")
    subdiv = [f"{p['pair']}: {p['notes']['subdivision']}" for p in copies if p.get("notes", {}).get("subdivision")]
    if subdiv:
        md.append("Subdivision of the remeshed copies: " + "; ".join(subdiv) + ".")
        md.append("")
    fails = {}
    for p in pairs:
        for label, got in p["pipelines"].items():
            if "failed" in got:
                fails.setdefault((p["pair"], got["failed"]), []).append(label)
    if fails:
        md.append("Failures (each left out of its pipelines' means): " + "; ".join(
            f"{pair}, {len(labels)} pipelines ({', '.join(sorted(labels))}): `{why}`"
            for (pair, why), labels in sorted(fails.items())) + ".")
        md.append("")
    md.append(f"![error curves](figures/{CURVES_PNG.name})")
    md.append("")
    md.append("### Targets")
    md.append("")
    if best:
        b = rows_all[best]
        met = b["beats"][1] and b["beats"][0] / b["beats"][1] >= TARGET_BEATS
        md.append(f"Best pipeline overall (lowest mean error over all pairs, then fewest flips, then fewest "
                  f"seconds; `hkt` and the oracle excluded): **{best}** (mean {b['mean']:.4f}, flips {b['flips'][0]}/{b['flips'][1]}).")
        md.append("")
        line = (f"- Lower mean geodesic error than zoomout alone on ≥ 80 % of the pairs: {best} beats it on "
                f"{b['beats'][0]}/{b['beats'][1]} pairs ({100 * b['beats'][0] / max(b['beats'][1], 1):.0f} %): "
                f"{'met' if met else 'missed'}; on {b['ties']} more its mean error equals zoomout's to 1e-9 "
                f"(ZoomOut ended at the same map on the evaluated vertices from both starts), on "
                f"{b['losses']} it is higher")
        if best == BASELINE:
            line = "- Lower mean geodesic error than zoomout alone on ≥ 80 % of the pairs: the best pipeline is zoomout itself: missed"
        md.append(line + ".")
    peer = [(p["pipelines"].get(BASELINE, {}).get("mean"), p["pipelines"].get(PEER, {}).get("mean")) for p in pairs]
    peer = [(x, y) for x, y in peer if x is not None and y is not None]
    if peer:
        diff = [abs(x - y) for x, y in peer]
        md.append(f"- The peer: zoomout (specframe engine) against the same pipeline on pyFM's engine "
                  f"(`engine=\"pyfm\"`): the same mean error (to 1e-9) on {sum(d <= 1e-9 for d in diff)}/{len(peer)} "
                  f"pairs, largest difference {max(diff):.4f}; means over the pairs {np.mean([x for x, _ in peer]):.4f} "
                  f"(specframe) and {np.mean([y for _, y in peer]):.4f} (pyFM).")
    for tl in (data.get("timing"), data.get("timing_hierarchical")):
        if not tl:
            continue
        if "failed" in tl:
            md.append(f"- 15k-vertex pair ({tl['pipeline']}): failed: `{tl['failed']}`.")
        else:
            c, k = tl["cold"], tl["cached"]
            md.append(f"- A {tl['n_a']:,}-vertex pair (horse.ply decimated by fast_simplification, against its bent, "
                      f"moved and renumbered copy) matched by {tl['pipeline']} in a fresh process: cold (empty "
                      f"`SPECFRAME_CACHE`) {c:.1f} s (target ≤ 20 s: {'met' if c <= 20 else 'missed'}), eigenbases "
                      f"cached (new Shape objects, same cache) {k:.1f} s (target ≤ 5 s: "
                      f"{'met' if k <= 5 else 'missed'}); mean error of that map {_fmt(tl.get('mean'), 4)}, "
                      f"orientation {_fmt(tl.get('orientation'))}.")
    md.append("")
    text = f"{SECTION}\n\n" + "\n".join(md).rstrip() + "\n"
    publish_section(markdown, SECTION, text, log=log)
    return best


def main(argv=None):
    global RESULTS, CURVES_PNG, PIPELINES
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--markdown", default=None)
    ap.add_argument("--camel-others", type=int, default=6)
    ap.add_argument("--meshes", nargs="*", default=["cow", "bunny-small"])
    ap.add_argument("--copies", nargs="*", default=["deformed", "remeshed", "decimated"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=1, help="pairs matched at once, each in its own process")
    ap.add_argument("--no-peer", action="store_true", help="leave out the pyFM-engine row (the slowest)")
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--no-timing", action="store_true")
    ap.add_argument("--resume", action="store_true",
                    help="keep the pairs already in the results file of an interrupted run with the same "
                         "arguments and seed, and run only the others")
    ap.add_argument("--timing-worker", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--timing-out", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.timing_worker:
        timing_worker(args.timing_worker, None, args.timing_out, args.seed)
        return
    if args.report_only:
        report(json.loads(RESULTS.read_text()), args.markdown)
        return
    if "SPECFRAME_CACHE" not in os.environ:
        os.environ["SPECFRAME_CACHE"] = str(Path(tempfile.gettempdir()) / f"specframe-matching-bench-{os.getuid()}")
    import numpy
    from importlib.metadata import version

    t0 = time.perf_counter()
    names, others = camel_pairs(args.camel_others, args.seed)
    meshes, copies = args.meshes, args.copies
    continuous = list(CONTINUOUS)
    if args.quick:  # a smoke run: its files go to the temporary folder, the published ones are kept
        continuous, others, meshes, copies = continuous[:1], [], ["bunny-small"], ["decimated"]
        RESULTS = Path(tempfile.gettempdir()) / "matching-quick-results.json"
        CURVES_PNG = Path(tempfile.gettempdir()) / "matching-quick-curves.png"
    command = "python benchmarks/matching.py " + shlex.join(a for a in sys.argv[1:] if a != "--resume")
    data = {"meta": {"command": command,
                     "seed": args.seed, "meshes": meshes, "cpu": cpu_model(), "cores": os.cpu_count(),
                     "python": platform.python_version(), "numpy": numpy.__version__,
                     "pyfm": version("pyfmaps")},
            "pairs": [], "truth_maps": {}}

    def save():
        data["meta"]["minutes"] = (time.perf_counter() - t0) / 60
        data["meta"]["date"] = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
        data["meta"]["load"] = f"{os.getloadavg()[0]:.1f}"
        RESULTS.parent.mkdir(parents=True, exist_ok=True)
        RESULTS.write_text(json.dumps(data, indent=1))

    for name in (names if not args.quick else continuous):
        a, b, truth = load_camel(name)
        data["truth_maps"][name] = truth_map_stats(a, b, truth)
    print("truth maps: " + ", ".join(f"{n} {v['orientation']:.2f}/{100 * v['torn_edges']:.0f}%"
                                     for n, v in data["truth_maps"].items()), flush=True)
    if args.no_peer:
        PIPELINES = tuple(p for p in PIPELINES if p[0] != PEER)
    camel = [("camel", group, name) for group, todo in (("camel-continuous", continuous), ("camel-other", others))
             for name in todo]
    made = [("copy", mname, kind, args.seed + 100 * k + j) for k, mname in enumerate(meshes)
            for j, kind in enumerate(copies)]
    jobs = [job for pair in zip(camel, made) for job in pair]          # alternate: a partial run stays mixed
    jobs += camel[len(made):] + made[len(camel):]
    rank = {job: i for i, job in enumerate(camel + made)}                  # tables: camel pairs first
    done = {}
    if args.resume:
        done, earlier = resumed_pairs(RESULTS, command, jobs)
        data["meta"]["earlier"] = earlier
        print(f"resumed: {len(done)} of {len(jobs)} pairs from {RESULTS}", flush=True)
    todo = [i for i in range(len(jobs)) if i not in done]
    if args.jobs > 1:
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(args.jobs) as pool:
            futures = {pool.submit(run_job, jobs[i], args.seed): i for i in todo}
            for fut in as_completed(futures):
                done[futures[fut]], text = fut.result()
                print(text, flush=True)
                data["pairs"] = [done[i] for i in sorted(done, key=lambda i: rank[jobs[i]])]
                save()
    else:
        for i in todo:
            done[i], _ = run_job(jobs[i], args.seed, log=lambda s: print(s, flush=True))
            data["pairs"] = [done[i] for i in sorted(done, key=lambda i: rank[jobs[i]])]
            save()
    labels = [p[0] for p in PIPELINES]
    best = best_pipeline(summarize(data["pairs"], labels))
    if best and not args.no_timing and not args.quick:
        data["timing"] = time_large(best, args.seed, log=lambda s: print(s, flush=True))
        if best != "hierarchical":  # the fastest dense pipeline, for comparison
            data["timing_hierarchical"] = time_large("hierarchical", args.seed, log=lambda s: print(s, flush=True))
    save()
    report(data, args.markdown)


if __name__ == "__main__":
    main()
