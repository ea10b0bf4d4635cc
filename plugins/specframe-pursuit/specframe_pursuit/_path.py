"""Following a regularization path downward in ``alpha``, with a stop rule refined by bisection.

The path starts at ``alpha_max`` (where the solution is zero) and visits a geometric sequence of
``alpha`` values, each solve warm-started from the previous solution. Each solution is classified:

* ``CONTINUE``: keep going;
* ``DONE``: a target is met (a residual ``≤ ε``, or the fixed point of the default ``alpha``);
* ``VIOLATE``: the support exceeds ``n_atoms``.

At the first point that is not ``CONTINUE`` the boundary is located by bisection in ``log alpha``
between it and the last ``CONTINUE`` point (to a relative ``RTOL_ALPHA`` in ``alpha``); the result is
the ``DONE`` side (the largest ``alpha`` found that meets the target: the ε-constrained solution) or,
for a ``VIOLATE``, the ``CONTINUE`` side (the smallest ``alpha`` found whose support fits).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ._fista import Solution

CONTINUE, DONE, VIOLATE = 0, 1, 2
RTOL_ALPHA = 1e-3
MAX_BISECTIONS = 40


def follow(solve_at: Callable[[float, Solution], Solution], start: Solution, alphas: Sequence[float],
           classify: Callable[[Solution], int]) -> tuple[Solution, list[Solution]]:
    """Walk ``alphas`` (decreasing) from ``start``; return ``(result, accepted)`` where ``accepted`` are the
    ``CONTINUE`` solutions visited in decreasing ``alpha`` (``start`` first)."""
    accepted = [start]
    if classify(start) != CONTINUE:
        return start, accepted
    prev = start
    for alpha in alphas:
        sol = solve_at(float(alpha), prev)
        status = classify(sol)
        if status == CONTINUE:
            accepted.append(sol)
            prev = sol
            continue
        hi, lo, lo_status = prev, sol, status
        for _ in range(MAX_BISECTIONS):
            if hi.alpha <= lo.alpha * (1.0 + RTOL_ALPHA):
                break
            mid = float(np.sqrt(hi.alpha * lo.alpha))
            s = solve_at(mid, hi)
            st = classify(s)
            if st == CONTINUE:
                hi = s
                accepted.append(s)
            else:
                lo, lo_status = s, st
        return (lo if lo_status == DONE else hi), accepted
    return prev, accepted
