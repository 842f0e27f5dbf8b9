"""The exceptions leafwind raises for bad input.

Every public entry point validates its arguments and raises a subclass of
:class:`LeafwindError` whose message names the parameter, the value it got and what is
allowed, e.g. ``beta must be in (1, 3), got 3.4``. This module imports nothing.
"""

from __future__ import annotations

__all__ = [
    "ConfigError",
    "ExportError",
    "GeometryError",
    "LeafwindError",
    "MotionError",
    "NoiseError",
    "RenderError",
    "ResourceError",
]


class LeafwindError(ValueError):
    """Base class of every error leafwind raises on purpose.

    Subclasses :class:`ValueError` so that code written against plain Python validation
    keeps working; the CLI turns any ``LeafwindError`` into one line on stderr and exit 1.
    """


class NoiseError(LeafwindError):
    """Invalid parameters for noise generation or analysis."""


class GeometryError(LeafwindError):
    """An invalid outline, mesh or texture (the message names point indices)."""


class MotionError(LeafwindError):
    """Invalid motion-model parameters."""


class ConfigError(LeafwindError):
    """An invalid scene file or setting (the message names the key path)."""


class RenderError(LeafwindError):
    """Rendering could not be set up or failed (e.g. no OpenGL 3.3+ context)."""


class ExportError(LeafwindError):
    """An export could not be produced."""


class ResourceError(LeafwindError):
    """A request would exceed a resource budget (memory), with how much it would need."""
