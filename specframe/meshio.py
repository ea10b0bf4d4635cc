"""Reading and writing triangle meshes: OBJ, OFF (own strict readers), PLY, STL (through trimesh).

The OBJ and OFF readers keep the file's vertex order exactly, fan-triangulate polygons and report
problems with the file name and line number. PLY and STL go through trimesh with ``process=False``
(STL stores no shared vertices, so its vertices are always merged by exact position).

Every function returns or takes raw ``V (n, 3) float64`` / ``F (f, 3) int64`` arrays; validation of
their content is :class:`specframe.mesh.Mesh`'s job.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .errors import MeshFileError, MeshFileNotFoundError

READ_FORMATS = (".obj", ".off", ".ply", ".stl")
WRITE_FORMATS = (".obj", ".off", ".ply", ".stl")


def _suffix(path: Path, allowed: tuple[str, ...], verb: str) -> str:
    suffix = path.suffix.lower()
    if suffix not in allowed:
        raise MeshFileError(
            f"{path}: cannot {verb} meshes in {suffix or 'files without an extension'!s}; "
            f"supported formats are {', '.join(allowed)} (convert the file, e.g. with meshlab or "
            "trimesh, or rename it if the extension is wrong)"
        )
    return suffix


def read_mesh(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Read ``path`` into ``(V, F, line_of_face)``.

    ``line_of_face`` gives, for the text formats, the 1-based line of each face (``None`` for binary
    formats) so that validation errors can point into the file.
    """
    path = Path(path)
    if not path.exists():
        raise MeshFileNotFoundError(f"{path}: no such file (check the path; the working directory is {Path.cwd()})")
    if path.is_dir():
        raise MeshFileError(f"{path}: is a directory, not a mesh file")
    suffix = _suffix(path, READ_FORMATS, "read")
    try:
        if suffix == ".obj":
            return _read_obj(path)
        if suffix == ".off":
            return _read_off(path)
        return _read_with_trimesh(path, merge=(suffix == ".stl"))
    except UnicodeDecodeError as exc:
        raise MeshFileError(f"{path}: not a text {suffix} file ({exc.reason} at byte {exc.start})") from None


def _face_tokens(tokens: list[str], n_vertices: int) -> list[int]:
    """0-based indices of one OBJ face line (``i``, ``i/t``, ``i//n``, ``i/t/n``, negative = relative)."""
    out = []
    for tok in tokens:
        i = int(tok.split("/", 1)[0])
        if i == 0:
            raise ValueError("OBJ vertex indices start at 1 (0 is not a valid index)")
        out.append(i - 1 if i > 0 else n_vertices + i)
    return out


def _fan(polygon: list[int]) -> list[tuple[int, int, int]]:
    return [(polygon[0], polygon[i], polygon[i + 1]) for i in range(1, len(polygon) - 1)]


def _read_obj(path: Path):
    vertices: list[tuple[float, float, float]] = []
    faces: list[tuple[int, int, int]] = []
    lines: list[int] = []
    with open(path, encoding="utf-8", errors="strict") as fh:
        for lineno, raw in enumerate(fh, 1):
            if not raw or raw[0] not in "vf":
                continue
            parts = raw.split()
            if not parts:
                continue
            if parts[0] == "v":
                try:
                    vertices.append((float(parts[1]), float(parts[2]), float(parts[3])))
                except (IndexError, ValueError):
                    raise MeshFileError(
                        f"{path}:{lineno}: vertex line {raw.strip()!r} needs three numbers 'v x y z'"
                    ) from None
            elif parts[0] == "f":
                try:
                    polygon = _face_tokens(parts[1:], len(vertices))
                except ValueError as exc:
                    why = str(exc) if "OBJ" in str(exc) else "a vertex index is not an integer"
                    raise MeshFileError(f"{path}:{lineno}: face line {raw.strip()!r}: {why}") from None
                if len(polygon) < 3:
                    raise MeshFileError(f"{path}:{lineno}: face line {raw.strip()!r} has fewer than 3 vertices")
                tris = _fan(polygon)
                faces.extend(tris)
                lines.extend([lineno] * len(tris))
    V = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    F = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    return V, F, np.asarray(lines, dtype=np.int64)


def _read_off(path: Path):
    with open(path, encoding="utf-8", errors="strict") as fh:
        numbered = [(i, ln.split("#", 1)[0].split()) for i, ln in enumerate(fh, 1)]
    numbered = [(i, t) for i, t in numbered if t]
    if not numbered or not numbered[0][1][0].upper().endswith("OFF"):
        raise MeshFileError(f"{path}:1: an OFF file starts with the keyword 'OFF'")
    head_line, head = numbered[0]
    rest = head[1:]
    pos = 1
    if not rest:
        if len(numbered) < 2:
            raise MeshFileError(f"{path}: OFF file ends before its 'n_vertices n_faces n_edges' line")
        head_line, rest = numbered[1]
        pos = 2
    try:
        n_v, n_f = int(rest[0]), int(rest[1])
    except (IndexError, ValueError):
        raise MeshFileError(f"{path}:{head_line}: expected 'n_vertices n_faces n_edges'") from None
    if len(numbered) < pos + n_v + n_f:
        raise MeshFileError(
            f"{path}: OFF header announces {n_v} vertices and {n_f} faces but the file has only "
            f"{len(numbered) - pos} data lines (truncated file?)"
        )
    vertices = []
    for lineno, toks in numbered[pos:pos + n_v]:
        try:
            vertices.append((float(toks[0]), float(toks[1]), float(toks[2])))
        except (IndexError, ValueError):
            raise MeshFileError(f"{path}:{lineno}: vertex line needs three numbers") from None
    faces, lines = [], []
    for lineno, toks in numbered[pos + n_v:pos + n_v + n_f]:
        try:
            count = int(toks[0])
            polygon = [int(t) for t in toks[1:1 + count]]
        except ValueError:
            raise MeshFileError(f"{path}:{lineno}: face line must be integers 'count i j k ...'") from None
        if count < 3 or len(polygon) != count:
            raise MeshFileError(f"{path}:{lineno}: face line announces {count} vertices but lists {len(polygon)}")
        tris = _fan(polygon)
        faces.extend(tris)
        lines.extend([lineno] * len(tris))
    V = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    F = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    return V, F, np.asarray(lines, dtype=np.int64)


def _read_with_trimesh(path: Path, merge: bool):
    import trimesh

    try:
        loaded = trimesh.load(str(path), process=False, force="mesh")
    except Exception as exc:  # trimesh raises many kinds; report them as one
        raise MeshFileError(f"{path}: cannot parse this {path.suffix} file ({type(exc).__name__}: {exc})") from None
    V = np.asarray(getattr(loaded, "vertices", np.empty((0, 3))), dtype=np.float64).reshape(-1, 3)
    F = np.asarray(getattr(loaded, "faces", np.empty((0, 3))), dtype=np.int64).reshape(-1, 3)
    if merge and len(V):
        V, inverse = np.unique(V, axis=0, return_inverse=True)
        F = inverse.reshape(-1)[F]
    return V, F, None


def write_mesh(path: str | os.PathLike, V: np.ndarray, F: np.ndarray,
               vertex_colors: np.ndarray | None = None) -> Path:
    """Write ``V``/``F`` to ``path`` (format from the extension); atomic (temp file + rename).

    ``vertex_colors`` ``(n, 3|4) uint8`` is written for PLY (and as OBJ's ``v x y z r g b``).
    """
    path = Path(path)
    suffix = _suffix(path, WRITE_FORMATS, "write")
    from .atomic import atomic_path

    with atomic_path(path, error=MeshFileError, what="mesh") as tmp:
        if suffix == ".obj":
            _write_obj(tmp, V, F, vertex_colors)
        elif suffix == ".off":
            with open(tmp, "w") as fh:
                fh.write(f"OFF\n{len(V)} {len(F)} 0\n")
                np.savetxt(fh, V, fmt="%.17g")
                np.savetxt(fh, np.column_stack([np.full(len(F), 3), F]), fmt="%d")
        else:
            import trimesh

            mesh = trimesh.Trimesh(V, F, process=False, vertex_colors=vertex_colors)
            mesh.export(str(tmp), file_type=suffix[1:])
    return path


def _write_obj(path: Path, V, F, colors):
    with open(path, "w") as fh:
        fh.write("# written by specframe\n")
        if colors is not None:
            rgb = np.asarray(colors)[:, :3] / 255.0
            np.savetxt(fh, np.column_stack([V, rgb]), fmt="v %.17g %.17g %.17g %.6g %.6g %.6g")
        else:
            np.savetxt(fh, V, fmt="v %.17g %.17g %.17g")
        np.savetxt(fh, np.asarray(F) + 1, fmt="f %d %d %d")
