"""The limits of a scene's time settings, defined once for every command.

The scene file (``duration``, ``fps``), ``leafwind poses``, ``leafwind render`` and
``leafwind export`` accept the same ranges, so a value that one command takes the others
take too. The command-line options check theirs with :func:`check_duration` and
:func:`check_fps` (the option's name in the message), the scene model with the constants.

=========  ==================  =====================================================
setting    allowed             why
=========  ==================  =====================================================
duration   (0, 3600] seconds   an hour: far past any loop or shot; poses grow as
                               leaves × frames, so longer runs are chunks of scenes
fps        (0, 240] per second high-frame-rate video and slow motion; glTF keys
                               denser than 240/s add bytes, not motion
=========  ==================  =====================================================

This module imports no pydantic, so render and export can import it cheaply.
"""

from __future__ import annotations

from typing import Any

from leafwind._validate import check_real
from leafwind.errors import ConfigError, LeafwindError

__all__ = ["DURATION_MAX", "FPS_MAX", "check_duration", "check_fps"]

#: Longest duration, seconds (lower bound: > 0).
DURATION_MAX = 3600.0
#: Highest frame (or key) rate, per second (lower bound: > 0).
FPS_MAX = 240.0


def check_duration(value: Any, name: str = "duration", *,
                   error: type[LeafwindError] = ConfigError) -> float:
    """``value`` as a float in (0, :data:`DURATION_MAX`] seconds, or raise ``error``
    naming ``name`` (e.g. ``"--duration"``)."""
    return check_real(name, value, lo=0.0, hi=DURATION_MAX, lo_open=True, error=error)


def check_fps(value: Any, name: str = "fps", *,
              error: type[LeafwindError] = ConfigError) -> float:
    """``value`` as a float in (0, :data:`FPS_MAX`] per second, or raise ``error``
    naming ``name`` (e.g. ``"--fps"``)."""
    return check_real(name, value, lo=0.0, hi=FPS_MAX, lo_open=True, error=error)
