"""Small validators shared by the public entry points.

Each raises the given :class:`~leafwind.errors.LeafwindError` subclass with a message that
names the parameter, the value it got and what is allowed.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from leafwind.errors import LeafwindError

__all__ = ["check_choice", "check_int", "check_real"]


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return repr(value) if isinstance(value, str) else str(value)


def check_real(
    name: str,
    value: Any,
    *,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    hi_open: bool = False,
    error: type[LeafwindError] = LeafwindError,
) -> float:
    """``value`` as a finite float within the given bounds, or raise ``error``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real | np.generic):
        raise error(f"{name} must be a real number, got {type(value).__name__} {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise error(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise error(f"{name} must be finite, got {_fmt(v)}")
    bad = (lo is not None and (v <= lo if lo_open else v < lo)) or (
        hi is not None and (v >= hi if hi_open else v > hi)
    )
    if bad:
        raise error(f"{name} must be {_describe(lo, hi, lo_open, hi_open)}, got {_fmt(v)}")
    return v


def _describe(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    if lo is not None and hi is not None:
        return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '≥'} {lo:g}"
    assert hi is not None
    return f"{'<' if hi_open else '≤'} {hi:g}"


def check_int(
    name: str,
    value: Any,
    *,
    lo: int | None = None,
    hi: int | None = None,
    error: type[LeafwindError] = LeafwindError,
) -> int:
    """``value`` as an int within [lo, hi], or raise ``error``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise error(f"{name} must be an integer, got {type(value).__name__} {value!r}")
    v = int(value)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        if lo is not None and hi is not None:
            allowed = f"in [{lo}, {hi}]"
        elif lo is not None:
            allowed = f"≥ {lo}"
        else:
            allowed = f"≤ {hi}"
        raise error(f"{name} must be {allowed}, got {v}")
    return v


def check_choice(
    name: str, value: Any, choices: tuple[str, ...], *, error: type[LeafwindError] = LeafwindError
) -> str:
    """``value`` if it is one of ``choices``, or raise ``error`` listing them."""
    if not isinstance(value, str) or value not in choices:
        allowed = ", ".join(repr(c) for c in choices)
        raise error(f"{name} must be one of {allowed}, got {value!r}")
    return value
