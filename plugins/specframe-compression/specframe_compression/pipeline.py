"""A compression pipeline: a dictionary and a solver, named in the registries, with their parameters.

``Pipeline("sgw_mhb", "somp")`` is the method's best pipeline (S-OMP on the SGW+MHB dictionary);
``Pipeline("mhb", "truncation")`` is Karni–Gotsman spectral compression (:data:`KARNI_GOTSMAN`);
``Pipeline("mhb", "smp")`` and ``Pipeline("sgw", "somp")`` are the method's other two. Any registered
pair works, provided the dictionary can be rebuilt from connectivity alone (the decoder has no
geometry): its instance's ``connectivity_only`` tag must be True.

Defaults the method implies are filled in where the user gave nothing: the MHB part of ``mhb`` and
``sgw_mhb`` is the *whole* eigenbasis of the patch (``fraction=1.0``, "the MHB dictionary composed
entirely of Laplacian eigenbasis", section 3.3.2), not the plugin's generic default of 100 vectors.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from specframe.errors import ParameterError

#: Parameters the compression task sets when the user did not (per dictionary name).
COMPRESSION_DEFAULTS: dict[str, dict[str, Any]] = {
    "mhb": {"fraction": 1.0},
    "sgw_mhb": {"fraction": 1.0},
}
#: Parameters that, when given, replace the defaults above (they size the MHB part too).
_SIZE_PARAMS = ("fraction", "n_eigenvectors")


@dataclass(frozen=True)
class Pipeline:
    """A dictionary name and a solver name with their parameters (JSON-compatible values)."""

    dictionary: str = "sgw_mhb"
    solver: str = "somp"
    dictionary_params: Mapping[str, Any] = field(default_factory=dict)
    solver_params: Mapping[str, Any] = field(default_factory=dict)

    @property
    def label(self) -> str:
        """``"solver+dictionary"``, e.g. ``"somp+sgw_mhb"``."""
        return f"{self.solver}+{self.dictionary}"

    def effective_dictionary_params(self) -> dict[str, Any]:
        """The dictionary parameters used: the user's, over :data:`COMPRESSION_DEFAULTS`."""
        params = dict(self.dictionary_params)
        defaults = COMPRESSION_DEFAULTS.get(self.dictionary, {})
        if not any(p in params for p in _SIZE_PARAMS):
            params = {**defaults, **params}
        return params

    def make_dictionary(self):
        """A validated dictionary instance that a decoder can rebuild from connectivity."""
        from specframe.plugin import registry

        dictionary = registry.create("dictionary", self.dictionary, **self.effective_dictionary_params())
        if not dictionary.get_tags().get("connectivity_only", False):
            raise ParameterError(
                f"dictionary {self.dictionary!r} with parameters {self.effective_dictionary_params()} depends on the "
                "vertex positions (its connectivity_only tag is False), but a decoder only has the connectivity: "
                "use a connectivity-only configuration (for the spectral dictionaries: laplacian='graph', the default)"
            )
        return dictionary

    def make_solver(self):
        from specframe.plugin import registry

        return registry.create("solver", self.solver, **dict(self.solver_params))

    def prefix_support(self) -> bool:
        """Whether the solver's support is always a prefix (no indices to store)."""
        from specframe.plugin import registry

        return bool(registry.get("solver", self.solver).get_tags().get("prefix_support", False))

    def n_atoms(self, dictionary, n: int) -> int | None:
        """The dictionary's size on ``n`` vertices without building it, when it says (``n_atoms(n)``)."""
        method = getattr(dictionary, "n_atoms", None)
        if method is None or not callable(method) or len(inspect.signature(method).parameters) != 1:
            return None
        size = method(n)
        return None if size is None else int(size)

    def to_dict(self) -> dict[str, Any]:
        return {"dictionary": self.dictionary, "solver": self.solver,
                "dictionary_params": dict(self.dictionary_params), "solver_params": dict(self.solver_params)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Pipeline":
        try:
            return cls(str(data["dictionary"]), str(data["solver"]), dict(data.get("dictionary_params", {})),
                       dict(data.get("solver_params", {})))
        except (KeyError, TypeError, ValueError) as exc:
            raise ParameterError(f"a pipeline needs 'dictionary' and 'solver' names, got {data!r} ({exc})") from None


#: Karni–Gotsman spectral compression: the first Γ·n eigenvectors of the patch's graph Laplacian.
KARNI_GOTSMAN = Pipeline("mhb", "truncation")
#: The method's four pipelines (section 3.4.2), by label; ``somp+sgw_mhb`` is the dissertation's
#: exact pipeline (4 scales from 2/λmax to 40/λmax).
METHOD_PIPELINES = {
    "kg": KARNI_GOTSMAN,
    "smp+mhb": Pipeline("mhb", "smp"),
    "somp+sgw": Pipeline("sgw", "somp"),
    "somp+sgw_mhb": Pipeline("sgw_mhb", "somp"),
}
#: The dictionary parameters of the default pipeline (6 scales from 1/λmax to 40/λmax).
DEFAULT_DICTIONARY_PARAMS = {"n_scales": 6, "lower": 1.0}
#: The solver parameters of the default pipeline: correlations in float32 (least squares in float64).
DEFAULT_SOLVER_PARAMS = {"correlation_dtype": "float32"}
#: The default pipeline, the best measured (docs/benchmarks.md, Table 3.1 variant (d)): the
#: order-recursive pursuit on SGW+MHB with 6 scales.
DEFAULT_PIPELINE = Pipeline("sgw_mhb", "sormp", dict(DEFAULT_DICTIONARY_PARAMS), dict(DEFAULT_SOLVER_PARAMS))
#: Every pipeline a user can name (``specframe compress --pipeline``).
NAMED_PIPELINES = {**METHOD_PIPELINES, "sormp+sgw_mhb": DEFAULT_PIPELINE}
