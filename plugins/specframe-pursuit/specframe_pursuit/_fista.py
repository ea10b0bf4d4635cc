"""Accelerated proximal gradient (FISTA) with adaptive restart for the lasso and the group lasso.

Solves, on the observed rows and in the inner product ``w`` of a :class:`~._problem.Problem`,

    min_X  ½ ‖Y − A X‖²_w + α P(X),   P(X) = Σ |X_jc|  (separable)   or   Σ_j ‖X_j,:‖₂  (joint, ℓ2,1)

with step ``1/L``, ``L ≥ ‖A‖²`` (the Lipschitz constant of the gradient ``−Aᵀ W (Y − A X)``) estimated
by power iteration (:func:`lipschitz`). Momentum is reset whenever the objective rises (O'Donoghue &
Candès 2015, function-value restart); a plain proximal step that still raises it shows ``L`` was
underestimated, and ``L`` is doubled (a backtracking safeguard). Each iteration costs one product with
``A`` and one with ``Aᵀ`` (``A Z`` of the extrapolated point follows from linearity); every
``CHECK_EVERY`` iterations the duality gap is evaluated (one more ``Aᵀ`` product) and the solve stops
when it is at most ``tol · ½‖Y‖²_w``, which bounds the objective's distance to the optimum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._problem import Problem

CHECK_EVERY = 10


@dataclass
class Solution:
    """A (near-)optimal point of the problem at one ``alpha``."""

    alpha: float
    X: np.ndarray           # (m, c)
    AX: np.ndarray          # (n_r, c)
    residual: float         # ‖Y − A X‖_w
    support: int            # number of atoms with a nonzero coefficient (rows of X for the group lasso)


def penalty(X: np.ndarray, joint: bool) -> float:
    if joint:
        return float(np.sqrt(np.sum(X * X, axis=1)).sum())
    return float(np.abs(X).sum())


def shrink(X: np.ndarray, tau: float, joint: bool) -> np.ndarray:
    """The proximal operator of ``tau · P``."""
    if joint:
        norms = np.sqrt(np.sum(X * X, axis=1))
        scale = np.zeros_like(norms)
        big = norms > tau
        scale[big] = 1.0 - tau / norms[big]
        return X * scale[:, None]
    return np.sign(X) * np.maximum(np.abs(X) - tau, 0.0)


def support_size(X: np.ndarray, joint: bool) -> int:
    nz = X != 0.0
    return int(nz.any(axis=1).sum()) if joint else int(nz.sum())


def dual_norm(G: np.ndarray, joint: bool) -> float:
    if joint:
        return float(np.sqrt(np.sum(G * G, axis=1)).max())
    return float(np.abs(G).max())


def lipschitz(problem: Problem, max_iter: int = 100, rtol: float = 1e-6) -> float:
    """An estimate of ``‖A‖²`` (largest eigenvalue of ``Aᵀ W A`` on the observed rows) by power iteration
    from a fixed start (deterministic); ``‖Bv‖`` of the last unit iterate, which is at most the true value."""
    v = np.random.default_rng(0).standard_normal((problem.m, 1))
    v /= np.linalg.norm(v)
    estimate = 0.0
    for _ in range(max_iter):
        z = problem.correlate(problem.apply(v))
        nz = float(np.linalg.norm(z))
        if nz == 0.0:
            return 0.0
        v = z / nz
        if abs(nz - estimate) <= rtol * nz:
            return nz
        estimate = nz
    return estimate


class Fista:
    """FISTA on ``problem`` for the data ``Y (n_r, c)`` (see the module doc); ``L`` may grow."""

    def __init__(self, problem: Problem, Y: np.ndarray, L: float, *, joint: bool, max_iter: int, tol: float):
        self.problem = problem
        self.Y = Y
        self.L = float(L)
        self.joint = joint
        self.max_iter = max_iter
        self.target = tol * 0.5 * problem.norm(Y) ** 2
        self.not_converged = 0

    def objective(self, X, AX, alpha) -> float:
        R = self.Y - AX
        return 0.5 * self.problem.norm(R) ** 2 + alpha * penalty(X, self.joint)

    def gap(self, X, AX, alpha) -> float:
        R = self.Y - AX
        G = self.problem.correlate(R)
        dn = dual_norm(G, self.joint)
        s = 1.0 if dn <= alpha else alpha / dn
        rr = self.problem.norm(R) ** 2
        primal = 0.5 * rr + alpha * penalty(X, self.joint)
        ry = float(np.sum(self.problem.weighted(R) * self.Y))
        dual = s * ry - 0.5 * s * s * rr
        return primal - dual

    def solve(self, alpha: float, X: np.ndarray, AX: np.ndarray) -> Solution:
        """Minimize at ``alpha`` from the warm start ``X`` (with ``AX = A X``)."""
        if self.gap(X, AX, alpha) > self.target:
            X, AX = self._iterate(alpha, X, AX)
        return Solution(alpha, X, AX, self.problem.norm(self.Y - AX), support_size(X, self.joint))

    def _iterate(self, alpha, X, AX):
        problem, joint = self.problem, self.joint
        F = self.objective(X, AX, alpha)
        Z, AZ, t = X, AX, 1.0
        doublings = 0
        for it in range(1, self.max_iter + 1):
            step = 1.0 / self.L
            Xn = shrink(Z + step * problem.correlate(self.Y - AZ), alpha * step, joint)
            AXn = problem.apply(Xn)
            Fn = self.objective(Xn, AXn, alpha)
            if Fn > F + 1e-12 * abs(F):
                if Z is X and doublings < 60:  # a plain step rose: L was too small
                    self.L *= 2.0
                    doublings += 1
                Z, AZ, t = X, AX, 1.0
                continue
            X_prev, AX_prev = X, AX
            X, AX, F = Xn, AXn, Fn
            t_next = 0.5 * (1.0 + np.sqrt(1.0 + 4.0 * t * t))
            beta = (t - 1.0) / t_next
            t = t_next
            if beta > 0.0:
                Z = X + beta * (X - X_prev)
                AZ = AX + beta * (AX - AX_prev)
            else:
                Z, AZ = X, AX
            if it % CHECK_EVERY == 0 and self.gap(X, AX, alpha) <= self.target:
                return X, AX
        if self.gap(X, AX, alpha) > self.target:
            self.not_converged += 1
        return X, AX
