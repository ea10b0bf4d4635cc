"""scikit-learn style parameters for every plugin class.

A component's parameters are exactly the arguments of its ``__init__``; each is stored unchanged on
an attribute of the same name. ``get_params`` reads them back, ``set_params`` validates the new set
by running ``__init__`` again (so a component can never hold parameters its ``__init__`` would
reject), and ``clone`` builds an unfitted copy with equal parameters.
"""

from __future__ import annotations

import copy
import difflib
import inspect
from typing import Any, Self

from .errors import ParameterError


class Parametrized:
    """Mixin giving ``get_params`` / ``set_params`` / ``clone`` from the ``__init__`` signature."""

    @classmethod
    def param_names(cls) -> tuple[str, ...]:
        """Names of the ``__init__`` parameters, in signature order (``*args``/``**kw`` refused)."""
        init = cls.__init__
        if init is object.__init__:
            return ()
        names = []
        for p in inspect.signature(init).parameters.values():
            if p.name == "self":
                continue
            if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                raise ParameterError(
                    f"{cls.__qualname__}.__init__ takes *args or **kwargs; plugin parameters must be "
                    "explicit named arguments so they can be listed, validated and cloned"
                )
            names.append(p.name)
        return tuple(names)

    @classmethod
    def param_defaults(cls) -> dict[str, Any]:
        """Default value of each parameter (``inspect.Parameter.empty`` where it has none)."""
        if cls.__init__ is object.__init__:
            return {}
        sig = inspect.signature(cls.__init__)
        return {n: sig.parameters[n].default for n in cls.param_names()}

    def get_params(self) -> dict[str, Any]:
        """The parameters as given to ``__init__`` (a new dict; values are not copied)."""
        out = {}
        for n in self.param_names():
            if not hasattr(self, n):
                raise ParameterError(
                    f"{type(self).__qualname__} does not store its parameter {n!r} on self.{n}; "
                    "store every __init__ argument unchanged on an attribute of the same name"
                )
            out[n] = getattr(self, n)
        return out

    def set_params(self, **params: Any) -> Self:
        """Change parameters in place, validated as ``__init__`` would; returns ``self``."""
        valid = self.param_names()
        unknown = [k for k in params if k not in valid]
        if unknown:
            hints = []
            for k in unknown:
                close = difflib.get_close_matches(k, valid, n=1)
                hints.append(f"{k!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
            raise ParameterError(
                f"{type(self).__qualname__} has no parameter {', '.join(hints)}; "
                f"valid parameters: {', '.join(valid) or '(none)'} "
                f"(list them with {type(self).__qualname__}.param_names())"
            )
        merged = {**self.get_params(), **params}
        fresh = type(self)(**merged)  # validates
        self.__dict__.clear()
        self.__dict__.update(fresh.__dict__)
        return self

    def clone(self) -> Self:
        """A new component of the same class with deep copies of the parameters."""
        return type(self)(**copy.deepcopy(self.get_params()))

    def __repr__(self) -> str:
        defaults = self.param_defaults()
        shown = []
        for k, v in self.get_params().items():
            d = defaults.get(k, inspect.Parameter.empty)
            try:
                same = d is not inspect.Parameter.empty and bool(d == v)
            except Exception:  # arrays and the like
                same = False
            if not same:
                shown.append(f"{k}={v!r}")
        return f"{type(self).__name__}({', '.join(shown)})"
