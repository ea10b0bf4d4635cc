"""One patch: the encoder's candidate codes (:func:`analyse_patch`), the chosen code
(:func:`finish_patch`) and the decoder's reconstruction (:func:`decode_patch`).

On each patch the pipeline's dictionary is built from the patch's **graph** Laplacian (connectivity
only, so the decoder rebuilds it; eigenbases are canonical, :func:`specframe.spectral.eigen.canonical_eigenbasis`)
and the solver codes the three coordinate functions under the largest atom budget the target
needs; :mod:`specframe_compression.rd` turns that code (its prefixes), the Karni–Gotsman truncations
and the residual layer into the patch's rate–distortion options. The decoder's reconstruction is
``A[:, support] · (q Δ 2^s)`` plus the residual ``Δ_r 2^j · Q`` (:mod:`specframe_compression.format.prediction`).
A patch with no face of its own, or whose budget is below one atom, has the base ``none`` only.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from specframe.errors import CodecError
from specframe.mesh import Mesh
from specframe_compression.format.prediction import PredictionPlan, decode_field, encode_field
from specframe_compression.format.quantize import dequantize, quantize
from specframe_compression.model import PatchCode
from specframe_compression.patches import Patch
from specframe_compression.pipeline import Pipeline
from specframe_compression.rd import (
    COEF_SHIFTS, RESIDUAL_FINER, RESIDUAL_SHIFTS, Base, PatchTable, _KG_FRACTIONS, _PREFIX_FRACTIONS, atom_bases,
    est_bits, support_bits, tabulate,
)


@dataclass(frozen=True)
class Targets:
    """What the encoder asks of every patch: the coefficient grid ``step`` (Δ), the residual grid
    ``res_step`` (Δ_r) and its shifts, the pipeline's atom budget ``budget_ratio`` (Γ of eq. 3.3.8:
    the largest code computed, and the method's reference code), ``residual_only``; without
    ``rate_distortion`` a patch has one option, the method's: the pipeline's code at its budget on
    the grid Δ (a patch without atoms: its coordinates on the grid Δ, predicted from neighbours)."""

    step: float
    res_step: float
    budget_ratio: float
    res_shifts: tuple = RESIDUAL_SHIFTS
    coef_shifts: tuple = COEF_SHIFTS
    residual_only: bool = False
    rate_distortion: bool = True


def patch_shape(patch: Patch):
    """The Shape a dictionary is built on: the patch's connectivity with placeholder (zero) positions
    — the encoder sees exactly what the decoder will — canonical eigenbases, no disk cache."""
    from specframe.spectral.shape import Shape

    return Shape(Mesh(np.zeros((patch.n_vertices, 3)), patch.faces), cache=False, canonical=True)


def _none_base(n: int) -> Base:
    return Base("none", np.zeros(0, dtype=np.int64), np.zeros((0, 3), dtype=np.int64), 0, np.zeros((n, 3)), 0.0,
                "none")


def _grid(k_max: int, fractions) -> list[int]:
    return sorted({max(1, int(round(k_max * f))) for f in fractions} | {k_max}) if k_max >= 1 else []


def analyse_patch(patch: Patch, Y: np.ndarray, pipeline: Pipeline, targets: Targets) -> PatchTable:
    """The rate–distortion options of one patch (``Y (n_p, 3)`` its unit-area coordinates)."""
    from specframe_compression.budget import atoms_for_ratio

    start = time.perf_counter()
    n = patch.n_vertices
    plan = PredictionPlan.of(patch.faces, n)
    bases = [_none_base(n)]
    reason, m, reference = "", 0, (np.nan, np.nan)
    stages = {}
    if patch.faces.shape[0] == 0:
        reason = "no face of its own"
    else:
        dictionary = pipeline.make_dictionary()
        prefix = pipeline.prefix_support()
        m = pipeline.n_atoms(dictionary, n)
        atoms = None
        if m is None:
            atoms = dictionary.build(patch_shape(patch))
            m = int(atoms.shape[1])
        budget = atoms_for_ratio(targets.budget_ratio, n, m, prefix=prefix)
        if budget < 1:
            reason = f"budget below one atom ({n} vertices at ratio {targets.budget_ratio:g})"
        else:
            t = time.perf_counter()
            if atoms is None:
                atoms = dictionary.build(patch_shape(patch))
            stages["dictionary"] = time.perf_counter() - t
            t = time.perf_counter()
            sparse = pipeline.make_solver().solve(atoms, Y, n_atoms=budget)
            stages["pursuit"] = time.perf_counter() - t
            t = time.perf_counter()
            support = np.asarray(sparse.support, dtype=np.int64)
            A_S = atoms.atoms(support) if hasattr(atoms, "atoms") else np.asarray(atoms)[:, support]
            rd = targets.rate_distortion
            ks = _grid(support.size, _PREFIX_FRACTIONS) if rd else [support.size]
            shifts = targets.coef_shifts if rd else (0,)
            own = atom_bases(A_S, support, Y, ks, targets.step, n, m, pipeline.label, shifts, prefix=prefix)
            ref = own[-len(shifts)]  # the full support on the grid Δ: the method's own code
            bases = bases + own if rd else [ref]
            E = Y - ref.recon
            reference = (float((E * E).sum()), ref.bits)
            kinds = getattr(atoms, "metadata", {}).get("kind")
            if rd and kinds is not None and not prefix:
                eig = np.flatnonzero(np.asarray(kinds) == "mhb")
                order = np.argsort(np.asarray(atoms.metadata["index"])[eig], kind="stable")
                eig = eig[order][:min(eig.size, 2 * budget)]
                if eig.size:
                    A_K = atoms.atoms(eig) if hasattr(atoms, "atoms") else np.asarray(atoms)[:, eig]
                    bases += atom_bases(A_K, eig, Y, _grid(eig.size, _KG_FRACTIONS), targets.step, n, m, "kg",
                                        targets.coef_shifts)
            stages["candidates"] = time.perf_counter() - t
    t = time.perf_counter()
    res_shifts = targets.res_shifts
    if not targets.rate_distortion:
        res_shifts = (RESIDUAL_FINER,) if bases[0].kind == "none" else ()  # its coordinates on the grid Δ
    table = tabulate(patch.index, Y, bases, plan, targets.res_step, res_shifts, m=m,
                     residual_only=targets.residual_only)
    stages["residual"] = time.perf_counter() - t
    table.reference, table.reason, table.stages = reference, reason, stages
    table.seconds = time.perf_counter() - start
    return table


def finish_patch(patch: Patch, Y: np.ndarray, table: PatchTable, option: int, targets: Targets) -> PatchCode:
    """The code of the chosen option (its residual computed from the base's reconstruction)."""
    base = table.bases[int(table.base[option])]
    j, pred = int(table.res[option]), int(table.pred[option])
    recon = base.recon
    symbols = np.zeros((0, 3), dtype=np.int64)
    if j >= 0:
        d = targets.res_step * 2 ** j
        Q = quantize(Y - base.recon, d)
        symbols = encode_field(Q, PredictionPlan.of(patch.faces, patch.n_vertices), pred)
        recon = base.recon + dequantize(Q, d)
    return PatchCode(patch.index, base.kind, base.support, base.q, m=table.m, coef_shift=base.shift,
                     residual_shift=j, predictor=pred, residual=symbols, reconstruction=recon, reason=table.reason,
                     seconds=table.seconds, label=base.label,
                     bits={"supports": support_bits(base.support, patch.n_vertices, table.m),
                           "coefficients": est_bits(base.q), "residual": est_bits(symbols)})


def synthesize(atoms, support: np.ndarray, q: np.ndarray, step: float) -> np.ndarray:
    """The decoder's base ``A[:, support] · (q Δ)``: ``(n_p, 3)``."""
    if support.size == 0:
        return np.zeros((atoms.shape[0], q.shape[1] if q.ndim == 2 else 3))
    cols = atoms.atoms(support) if hasattr(atoms, "atoms") else np.asarray(atoms)[:, support]
    return cols @ dequantize(q, step)


def decode_patch(patch: Patch, pipeline: Pipeline, code: PatchCode, step: float, res_step: float) -> np.ndarray:
    """The unit-area coordinates ``(n_p, 3)`` of one patch from its code (rebuilding the dictionary
    only when the code holds atoms)."""
    out = np.zeros((patch.n_vertices, 3))
    if code.base == "atoms" and code.support.size:
        atoms = pipeline.make_dictionary().build(patch_shape(patch))
        if int(code.support.max()) >= atoms.shape[1]:
            raise CodecError(f"patch {patch.index}: atom index {int(code.support.max())} is outside the rebuilt "
                             f"dictionary of {atoms.shape[1]} atoms (the file does not match this dictionary)")
        out = synthesize(atoms, code.support, code.q, step * 2 ** code.coef_shift)
    if code.residual_shift >= 0:
        Q = decode_field(code.residual, PredictionPlan.of(patch.faces, patch.n_vertices), code.predictor)
        out = out + dequantize(Q, res_step * 2 ** code.residual_shift)
    return out
