"""Exceptions of vsrun: every failure a user can cause is one of these, with a one-line message."""

from __future__ import annotations

__all__ = [
    "VsrunError",
    "FeatureError",
    "ModelError",
    "ConfigError",
    "PlannerError",
    "EpisodeError",
]


class VsrunError(Exception):
    """Base class of every error vsrun raises on purpose."""


class FeatureError(VsrunError, ValueError):
    """Image features cannot be computed from this input (degenerate, NaN, unknown set...)."""


class ModelError(VsrunError):
    """A robot or scene model is missing, malformed, or inconsistent."""


class ConfigError(VsrunError, ValueError):
    """A configuration value is of the wrong type, unknown, or impossible."""


class PlannerError(VsrunError, ValueError):
    """A planner (fuzzy rule base, membership functions...) is invalid."""


class EpisodeError(VsrunError):
    """An episode cannot start or continue."""
