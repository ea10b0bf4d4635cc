"""The error hierarchy: every error a user of specframe can see is one of these.

Each message says what went wrong, where (file, element, parameter) and how to fix it.
All errors derive from :class:`SpecframeError`; most also derive from the built-in exception
a Python user would expect (``ValueError``, ``FileNotFoundError``, ``MemoryError``, ...), so
``except ValueError`` keeps working.
"""

from __future__ import annotations


class SpecframeError(Exception):
    """Base class of all specframe errors."""


# --- meshes ---------------------------------------------------------------------------------


class MeshError(SpecframeError, ValueError):
    """A mesh is invalid: the mathematics on it would be meaningless."""


class MeshFileError(MeshError):
    """A mesh file cannot be read or written (missing, unsupported format, unparseable)."""


class MeshFileNotFoundError(MeshFileError, FileNotFoundError):
    """The mesh file does not exist."""


# --- numerics -------------------------------------------------------------------------------


class ParameterError(SpecframeError, ValueError):
    """A parameter has an invalid value or name."""


class ComputationError(SpecframeError, RuntimeError):
    """A numerical computation failed (no convergence, singular factorization, ...)."""


class ResourceLimitError(SpecframeError, MemoryError):
    """A request would need more memory than allowed; refused before any work."""


# --- compressed files -----------------------------------------------------------------------


class CodecError(SpecframeError, ValueError):
    """A compressed-mesh file cannot be read (not such a file, newer version, truncated, corrupt)
    or a compression request cannot be encoded."""


# --- cache ----------------------------------------------------------------------------------


class CacheError(SpecframeError, OSError):
    """The cache cannot be used as asked (e.g. clearing a directory that is not a cache)."""


# --- plugins --------------------------------------------------------------------------------


class PluginError(SpecframeError):
    """A plugin cannot be found, loaded or used."""


class UnknownPluginError(PluginError, KeyError):
    """No plugin of that kind has that name."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class PluginClashError(PluginError):
    """Two distributions register different plugins under one name."""


class PluginLoadError(PluginError, ImportError):
    """A plugin's entry point failed to import or does not give a valid class."""


class BlockedPluginError(PluginError):
    """A plugin is blocked by ``SPECFRAME_BLOCK_PLUGINS``."""


class ConformanceError(SpecframeError, AssertionError):
    """A component fails a check of :mod:`specframe.testing`."""


# --- warnings -------------------------------------------------------------------------------


class SpecframeWarning(UserWarning):
    """Base class of specframe warnings."""


class CacheWarning(SpecframeWarning):
    """The cache could not be read or written; work goes on without it (or recomputes)."""


class PluginWarning(SpecframeWarning):
    """A plugin is broken or clashes; the others still work."""
