"""Timing helpers: interleaved repeats, minimum of each, so ratios share machine noise."""

from __future__ import annotations

import time
from collections.abc import Callable


def interleaved_min(fns: dict[str, Callable[[], object]], repeats: int) -> dict[str, float]:
    """Run every function ``repeats`` times, round-robin; return each one's best seconds."""
    best = {k: float("inf") for k in fns}
    for fn in fns.values():  # warm-up (allocations, caches, lazy imports)
        fn()
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t0)
    return best
