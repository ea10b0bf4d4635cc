"""A 400-mesh BoFG index through the study runner: ``python benchmarks/retrieval.py --index-400``.

The collection (written under a work folder, never into the repository): 10 classes × 40 meshes of about
10,000 vertices. Each class is one base brought to ~10k vertices — decimated when larger (horse,
stanford-bunny), one or two Loop subdivisions then quadric decimation when smaller (homer, fandisk, cow,
teapot, spot, bunny-small), as it is (rocker-arm, 10,044) — or, for ``camel``, the ten camel-gallop poses
(each subdivided and decimated the same way, after removing the faces at their five edges of more than two
faces, which Loop subdivision refuses; 4 copies per pose). Every copy gets a random rigid motion
(``features_collection.rigid``) after one seeded transformation, in turn:

* ``rigid``    — none besides the motion;
* ``scale``    — a factor log-uniform in [0.2, 5];
* ``noise``    — along the normals, u·a·ℓ with u uniform in [−1, 1], a uniform in [0.1, 0.5], ℓ the mean edge;
* ``decimate`` — quadric decimation to a fraction of the faces uniform in [0.75, 0.95];
* ``remesh``   — one Loop subdivision, then decimation to a face count uniform in [0.9, 1.1] × the base's;
* ``holes``    — 3 small holes (``features_collection.holed``).

The run: a vocabulary trained on generated shapes only (``retrieval.GENERATED``; timed apart), a study
file ``study-400.toml`` (task ``retrieval``, labels from the class folders, one pipeline: ``bofg`` with that
vocabulary), and ``specframe compare study-400.toml --jobs 2`` with a fresh, empty ``SPECFRAME_CACHE``:
the runner's prepare stage computes the 400 rows into the HDF5 index (eigenbasis, features and graphs of
every mesh, cold) on its 2 worker processes, then the 400 query cells read it. The wall time of that
command (process start, imports and report included) is the figure; ``uptime`` before and after.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from _common import MESHES
import features_collection as fc

#: class → (file, merge_vertices)
BASES = {"rocker-arm": ("rocker-arm.obj", False), "horse": ("horse.ply", False),
         "stanford-bunny": ("stanford-bunny.obj", False), "homer": ("homer.obj", False),
         "fandisk": ("fandisk.obj", False), "cow": ("cow.obj", False), "teapot": ("teapot.obj", False),
         "spot": ("spot.obj", True), "bunny-small": ("bunny-small.obj", False)}
PER_CLASS = 40
TARGET = 10_000
KINDS = ("rigid", "scale", "noise", "decimate", "remesh", "holes")


def manifold_edges(V, F):
    """``(V, F)`` without the faces at an edge of more than two faces (the camel-gallop poses have five), so
    that Loop subdivision applies; the tiny holes left are boundaries."""
    from specframe import Mesh
    from specframe.mesh.topology import face_edges

    directed = np.sort(face_edges(F), axis=1)                    # (3f, 2): edges (0,1), then (1,2), then (2,0)
    _, inverse, count = np.unique(directed, axis=0, return_inverse=True, return_counts=True)
    bad = (count[inverse.reshape(-1)] > 2).reshape(3, len(F)).any(axis=0)
    if not bad.any():
        return V, F
    out = fc.drop_unused(Mesh(V, F[~bad]))
    return out.vertices, out.faces


def subdivided(V, F):
    """One Loop subdivision (after :func:`manifold_edges`)."""
    from trimesh.remesh import subdivide_loop

    V, F = manifold_edges(np.asarray(V), np.asarray(F))
    return subdivide_loop(np.asarray(V), np.asarray(F), iterations=1)


def near_target(mesh, target: int = TARGET):
    """``mesh`` with about ``target`` vertices: decimated when larger than 1.1 × target, subdivided
    (:func:`subdivided`, until above target) then decimated when smaller than 0.9 × target."""
    from specframe import Mesh

    mesh = fc.drop_unused(mesh)
    if mesh.n_vertices > 1.1 * target or mesh.n_vertices < 0.9 * target:
        V, F = mesh.vertices, mesh.faces
        while len(V) < target:
            V, F = subdivided(V, F)
        mesh = fc.decimated(V, F, int(round(len(F) * target / len(V)))) if len(V) > 1.1 * target else \
            fc.drop_unused(Mesh(V, F))
    return mesh


def transform(mesh, kind: str, rng):
    """One copy of ``mesh`` (module doc) and a note."""
    from specframe import Mesh

    note = ""
    if kind == "scale":
        s = float(np.exp(rng.uniform(math.log(0.2), math.log(5.0))))
        mesh, note = Mesh(mesh.vertices * s, mesh.faces), f"× {s:.3g}"
    elif kind == "noise":
        a = float(rng.uniform(0.1, 0.5))
        mesh, note = fc.noisy(mesh, a, rng), f"noise {a:.2f}"
    elif kind == "decimate":
        r = float(rng.uniform(0.75, 0.95))
        mesh, note = fc.decimated(mesh.vertices, mesh.faces, int(round(r * mesh.n_faces))), f"decimated to {r:.2f}"
    elif kind == "remesh":
        r = float(rng.uniform(0.9, 1.1))
        V, F = subdivided(mesh.vertices, mesh.faces)
        mesh, note = fc.decimated(V, F, int(round(r * mesh.n_faces))), f"remeshed to {r:.2f} × the faces"
    elif kind == "holes":
        mesh, _, note = fc.holed(mesh, (), rng)
    moved, motion = fc.rigid(mesh, rng)
    return moved, f"{kind} {note}; {motion}".strip()


def build(folder: Path, seed: int, log) -> list[dict]:
    """Write the collection under ``folder/<class>/``; one row of facts per mesh."""
    from specframe.plugin.hooks import load_mesh

    bases = {cls: [near_target(load_mesh(str(MESHES / f), merge_vertices=m))] for cls, (f, m) in BASES.items()}
    bases["camel"] = [near_target(load_mesh(str(MESHES / "camel-gallop" / f"camel-gallop-{i:02d}.off")))
                      for i in range(1, 11)]
    facts = []
    for cls, meshes in bases.items():
        (folder / cls).mkdir(parents=True, exist_ok=True)
        for j in range(PER_CLASS):
            kind = KINDS[j % len(KINDS)]
            rng = np.random.default_rng([seed, sum(map(ord, cls)), j])
            base = meshes[j % len(meshes)]
            copy, note = transform(base, kind, rng)
            path = folder / cls / f"{cls}-{j:02d}-{kind}.ply"
            copy.save(path)
            facts.append({"path": str(path), "class": cls, "kind": kind, "vertices": int(copy.n_vertices),
                          "note": note})
        log(f"  {cls}: {PER_CLASS} meshes, {min(f['vertices'] for f in facts[-PER_CLASS:]):,}–"
            f"{max(f['vertices'] for f in facts[-PER_CLASS:]):,} vertices")
    return facts


STUDY = """[study]
name = "retrieval-400"
task = "retrieval"
[meshes]
root = "{root}"
paths = ["*/*.ply"]
[params]
labels = "folders"
[[pipelines]]
name = "BoFG"
params = {{ descriptor = "bofg", descriptor_params = {{ vocabulary = "{vocabulary}" }} }}
"""


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def run(work: Path, seed: int, generated, log, jobs: int = 2) -> dict:
    """Build the collection, train the vocabulary, run ``specframe compare``; the facts and figures."""
    from specframe.mesh.generators import from_spec
    from specframe_retrieval.vocabulary import train_vocabulary

    work.mkdir(parents=True, exist_ok=True)
    folder = work / "collection-400"
    made = folder / "collection.json"  # a collection built before in this work folder, with this seed, is reused
    old = json.loads(made.read_text()) if made.exists() else {}
    if old.get("seed") == seed and old.get("per_class") == PER_CLASS:
        facts, build_s = old["facts"], old["seconds"]
        log(f"reusing the collection in {folder} (built in {build_s:.0f} s)")
    else:
        t = time.perf_counter()
        facts = build(folder, seed, log)
        build_s = time.perf_counter() - t
        made.write_text(json.dumps({"seed": seed, "per_class": PER_CLASS, "seconds": build_s, "facts": facts}))
    t = time.perf_counter()
    vocabulary = train_vocabulary([from_spec(g) for g in generated], words=48, seed=seed).save(work / "vocab-gen.h5")
    vocab_s = time.perf_counter() - t
    config = work / "study-400.toml"
    config.write_text(STUDY.format(root=folder, vocabulary=vocabulary))
    out = work / "study-400"
    if out.exists():
        shutil.rmtree(out)
    cache = work / "cache-400"
    shutil.rmtree(cache, ignore_errors=True)
    env = dict(os.environ, SPECFRAME_CACHE=str(cache))  # cold: no eigenbasis computed before
    command = ["specframe", "compare", str(config), "-o", str(out), "--jobs", str(jobs), "--json"]
    before = uptime()
    log(f"running {' '.join(command)}\n  {before}")
    samples: list[float] = []  # the 1-minute load average every 15 s while the command runs
    t = time.perf_counter()
    with subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env) as running:
        import threading

        def sample():
            while running.poll() is None:
                samples.append(os.getloadavg()[0])
                time.sleep(15)

        threading.Thread(target=sample, daemon=True).start()
        stdout, stderr = running.communicate()
    proc = subprocess.CompletedProcess(command, running.returncode, stdout, stderr)
    wall = time.perf_counter() - t
    after = uptime()
    log(f"  {wall / 60:.2f} min; {after}")
    if proc.returncode != 0:
        log(proc.stderr[-3000:])
    summary = json.loads(proc.stdout) if proc.stdout.strip().startswith("{") else {}
    means = {}
    if proc.returncode == 0:
        from specframe.studies import ResultsStore
        from specframe_retrieval.task import collection_means

        means = collection_means(ResultsStore(out).records()).get("BoFG", {})
    cache_bytes = sum(p.stat().st_size for p in cache.rglob("*") if p.is_file()) if cache.exists() else 0
    shutil.rmtree(cache, ignore_errors=True)
    verts = [f["vertices"] for f in facts]
    return {"command": "specframe compare study-400.toml -o study-400 --jobs 2", "returncode": proc.returncode,
            "wall_s": wall, "uptime_before": before, "uptime_after": after, "load_samples": samples,
            "load_mean": float(np.mean(samples)) if samples else float("nan"), "meshes": len(facts),
            "classes": len(set(f["class"] for f in facts)), "vertices_min": min(verts), "vertices_max": max(verts),
            "vertices_mean": float(np.mean(verts)), "build_collection_s": build_s, "vocabulary_s": vocab_s,
            "summary": summary, "measures": means, "cache_mb": cache_bytes / 2**20, "config": config.read_text(),
            "collection": facts}


def markdown(r: dict) -> tuple[list[str], str]:
    """The subsection of docs/benchmarks.md about the run ``r`` (its lines) and its line of the targets."""
    s = r["summary"]
    prep = s.get("prepare") or {}
    m = r["measures"]
    ok = r["returncode"] == 0 and s.get("ok") == r["meshes"] and not prep.get("failed")
    verdict = "**met**" if ok and r["wall_s"] <= 900 else "**missed**"
    return [
        "### A 400-mesh index through the study runner",
        "",
        f"`python benchmarks/retrieval.py --index-400` — {r['meshes']} meshes in {r['classes']} classes, "
        f"{r['vertices_min']:,}–{r['vertices_max']:,} vertices (mean {r['vertices_mean']:,.0f}), generated from the "
        "shared meshes and the camel-gallop poses (each base brought to ~10k vertices by decimation or Loop "
        f"subdivision + decimation; {PER_CLASS} copies per class, each a random rigid motion after one of: none, scale, "
        "noise, decimation, remeshing, holes; `benchmarks/retrieval_index400.py`) in "
        f"{r['build_collection_s']:.0f} s, and a vocabulary trained on the generated shapes only "
        f"({r['vocabulary_s']:.1f} s, not in the figure). Then `{r['command']}` with an empty `SPECFRAME_CACHE`: "
        f"the runner's prepare stage computed {prep.get('ran', 0)} BoFG rows (eigenbasis, features and graphs of "
        f"every mesh, cold) into the HDF5 index on its 2 worker processes in {prep.get('seconds', float('nan')) / 60:.2f} "
        f"min, then {s.get('ok', 0)} query cells read it ({s.get('failed', 0)} failed, "
        f"{len(prep.get('failed', []))} rows failed); runner {s.get('seconds', float('nan')) / 60:.2f} min, and "
        f"**{r['wall_s'] / 60:.2f} min** for the whole command (process start, imports and the report included). "
        f"Load: `{r['uptime_before']}` before, `{r['uptime_after']}` after, 1-minute load average "
        f"{r['load_mean']:.1f} on average while it ran (sampled every 15 s; 2 cores shared with other jobs). "
        f"Eigenbasis cache written: {r['cache_mb']:.0f} MiB.",
        "",
        "BoFG on this collection (gen vocabulary; every mesh a query, itself excluded): "
        + ", ".join(f"{name} {m[k]:.3f}" for k, name in MEASURES.items() if k in m) + ".",
        "",
    ], (f"{TARGET_LINE} {r['wall_s'] / 60:.2f} min for `specframe compare` (prepare stage "
        f"{prep.get('seconds', float('nan')) / 60:.2f} min; mean load average {r['load_mean']:.1f} while it ran) — " + verdict)


SUBSECTION = "### A 400-mesh index through the study runner"
MEASURES = {"nn": "NN", "ft": "FT", "st": "ST", "e_measure": "E", "dcg": "DCG", "map": "mAP"}
#: What starts the target's line in ``### Targets`` (this run's, and an older extrapolated one it replaces).
TARGET_PREFIX = "* 400-mesh index (~10k vertices) ≤ 15 min on 2 cores"
TARGET_LINE = "* 400-mesh index (~10k vertices) ≤ 15 min on 2 cores through the study runner:"


def _blocks(text: str) -> list[list[str]]:
    """``text`` cut before each ``### `` heading (the first block: what precedes the first one)."""
    blocks: list[list[str]] = [[]]
    for line in text.splitlines():
        if line.startswith("### "):
            blocks.append([])
        blocks[-1].append(line)
    return blocks


def with_subsection(section: str, lines: list[str], target: str) -> str:
    """The Retrieval ``section`` with the 400-mesh subsection ``lines`` in place of its old one (else before
    ``### Notes``, else at the end) and ``target`` in place of its old line of ``### Targets`` (else added)."""
    blocks = [b for b in _blocks(section) if not (b and b[0] == SUBSECTION)]
    at = next((i for i, b in enumerate(blocks) if b and b[0] == "### Notes"), len(blocks))
    blocks.insert(at, list(lines))
    for b in blocks:
        if b and b[0] == "### Targets":
            kept = [x for x in b if not x.startswith(TARGET_PREFIX)]
            while kept and not kept[-1].strip():
                kept.pop()
            b[:] = kept + [target, ""]
            break
    else:
        blocks.append(["### Targets", "", target, ""])
    return "\n".join("\n".join(b).rstrip("\n") + "\n" for b in blocks)


def carried(path, section_title: str) -> tuple[list[str], str] | None:
    """The 400-mesh subsection and target line already in the section ``section_title`` of ``path``."""
    p = Path(path)
    if not p.exists():
        return None
    text = p.read_text(encoding="utf-8").split(section_title + "\n", 1)
    if len(text) < 2:
        return None
    section = text[1].split("\n## ", 1)[0]
    sub = next((b for b in _blocks(section) if b and b[0] == SUBSECTION), None)
    target = next((x for x in section.splitlines() if x.startswith(TARGET_LINE)), None)
    return (sub, target) if sub and target else None


def current_section(path, section_title: str) -> str:
    """The text of the section ``section_title`` of ``path`` (its heading excluded; empty when absent)."""
    p = Path(path)
    text = p.read_text(encoding="utf-8").split(section_title + "\n", 1) if p.exists() else [""]
    return text[1].split("\n## ", 1)[0] if len(text) == 2 else ""


if __name__ == "__main__":  # pragma: no cover - run through benchmarks/retrieval.py --index-400
    sys.exit("run: python benchmarks/retrieval.py --index-400")
