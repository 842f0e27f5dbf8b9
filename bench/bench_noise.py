"""Noise throughput: every method as a ratio to numpy's Gaussian RNG of the same count.

Also against ``colorednoise.powerlaw_psd_gaussian`` (a bench-only peer). Ratios are
measured in the same run, interleaved, so machine noise affects both sides alike.
"""

from __future__ import annotations

import numpy as np

from bench._timing import interleaved_min
from leafwind.noise import fbm

CASES = [
    ("2^16", 16, ()),
    ("2^20", 20, ()),
    ("2^22", 22, ()),
    ("1000x4096", 12, (1000,)),
]


def run(quick: bool = False) -> list[dict]:
    try:
        import colorednoise
    except ImportError:  # pragma: no cover - dev extra
        colorednoise = None
    rows: list[dict] = []
    repeats = 3 if quick else 7
    for label, levels, size in CASES:
        n = (1 << levels) + 1
        count = n * (size[0] if size else 1)
        shape = (*size, n)
        for dtype in (np.float64, np.float32):
            buf = np.empty(shape, dtype=dtype)
            rng = np.random.default_rng(0)
            fns = {"rng": lambda b=buf, r=rng, d=dtype: r.standard_normal(out=b, dtype=d)}
            methods = ("mpd", "sra", "spectral", "exact") if dtype == np.float64 else ("mpd",)
            if quick and levels == 22:
                methods = ("mpd",)
            for m in methods:
                fns[m] = lambda m=m, d=dtype, lv=levels, sz=size: fbm(
                    lv, beta=2.0, size=sz, method=m, rng=1, dtype=d)
            # Like for like with the RNG row, which also writes into an existing buffer.
            out = np.empty(shape, dtype=dtype)
            fns["mpd out="] = lambda d=dtype, lv=levels, sz=size, o=out: fbm(
                lv, beta=2.0, size=sz, rng=1, dtype=d, out=o)
            if colorednoise is not None and dtype == np.float64:
                fns["colorednoise"] = lambda sh=shape: colorednoise.powerlaw_psd_gaussian(
                    2.0, sh, random_state=1)
            best = interleaved_min(fns, repeats if levels < 22 else max(3, repeats // 2))
            for name, sec in best.items():
                if name == "rng":
                    continue
                row = {
                    "bench": "noise", "case": label, "dtype": np.dtype(dtype).name,
                    "name": name, "seconds": sec, "ns_per_sample": sec / count * 1e9,
                    "ratio_to_rng": sec / best["rng"],
                }
                if "colorednoise" in best and name != "colorednoise":
                    row["speedup_vs_colorednoise"] = best["colorednoise"] / sec
                rows.append(row)
    return rows
