"""Stand-in for ``leafwind.noise`` until the lead's noise engine lands (same API)."""

from __future__ import annotations

import sys
import types

import numpy as np


def loop_interp(table, u, out=None):
    table = np.asarray(table, dtype=float)
    u = np.asarray(u, dtype=float)
    s = table.shape[-1]
    i0 = np.floor(u)
    f = u - i0
    i0 = i0.astype(np.int64) % s
    i1 = (i0 + 1) % s
    lead = np.broadcast_shapes(table.shape[:-1], u.shape[:-1])
    tb = np.broadcast_to(table, (*lead, s))
    y0 = np.take_along_axis(tb, np.broadcast_to(i0, (*lead, u.shape[-1])), -1)
    y1 = np.take_along_axis(tb, np.broadcast_to(i1, (*lead, u.shape[-1])), -1)
    r = y0 + f * (y1 - y0)
    if out is not None:
        out[...] = r
        return out
    return r


class NoiseChannel:
    def __init__(self, beta=2.0, period=8.0, phase=0.0, rate=32.0, method="mpd", seed=0,
                 scale=None):
        self.beta, self.period, self.phase, self.rate = beta, period, phase, rate
        self.method, self.seed = method, seed
        s = 1 << int(np.ceil(np.log2(max(period * rate, 2))))
        rng = np.random.default_rng(seed)
        f = np.fft.rfftfreq(s, d=1.0)
        amp = np.zeros_like(f)
        amp[1:] = f[1:] ** (-beta / 2)
        spec = amp * np.exp(2j * np.pi * rng.random(f.size))
        x = np.fft.irfft(spec, n=s)
        x = np.tanh(x / (2.5 * x.std()))
        self.table = x * 0.999

    def __call__(self, t):
        u = (np.asarray(t, dtype=float) + self.phase) / self.period * self.table.size
        return loop_interp(self.table, u)


def install() -> None:
    try:
        from leafwind.noise import NoiseChannel as _nc  # noqa: F401
        return
    except ImportError:
        pass
    import leafwind

    mod = types.ModuleType("leafwind.noise")
    mod.NoiseChannel = NoiseChannel
    mod.loop_interp = loop_interp
    mod.__path__ = []
    sys.modules["leafwind.noise"] = mod
    leafwind.noise = mod
