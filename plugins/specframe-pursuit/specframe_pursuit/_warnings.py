"""Warnings of specframe-pursuit (all derive from :class:`specframe.errors.SpecframeWarning`)."""

from __future__ import annotations

from specframe.errors import SpecframeWarning


class PursuitWarning(SpecframeWarning):
    """A pursuit stopped before its budget because the next atom is linearly dependent on the
    selected ones (on the observed rows); the requested tolerance may not have been met."""


class ConvergenceWarning(SpecframeWarning):
    """An iterative l1 solve stopped at ``max_iter`` before its duality gap met ``tol``, or the
    ε-constrained form could not meet ε down to the smallest regularization on the path."""
