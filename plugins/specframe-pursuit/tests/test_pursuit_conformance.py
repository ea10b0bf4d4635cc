"""The specframe conformance kit on every solver of specframe-pursuit (and some parameter variants)."""

from __future__ import annotations

import numpy as np

from specframe.testing import parametrize_with_checks

from specframe_pursuit import CD, L1, MP, OMP, ORMP, SMP, SOMP, SORMP, SklearnLassoLars, SklearnOMP, Truncation

SOLVERS = [
    OMP(), OMP(correlation_dtype="float32"), SOMP(), SOMP(correlation_dtype=np.float32),
    ORMP(), SORMP(), SORMP(correlation_dtype="float32"),
    MP(), MP(max_iter=40), SMP(), SMP(correlation_dtype="float32"),
    L1(), L1(alpha=0.05), L1(joint=True), L1(mode="constrained", epsilon=0.1), L1(path=1, alpha=0.2),
    SklearnOMP(), SklearnOMP(precompute=True), SklearnLassoLars(), SklearnLassoLars(alpha=0.05), Truncation(),
    CD(), CD(alpha=0.05, backend="sklearn"),
]


@parametrize_with_checks(SOLVERS)
def test_conformance(component, check):
    check(component)
