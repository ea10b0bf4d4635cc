"""Shapes specframe generates itself: for demos, tests and studies that need no files.

Every generator returns a :class:`~specframe.mesh.Mesh` and is deterministic (random ones take a
``seed``). They are listed in :data:`GENERATORS`, and :func:`from_spec` builds one from a string
``"gen:NAME"`` or ``"gen:NAME:key=value,key=value"``, as the command line accepts in place of a
file, e.g. ``specframe info gen:bumpy_sphere:subdivisions=4``.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable

import numpy as np

from .errors import ParameterError
from .mesh import Mesh

SPEC_PREFIX = "gen:"


def _trimesh():
    import trimesh

    return trimesh


def icosphere(subdivisions: int = 3, radius: float = 1.0) -> Mesh:
    """A subdivided icosahedron projected to the sphere of ``radius``: 10·4^s + 2 vertices."""
    m = _trimesh().creation.icosphere(subdivisions=int(subdivisions), radius=float(radius))
    return Mesh(m.vertices, m.faces, source=f"gen:icosphere:subdivisions={subdivisions},radius={radius}")


def bumpy_sphere(subdivisions: int = 4, amplitude: float = 0.12, bumps: int = 12, width: float = 0.35,
                 seed: int = 0) -> Mesh:
    """An icosphere with ``bumps`` smooth Gaussian bumps of relative height ``amplitude`` at random directions."""
    rng = np.random.default_rng(int(seed))
    base = _trimesh().creation.icosphere(subdivisions=int(subdivisions), radius=1.0)
    V = np.asarray(base.vertices)
    centres = rng.normal(size=(int(bumps), 3))
    centres /= np.linalg.norm(centres, axis=1, keepdims=True)
    heights = amplitude * rng.uniform(0.5, 1.0, size=int(bumps)) * rng.choice([-1.0, 1.0], size=int(bumps))
    angle = np.arccos(np.clip(V @ centres.T, -1.0, 1.0))
    radial = 1.0 + (heights[None, :] * np.exp(-((angle / width) ** 2))).sum(axis=1)
    return Mesh(V * radial[:, None], base.faces,
                source=f"gen:bumpy_sphere:subdivisions={subdivisions},amplitude={amplitude},bumps={bumps},seed={seed}")


def torus(major_radius: float = 1.0, minor_radius: float = 0.35, major_sections: int = 48,
          minor_sections: int = 24) -> Mesh:
    """A ring torus (genus 1) on a regular ``major_sections × minor_sections`` grid."""
    m = _trimesh().creation.torus(major_radius=float(major_radius), minor_radius=float(minor_radius),
                                  major_sections=int(major_sections), minor_sections=int(minor_sections))
    return Mesh(m.vertices, m.faces, source=f"gen:torus:major_radius={major_radius},minor_radius={minor_radius}")


def cube(subdivisions: int = 3, size: float = 1.0) -> Mesh:
    """An axis-aligned cube with sharp edges and corners, each face a regular grid (CAD-like, symmetric)."""
    tm = _trimesh()
    m = tm.creation.box(extents=(size, size, size))
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    for _ in range(int(subdivisions)):
        V, F = tm.remesh.subdivide(V, F)
    return Mesh(V, F, source=f"gen:cube:subdivisions={subdivisions},size={size}")


def cad_part(subdivisions: int = 3, height: float = 0.5) -> Mesh:
    """A CAD-like part: an L-shaped block (flat faces, sharp convex and concave edges, corners)."""
    outline = np.array([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)], dtype=float)
    k = len(outline)
    V = np.vstack([np.column_stack([outline, np.zeros(k)]), np.column_stack([outline, np.full(k, height)])])
    fan = [(0, i, i + 1) for i in range(1, k - 1)]  # the outline is star-shaped around vertex 0
    bottom = [(a, c, b) for a, b, c in fan]
    top = [(a + k, b + k, c + k) for a, b, c in fan]
    sides = []
    for i in range(k):
        j = (i + 1) % k
        sides += [(i, j, j + k), (i, j + k, i + k)]
    F = np.array(bottom + top + sides, dtype=np.int64)
    tm = _trimesh()
    for _ in range(int(subdivisions)):
        V, F = tm.remesh.subdivide(V, F)
    return Mesh(V, F, source=f"gen:cad_part:subdivisions={subdivisions},height={height}")


def hemisphere(subdivisions: int = 3) -> Mesh:
    """The upper half of an icosphere: an open surface with one boundary loop."""
    m = _trimesh().creation.icosphere(subdivisions=int(subdivisions))
    keep = np.asarray(m.vertices)[np.asarray(m.faces)][:, :, 2].min(axis=1) >= -1e-9
    sub = m.submesh([np.flatnonzero(keep)], append=True)
    return Mesh(sub.vertices, sub.faces, source=f"gen:hemisphere:subdivisions={subdivisions}")


def two_spheres(subdivisions: int = 2, gap: float = 1.0) -> Mesh:
    """Two disjoint unit icospheres ``gap`` apart: a mesh of two components."""
    m = _trimesh().creation.icosphere(subdivisions=int(subdivisions))
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    shift = np.array([2.0 + gap, 0.0, 0.0])
    return Mesh(np.vstack([V, V + shift]), np.vstack([F, F + len(V)]),
                source=f"gen:two_spheres:subdivisions={subdivisions},gap={gap}")


GENERATORS: dict[str, Callable[..., Mesh]] = {
    "icosphere": icosphere,
    "bumpy_sphere": bumpy_sphere,
    "torus": torus,
    "cube": cube,
    "cad_part": cad_part,
    "hemisphere": hemisphere,
    "two_spheres": two_spheres,
}


def is_spec(text: str) -> bool:
    return isinstance(text, str) and text.startswith(SPEC_PREFIX)


def from_spec(spec: str) -> Mesh:
    """Build a generated mesh from ``"gen:NAME[:key=value,...]"``; values are parsed as numbers."""
    body = spec[len(SPEC_PREFIX):] if is_spec(spec) else spec
    name, _, args = body.partition(":")
    if name not in GENERATORS:
        import difflib

        close = difflib.get_close_matches(name, list(GENERATORS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ParameterError(f"no generated shape {name!r}{hint}; available: {', '.join(GENERATORS)}")
    func = GENERATORS[name]
    valid = list(inspect.signature(func).parameters)
    params = {}
    for item in filter(None, args.split(",")):
        key, eq, value = item.partition("=")
        key = key.strip()
        if not eq or key not in valid:
            raise ParameterError(f"{spec}: {item!r} is not 'key=value' with key one of {', '.join(valid)}")
        try:
            number = float(value)
        except ValueError:
            raise ParameterError(f"{spec}: value of {key!r} must be a number, got {value!r}") from None
        params[key] = int(number) if number.is_integer() and "." not in value else number
    return func(**params)


def describe_generators() -> str:
    """One line per generator: ``name(params)  summary`` (for ``--help``)."""
    lines = []
    for name, func in GENERATORS.items():
        sig = ", ".join(f"{p.name}={p.default}" for p in inspect.signature(func).parameters.values())
        lines.append(f"  gen:{name:<13} {func.__doc__.splitlines()[0]}  [{sig}]")
    return "\n".join(lines)
