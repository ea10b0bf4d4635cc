"""specframe plugin: sparse pursuits on specframe dictionaries.

Solvers (registry kind ``solver``; ``registry.create("solver", name, **params)``):

========================  ==========================================================================
``mp`` / ``smp``          matching pursuit, per channel / simultaneous (:mod:`.greedy`)
``omp`` / ``somp``        orthogonal matching pursuit, per channel / simultaneous (Algorithm 1)
``ormp`` / ``sormp``       order-recursive matching pursuit (orthogonal least squares), per channel / M-ORMP
``truncation``            the first k atoms in dictionary order (Karni–Gotsman with ``mhb``) (:mod:`.truncation`)
``l1``                    lasso / basis pursuit denoising by FISTA with restarts and a path (:mod:`.l1`)
``cd``                    weighted lasso on an explicit dictionary by coordinate descent (celer) (:mod:`.cd`)
``sklearn_omp``           scikit-learn's ``orthogonal_mp`` behind the same interface (:mod:`.sklearn_adapters`)
``sklearn_lasso_lars``    scikit-learn's LARS lasso (``lars_path``, the engine of ``LassoLars``)
========================  ==========================================================================

Every solver: ``solve(atoms, Y, *, rows=None, n_atoms=None, tol=None) -> SparseCode`` with ``atoms`` an
``(n, m)`` ndarray, a :class:`specframe.plugin.interfaces.Atoms` operator (its ``inner_product`` is used), a
scipy sparse matrix or a scipy ``LinearOperator``; ``Y (n,)`` or ``(n, c)``; ``rows`` the observed
rows (index array or boolean mask). See README.md for the stopping conventions.
"""

from __future__ import annotations

from ._warnings import ConvergenceWarning, PursuitWarning
from .cd import CD
from .greedy import MP, OMP, ORMP, SMP, SOMP, SORMP
from .l1 import L1
from .sklearn_adapters import SklearnLassoLars, SklearnOMP
from .truncation import Truncation

__version__ = "0.1.0"
__all__ = ["MP", "SMP", "OMP", "SOMP", "ORMP", "SORMP", "L1", "CD", "SklearnOMP", "SklearnLassoLars", "Truncation", "PursuitWarning",
           "ConvergenceWarning", "__version__"]
