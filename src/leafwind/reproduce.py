"""The reproduction: the paper's findings and every noise method, measured and drawn.

``python -m leafwind.reproduce [OUTDIR]`` (or ``make reproduce``) writes
``docs/reproduction.md`` and its figures in ``docs/reproduction/``. Every number comes from
fixed seeds, so two runs write the same document (figures too, given the same matplotlib);
it takes about half a minute on two cores.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from leafwind.noise import (
    METHODS,
    NoiseChannel,
    fbm,
    hurst_exponent,
    mpd_offset_std,
    spectral_exponent,
)

__all__ = ["main", "reproduce", "tree_sway_slope"]

BETAS = (1.2, 1.5, 2.0, 2.5, 2.8)
FPS = 30.0
#: ``[motion]`` of every scene measured here: the paper's rigid leaves (no flutter, no
#: bend), whose equations (9)-(13) and noise the numbers are about.
RIGID = {"flutter": 0.0, "bend": 0.0}


@dataclass
class _Doc:
    """The document being written: markdown lines and the figures beside it."""

    folder: Path
    lines: list[str] = field(default_factory=list)
    figures: dict[str, bytes] = field(default_factory=dict)

    def add(self, *text: str) -> None:
        self.lines.extend(text)

    def table(self, head: list[str], rows: list[list[str]]) -> None:
        self.lines.append("| " + " | ".join(head) + " |")
        self.lines.append("| " + " | ".join("---" for _ in head) + " |")
        self.lines.extend("| " + " | ".join(r) + " |" for r in rows)
        self.lines.append("")

    def figure(self, name: str, fig, caption: str) -> None:
        from leafwind.plot import figure_png

        fig.tight_layout()
        self.figures[name] = figure_png(fig)
        self.lines += [f"![{caption}]({self.folder.name}/{name})", "", f"*{caption}*", ""]


def _plt():
    from leafwind.plot import _pyplot

    plt = _pyplot()
    plt.rcParams.update({"figure.dpi": 110, "font.size": 9, "axes.grid": True,
                         "grid.alpha": 0.3, "svg.hashsalt": "leafwind"})
    return plt


def _mean_sd(v: np.ndarray, digits: int = 2) -> str:
    return f"{np.mean(v):.{digits}f} ± {np.std(v):.{digits}f}"


# --------------------------------------------------------------------- methods
def _methods(doc: _Doc) -> None:
    plt = _plt()
    doc.add("## 1. The four noise methods", "",
            "Fitted β by two estimators (Welch's spectral slope, `spectral_exponent`, and "
            "the increment-variance scaling, β = 2H + 1 from `hurst_exponent`), 48 series "
            "of 2^13 + 1 samples per cell, mean ± standard deviation over the series.", "")
    rows, fitted = [], {}
    for beta in BETAS:
        row = [f"{beta:g}"]
        for m in METHODS:
            x = fbm(13, beta=beta, size=48, method=m, rng=1000 + int(beta * 10))
            w = np.atleast_1d(spectral_exponent(x))
            inc = 2 * np.atleast_1d(hurst_exponent(x)) + 1
            fitted[m, beta] = (w, inc)
            row.append(f"{_mean_sd(w)} / {_mean_sd(inc)}")
        rows.append(row)
    doc.table(["β", *(f"{m}: Welch / increments" for m in METHODS)], rows)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), sharey=True)
    for ax, k, title in ((axes[0], 0, "Welch spectral slope"),
                         (axes[1], 1, "increment-variance scaling")):
        for j, m in enumerate(METHODS):
            mean = [np.mean(fitted[m, b][k]) for b in BETAS]
            sd = [np.std(fitted[m, b][k]) for b in BETAS]
            ax.errorbar(np.array(BETAS) + 0.02 * (j - 1.5), mean, yerr=sd, marker="o",
                        ms=3, capsize=2, label=m)
        ax.plot([1.1, 2.9], [1.1, 2.9], "k--", lw=0.8, label="target")
        ax.set(title=title, xlabel="requested β")
    axes[0].set_ylabel("fitted β")
    axes[0].legend(fontsize=8)
    doc.figure("methods_beta.png", fig, "Fitted β against requested β, per method and "
               "estimator (48 series each).")
    def off(method: str, k: int, betas: tuple[float, ...] = BETAS) -> float:
        return max(abs(np.mean(fitted[method, b][k]) - b) for b in betas)

    welch_ok = [m for m in METHODS if off(m, 0) <= 0.03]
    high = [b for b in BETAS if b >= 2.0]
    doc.add(f"Welch reads {', '.join(welch_ok)} within 0.03 of the target at every β; "
            f"`exact` reads {np.mean(fitted['exact', 1.2][0]):.2f} at 1.2 and "
            f"{np.mean(fitted['exact', 1.5][0]):.2f} at 1.5, since its sampled spectrum "
            "holds the aliases of higher frequencies (the estimator, not the process: its "
            "increments scale exactly). The increment estimator reads MPD, SRA and spectral "
            "high at low β: "
            f"{np.mean(fitted['mpd', 1.2][1]):.2f} (mpd) and "
            f"{np.mean(fitted['spectral', 1.2][1]):.2f} (spectral) for 1.2, "
            f"{np.mean(fitted['mpd', 1.5][1]):.2f} and {np.mean(fitted['spectral', 1.5][1]):.2f} "
            f"for 1.5, against exact fBm's {np.mean(fitted['exact', 1.2][1]):.2f} and "
            f"{np.mean(fitted['exact', 1.5][1]):.2f}; from β = 2 up it reads every method within "
            f"{max(off(m, 1, tuple(high)) for m in METHODS):.2f} (the largest, "
            f"{max(METHODS, key=lambda m: off(m, 1, tuple(high)))}). A user who needs fBm's "
            "correlation structure below β = 2 should take `exact`; for the spectrum alone "
            "MPD is right.", "")

    # Eq. (8), level by level: the offsets recovered from MPD's output.
    doc.add("### Eq. (8), level by level", "",
            "MPD's offset at level n is Δn = X(mid) − ½[X(left) + X(right)] over the level's "
            "segments; its variance over 400 series of 2^14 + 1 samples (400 · 2^(n−1) "
            "offsets at level n, so level 1's ratio has a sampling error of about ±7 %), "
            "divided by eq. (8):", "")
    head, rows = ["level n"], {}
    for h in (0.3, 0.5, 0.8):
        head.append(f"H = {h:g}")
        x = fbm(14, hurst=h, size=400, method="mpd", rng=70 + int(10 * h))
        n = 1 << 14
        for lv in range(1, 15):
            step = n >> (lv - 1)
            half = step >> 1
            d = x[:, half::step] - 0.5 * (x[:, : -1 : step] + x[:, step::step])
            rows.setdefault(lv, []).append(f"{np.var(d) / mpd_offset_std(lv, h) ** 2:.3f}")
    doc.table(head, [[str(lv), *v] for lv, v in rows.items()])

    # Crease ratios.
    doc.add("### Creases: lag-2 increments at odd against even positions", "",
            "The variance of X(k + 2) − X(k) over odd k divided by that over even k (400 "
            "series of 2^12 + 1 samples); stationary increments give 1. MPD's creases sit "
            "at coarse dyadic points; SRA, as Saupe publishes it, does not remove them but "
            "makes its own, since an old point has collected one offset per level and a new "
            "midpoint only one.", "")
    rows_c = []
    for h in (0.2, 0.5, 0.8):
        row = [f"{h:g}"]
        for m in METHODS:
            x = fbm(12, hurst=h, size=400, method=m, rng=21)
            d = x[:, 2:] - x[:, :-2]
            lag2 = (d[:, 1::2] ** 2).mean() / (d[:, 0::2] ** 2).mean()
            d = (x[:, 64:] - x[:, :-64])[:, ::32]  # lag 64 from multiples of 32
            lag64 = (d[:, 1::2] ** 2).mean() / (d[:, 0::2] ** 2).mean()
            row.append(f"{lag2:.2f} / {lag64:.2f}")
        rows_c.append(row)
    doc.table(["H", *(f"{m}: lag 2 / lag 64" for m in METHODS)], rows_c)
    doc.add("At lag 64 the starts are odd against even multiples of 32: the creases of "
            "both midpoint methods keep their strength at coarse scales.", "")

    # Scale σ and the seam.
    doc.add("### The scale σ, and the loop's seam", "",
            "Per-step variance over σ² h^(2H) (3000 series of 2^10 + 1 samples), free paths "
            "and loops (`periodic=True`), and for loops the RMS of the second difference "
            "across the seam over the interior's:", "")
    rows_s = []
    for beta in (1.2, 2.0, 2.8):
        h = (beta - 1) / 2
        law = 2.0 ** (-10 * 2 * h)
        row = [f"{beta:g}"]
        for m in METHODS:
            free = fbm(10, beta=beta, size=3000, method=m, rng=5)
            loop = fbm(10, beta=beta, size=3000, method=m, rng=6, periodic=True)
            sv = np.mean(np.diff(free) ** 2) / law
            lv = np.mean(np.diff(loop) ** 2) / law
            n = loop.shape[1] - 1
            seam = loop[:, 1] - 2 * loop[:, 0] + loop[:, n - 1]
            inner = loop[:, n // 4 + 1:3 * n // 4] - 2 * loop[:, n // 4:3 * n // 4 - 1] \
                + loop[:, n // 4 - 1:3 * n // 4 - 2]
            kink = math.sqrt(np.mean(seam**2) / np.mean(inner**2))
            row.append(f"{sv:.3f} / {lv:.3f} / {kink:.2f}")
        rows_s.append(row)
    doc.table(["β", *(f"{m}: free / loop / seam" for m in METHODS)], rows_s)
    doc.add("Every method's free steps are σ² h^(2H) (`spectral` had twice that before this "
            "release). The bridges (loops of mpd, sra, exact) remove the trend t·X(1), which "
            "at high β is much of a step and leaves a kink in the slope at the seam; the "
            "spectral loop has neither effect.", "",
            "Cost, from the benchmarks (`make bench`, [benchmarks.md](benchmarks.md)): MPD costs "
            "1.07× drawing its "
            "Gaussians alone at 2^22 samples in float32 (1.09× in float64 with `out=`), SRA "
            "3.6×, spectral 18×, exact 30×, and colorednoise 32×.", "")


# -------------------------------------------------------------------- finding 1
def _theta(beta: float, seed: int, *, period: float = 8.0, phase: float = 0.0,
           duration: float = 16.0, wx: float = 0.30, anchored: bool = False) -> np.ndarray:
    t = np.arange(0.0, duration, 1.0 / FPS)
    ch = NoiseChannel(beta=beta, period=period, phase=phase, seed=seed, anchored=anchored)
    return wx * ch(t)  # eq. (9)


def _finding1(doc: _Doc) -> None:
    plt = _plt()
    doc.add("## 2. Finding 1: β, period and phase", "",
            "> The larger β, the gentler the motion; the larger the period and phase, the "
            "larger the fluctuation and the leaf's range of motion.", "",
            "θX = WX · NX(t) (eq. 9) with WX = 0.3 rad, at 30 fps, one channel at a time "
            "(period 8 s, phase 0, MPD).", "")
    fig, ax = plt.subplots(figsize=(9, 3))
    t = np.arange(0.0, 16.0, 1.0 / FPS)
    for beta in (1.5, 2.0, 2.5):
        ax.plot(t, _theta(beta, 4), lw=1, label=f"β = {beta:g}")
    ax.set(xlabel="t (s)", ylabel="θX (rad)")
    ax.legend(fontsize=8, ncols=3)
    doc.figure("finding1_beta_traces.png", fig, "θX for three β, same seed.")
    rows = []
    for beta in (1.5, 2.0, 2.5):
        d = [np.sqrt(np.mean(np.diff(_theta(beta, s)) ** 2)) for s in range(60)]
        sd = [np.std(_theta(beta, s)) for s in range(60)]
        rows.append([f"{beta:g}", f"{1000 * np.mean(d):.2f}", f"{np.mean(sd):.3f}"])
    doc.table(["β", "RMS of θX's frame-to-frame change (mrad)", "std of θX (rad)"], rows)
    doc.add("Larger β, gentler motion: the frame-to-frame change falls as β grows, at "
            "similar range. Holds.", "")

    periods = np.array([2.0, 4.0, 8.0, 16.0, 32.0])
    fig, ax = plt.subplots(figsize=(5, 3.2))
    rows_p = []
    for beta in (1.5, 2.0, 2.5):
        sd = np.array([np.mean([np.std(_theta(beta, s, period=p, duration=p)) for s in
                                range(60)]) for p in periods])
        ax.loglog(periods, sd, "o-", ms=3, label=f"β = {beta:g}")
        slope = np.polyfit(np.log(periods), np.log(sd), 1)[0]
        rows_p.append([f"{beta:g}", " / ".join(f"{v:.3f}" for v in sd), f"{slope:.2f}",
                       f"{(beta - 1) / 2:.2f}"])
    ax.set(xlabel="period (s)", ylabel="std of θX over one period (rad)")
    ax.set_xticks(periods, [f"{v:g}" for v in periods], minor=False)
    ax.set_xticks([], minor=True)
    yt = [0.03, 0.05, 0.1, 0.15, 0.2]
    ax.set_yticks(yt, [f"{v:g}" for v in yt], minor=False)
    ax.set_yticks([], minor=True)
    ax.legend(fontsize=8)
    doc.figure("finding1_period.png", fig, "Standard deviation of θX against the period.")
    doc.table(["β", "std at 2 / 4 / 8 / 16 / 32 s", "log-log slope",
               "(β − 1)/2, before the limiter"], rows_p)
    doc.add("Larger period, larger fluctuation: holds, like period^((β−1)/2) until the "
            "soft limiter (tanh) compresses the largest swings.", "")

    phases = np.array([0.0, 1.0, 2.0, 4.0, 8.0, 16.0])
    loop_sd, anch_sd, anch_ex, loop_ex = [], [], [], []
    for ph in phases:
        lo = [_theta(2.0, s, period=32.0, phase=ph, duration=4.0) for s in range(150)]
        an = [_theta(2.0, s, period=32.0, phase=ph, duration=4.0, anchored=True)
              for s in range(150)]
        loop_sd.append(np.mean([np.std(v) for v in lo]))
        anch_sd.append(np.mean([np.std(v) for v in an]))
        loop_ex.append(np.mean([np.mean(np.abs(v)) for v in lo]))
        anch_ex.append(np.mean([np.mean(np.abs(v)) for v in an]))
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.plot(phases, loop_ex, "o-", ms=3, label="looping (default): mean |θX|")
    ax.plot(phases, anch_ex, "s-", ms=3, label="anchored: mean |θX|")
    ax.plot(phases, loop_sd, "o--", ms=3, label="looping: std of θX in the clip")
    ax.plot(phases, anch_sd, "s--", ms=3, label="anchored: std of θX in the clip")
    ax.set(xlabel="phase (s)", ylabel="rad (4-s clips, 150 seeds)")
    ax.legend(fontsize=7)
    doc.figure("finding1_phase.png", fig, "Mean excursion from rest and fluctuation within "
               "a 4-s clip against phase, looping and anchored channels (β = 2, period "
               "32 s).")
    doc.table(["phase (s)", *(f"{p:g}" for p in phases)], [
        ["looping: std of θX", *(f"{v:.3f}" for v in loop_sd)],
        ["looping: mean abs θX", *(f"{v:.3f}" for v in loop_ex)],
        ["anchored: mean abs θX", *(f"{v:.3f}" for v in anch_ex)],
        ["anchored: std of θX in the clip", *(f"{v:.3f}" for v in anch_sd)],
    ])
    slope = np.polyfit(np.log(phases[2:] + 2.0), np.log(anch_ex[2:]), 1)[0]
    doc.add("Larger phase, larger fluctuation: **does not hold for a looping channel**, "
            "whose phase is only a time shift (the std and the mean excursion stay within "
            "their sampling error at every phase). It holds in the paper's reading, the "
            "anchored channel (raw fBm from X(0) = 0, `anchored = true`): the mean "
            "excursion grows with the time into the path; against phase + 2 s (the clip's "
            f"middle) its log-log slope is {slope:.2f} from phase 2 s on, below H = 0.5 "
            "because the soft limiter compresses the larger excursions (the raw path's "
            "excursion follows phase^H: tested). The fluctuation within the clip does not "
            "grow, it shrinks: the limiter flattens a path that has wandered far from rest. "
            "So in the paper's reading a larger phase gives a larger offset of the leaf from "
            "rest, not a livelier leaf.", "")


# -------------------------------------------------------------------- finding 2
def _finding2(doc: _Doc) -> None:
    plt = _plt()
    from leafwind.motion.leaf import _DEFAULT_R, _DEFAULT_X, _DEFAULT_Y

    doc.add("## 3. Finding 2: three different channels", "",
            "> Giving the three channels different β, period and phase brings the motion "
            "closer to reality.", "",
            "The default channels (X: β 2.0, period 6 s, phase 0; Y: β 2.3, 8 s, 1.3 s; "
            "R: β 1.8, 5 s, 0.7 s) against three equal ones (β 2.0, period 6 s, phase 0, "
            "the same three seeds), θ = W · N with the default W. The table's statistics "
            "are means over 40 seeds per axis (its own seeds for each), 60 s each.", "")
    specs = (_DEFAULT_X, _DEFAULT_Y, _DEFAULT_R)
    w = (0.30, 0.20, 0.35)
    t = np.arange(0.0, 12.0, 1.0 / FPS)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3), sharey=True)
    stats = {}
    for ax, label, same in ((axes[0], "different β, period, phase", False),
                            (axes[1], "equal β, period, phase", True)):
        rough, corr_t = [], []
        for sp, wk, name in zip(specs, w, "XYR", strict=True):
            ch = NoiseChannel(beta=2.0 if same else sp.beta, period=6.0 if same else sp.period,
                              phase=0.0 if same else sp.phase, seed=sp.seed)
            v = wk * ch(t)
            ax.plot(t, v, lw=1, label=f"θ{name}")
            vals = [wk * NoiseChannel(beta=2.0 if same else sp.beta,
                                      period=6.0 if same else sp.period,
                                      seed=1000 * sp.seed + s)(np.arange(0, 60, 1 / FPS))
                    for s in range(40)]
            rough.append(np.mean([np.sqrt(np.mean(np.diff(x) ** 2)) / np.std(x) for x in vals]))
            corr_t.append(np.mean([_corr_time(x) for x in vals]))
        stats[label] = (rough, corr_t)
        ax.set(title=label, xlabel="t (s)")
        ax.legend(fontsize=8, ncols=3)
    axes[0].set_ylabel("rad")
    doc.figure("finding2_channels.png", fig, "The three rotations with different and with "
               "equal channel parameters.")
    rows = []
    for label, (rough, ct) in stats.items():
        rows.append([label, " / ".join(f"{r:.3f}" for r in rough),
                     " / ".join(f"{c:.2f}" for c in ct)])
    doc.table(["channels", "roughness X / Y / R (RMS frame change over std)",
               "correlation time X / Y / R (s)"], rows)
    doc.add("With equal parameters the three rotations share one roughness and one time "
            "scale, so the leaf's turns, nods and twists keep one rhythm; different "
            "parameters give each its own (the twist the liveliest, the nod the slowest), "
            "which is what the paper means by closer to reality. Realism itself is a "
            "judgement; the figures show the difference it rests on.", "")


def _corr_time(x: np.ndarray) -> float:
    """Seconds until the autocorrelation of ``x`` first falls below 1/e."""
    x = x - x.mean()
    f = np.fft.rfft(x, n=2 * x.size)
    ac = np.fft.irfft(f * np.conj(f))[: x.size]
    ac /= ac[0]
    below = np.flatnonzero(ac < 1 / math.e)
    return float(below[0] / FPS) if below.size else float(x.size / FPS)


# -------------------------------------------------------------------- finding 3
def _finding3(doc: _Doc) -> None:
    from leafwind.motion.wind import PRESETS
    from leafwind.scene import load_scene

    doc.add("## 4. Finding 3: the maxima bound the motion", "",
            "Over every wind preset, three layouts and four seeds, 20 s at 30 fps: the "
            "largest |θX|/WX, |θY|/WY, |θR|/(WR + |a|·WX) (the bound of eq. 13), |SX|/DX and "
            "|SY|/DY over all leaves and frames.", "")
    t = np.arange(0.0, 20.0, 1.0 / FPS)
    worst = np.zeros(5)
    frames = 0
    rows = []
    for layout in ({"kind": "single"}, {"kind": "twig", "pairs": 3},
                   {"kind": "canopy", "count": 120}):
        lw = np.zeros(5)
        for preset in PRESETS:
            for seed in range(4):
                sc = load_scene().with_(layout=layout, wind={"preset": preset}, seed=seed,
                                        motion=RIGID)
                m = sc.rig.motion(t)
                lv = sc.rig.leaves
                ratio = np.array([
                    np.max(np.abs(m.angles[..., 0]) / lv.wx[:, None]),
                    np.max(np.abs(m.angles[..., 1]) / lv.wy[:, None]),
                    np.max(np.abs(m.angles[..., 2]) / (lv.wr + np.abs(lv.a) * lv.wx)[:, None]),
                    np.max(np.abs(m.displacement[..., 0]) / lv.dx[:, None]),
                    np.max(np.abs(m.displacement[..., 1]) / lv.dy[:, None]),
                ])
                lw = np.maximum(lw, ratio)
                frames += m.angles.shape[0] * m.angles.shape[1]
        worst = np.maximum(worst, lw)
        rows.append([layout["kind"], *(f"{v:.4f}" for v in lw)])
    doc.table(["layout", "max θX/WX", "max θY/WY", "max θR/(WR+aWX)", "max SX/DX",
               "max SY/DY"], rows)
    doc.add(f"Over {frames:,} leaf-frames no ratio exceeds 1 (largest {worst.max():.4f}): "
            "|N| ≤ 1 by the soft limiter and the convex drive mix, so the given maxima are "
            "true bounds. Holds.", "")


# -------------------------------------------------------------------- Fig. 2
def _fig2(doc: _Doc) -> None:
    plt = _plt()
    from leafwind.scene import load_scene

    doc.add("## 5. The paper's Fig. 2: the helix angle", "",
            "> Horizontal motion without and with the helix angle: with it, the motion "
            "shows a natural damping.", "",
            "A single leaf (no gust, no sync), eq. (13) with a = 0 and with the coupling "
            "constants below (leafwind's default is 0.5), 12 seeds of 20 s each. The twist "
            "turns the lamina about its petiole, so the figure follows a point on its "
            "margin (3 cm across, 6 cm along the petiole axis). "
            "Measured: the correlation of θR with θX, the RMS swing of the lamina's "
            "normal (a unit vector), the turning rate of the lamina's X axis about the "
            "vertical, and the margin point's RMS horizontal speed over its RMS horizontal "
            "excursion (a damped motion of the same reach moves more slowly).", "")
    t = np.arange(0.0, 20.0, 1.0 / FPS)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    rows = []
    for a in (0.0, 0.25, 0.5, 1.0, 2.0):
        corr, normal, turn, speed = [], [], [], []
        for seed in range(12):
            # A single leaf reads its channels' own seeds (motion.x.seed ...), not the
            # scene's seed.
            sc = load_scene().with_(layout={"kind": "single"},
                                    wind={"gustiness": 0.0, "sync": 0.0},
                                    motion={**RIGID, "a": a, "x": {"seed": 100 + seed},
                                            "y": {"seed": 200 + seed}, "r": {"seed": 300 + seed}})
            p = sc.rig.poses(t)
            w = p.world[0]
            corr.append(np.corrcoef(p.angles[0, :, 0], p.angles[0, :, 2])[0, 1])
            n = w[:, :3, 1]
            normal.append(np.sqrt(np.sum((n - n.mean(0)) ** 2, -1).mean()))
            e = w[:, :3, 0]
            az = np.unwrap(np.arctan2(e[:, 2], e[:, 0]))
            turn.append(np.degrees(np.sqrt(np.mean(np.diff(az) ** 2))) * FPS)
            edge = (w[:, :3, :3] @ np.array([0.03, 0.0, 0.06])) + w[:, :3, 3]
            xz = edge[:, [0, 2]]
            reach = np.sqrt(np.mean(np.sum((xz - xz.mean(0)) ** 2, -1)))
            speed.append(np.sqrt(np.mean(np.sum(np.diff(xz, axis=0) ** 2, -1))) * FPS / reach)
            if seed == 0 and a in (0.0, 0.5, 2.0):
                axes[0].plot(t[:300], 100 * (xz[:300, 0] - xz[:, 0].mean()), lw=1,
                             label=f"a = {a:g}")
            if seed == 0 and a in (0.0, 2.0):
                axes[1].plot(p.angles[0, :, 0], p.angles[0, :, 2], ".", ms=1.5,
                             label=f"a = {a:g}")
        rows.append([f"{a:g}", f"{np.mean(corr):+.2f}", f"{np.mean(normal):.3f}",
                     f"{np.mean(turn):.1f}", f"{np.mean(speed):.2f}"])
    axes[0].set(xlabel="t (s)", ylabel="margin point x (cm, about its mean)",
                title="horizontal motion")
    axes[0].legend(fontsize=8)
    axes[1].set(xlabel="θX (rad)", ylabel="θR (rad)", title="twist against swing")
    axes[1].legend(fontsize=8, markerscale=6)
    doc.figure("fig2_helix.png", fig, "Left: the horizontal motion of a point on the "
               "lamina's margin for three coupling constants, same channels. Right: the "
               "twist θR against the swing θX without and with strong coupling.")
    doc.table(["a", "corr(θX, θR)", "RMS swing of the normal", "X-axis turning (°/s)",
               "margin speed / excursion (1/s)"], rows)
    doc.add("What the coupling does, measured: the twist follows the horizontal swing "
            "(their correlation rises with a), so the lamina turns its face with each swing "
            "and the leaf reads as one body turning on its stalk rather than three "
            "independent wobbles. It does not damp the motion in the usual sense: the "
            "normal's swing and the turning rate grow a little with a, and the margin moves "
            "no more slowly for its reach. The paper gives no measure for its \"natural "
            "damping\"; read as coordination between swing and twist it holds, read as "
            "reduced or faster-decaying motion it does not.", "")


# ------------------------------------------------------------------ Beaufort
_BEAUFORT = {
    0: "calm: smoke rises vertically",
    1: "light air: smoke drifts; leaves barely move",
    2: "light breeze: leaves rustle",
    3: "gentle breeze: leaves and small twigs in constant motion",
    4: "moderate breeze: small branches begin to move",
    5: "fresh breeze: small trees sway; branches of moderate size move",
    6: "strong breeze: large branches in motion",
    7: "near gale: whole trees in motion",
    8: "gale: twigs break off trees",
}


def _part_rms(sc, t: np.ndarray) -> tuple[dict[int, tuple[float, float]], float, float]:
    """RMS tip motion (m) and that over the part's length (°) per branch depth, the
    lamina tip's RMS motion relative to its twig (m), and θX's RMS (°)."""
    rig = sc.rig
    p = rig.poses(t)
    br = rig.branches
    depth = np.zeros(len(br.parent), dtype=int)
    for b in range(len(br.parent)):
        if br.parent[b] >= 0:
            depth[b] = depth[br.parent[b]] + 1
    rel = br.length[:, None, None] * p.branch[:, :, :3, 2]  # tip − base, world
    rms = np.sqrt(np.sum((rel - rel.mean(1, keepdims=True)) ** 2, -1).mean(1))
    parts = {d: (float(rms[depth == d].mean()),
                 float(np.degrees(np.mean(rms[depth == d] / br.length[depth == d]))))
             for d in range(depth.max() + 1)}
    tip = p.local[:, :, :3, :3] @ np.array([0.0, 0.0, 0.09]) + p.local[:, :, :3, 3]
    leaf = float(np.sqrt(np.sum((tip - tip.mean(1, keepdims=True)) ** 2, -1).mean()))
    ang = float(np.degrees(np.sqrt(np.mean(p.angles[..., 0] ** 2))))
    return parts, leaf, ang


def _beaufort(doc: _Doc) -> None:
    from leafwind.motion.wind import PRESETS
    from leafwind.scene import load_scene

    doc.add("## 6. The Beaufort ladder", "",
            "Each preset on a 300-leaf canopy (a 3-m tree: trunk 18 cm thick, main branches "
            "about 1.4 m, twigs 15 cm), 30 s at 15 fps: the RMS motion of each part's tip "
            "relative to its own base (it includes its parents' turning), in cm and as an "
            "angle over the part's length, the lamina tip's relative to its twig, and θX, "
            "beside the Beaufort scale's own description of the force. A part reads as "
            "moving from about 0.5° RMS (on a 3-m tree filling a 720-p frame, a trunk's "
            "top then moves about 3 px).", "")
    t = np.arange(0.0, 30.0, 1.0 / 15.0)
    base = load_scene().with_(layout={"kind": "canopy", "count": 300}, motion=RIGID)
    rows = []
    for name, (force, speed, _, _) in PRESETS.items():
        parts, leaf, ang = _part_rms(base.with_(wind={"preset": name}), t)
        cells = [f"{100 * parts[d][0]:.2f} ({parts[d][1]:.2f}°)" for d in (2, 1, 0)]
        rows.append([f"{force}", name, f"{speed:g}", f"{ang:.1f}", f"{100 * leaf:.2f}",
                     *cells, _BEAUFORT[force]])
    doc.table(["force", "preset", "m/s", "leaf θX RMS (°)", "leaf tip (cm)", "twig tip",
               "main branch tip", "trunk top", "Beaufort's description"], rows)
    doc.add("Leaves barely move at force 1 (under 2° RMS) and move constantly with their "
            "twigs at 3, while main branches and trunk stay near 0.2°; main branches pass "
            "0.5° at force 4 and 1° at 5, the trunk 1° at 6 and nearly 2° at 7, when the "
            "whole tree moves. Before this release the ladder disagreed: the trunk's top "
            "moved 5 cm (1°) at the gentle breeze, the whole tree swaying at force 3, and "
            "only 2.2× more in a gale, since every part's sway scaled with the same "
            "saturating f(v). The fix gives each part an onset speed that grows with its "
            "thickness (`leafwind.motion.wind.onset_speed`), below which its sway grows "
            "like v², as drag does. Twigs of 4 mm and less are unchanged from the gentle "
            "breeze up. Leaves in a gale (10° RMS) move less than \"twigs break off\" "
            "suggests: the paper's model bounds them by W, which the wind scales by at "
            "most 1.6.", "")


# ---------------------------------------------------------------- literature
#: Spectral slopes β of measured tree sway: 160 one-hour samples (displacement 41, strain
#: 85, inclination 34) of the tree-motion data synthesis of Jackson et al. (2021), as
#: published with its code (github.com/TobyDJackson/Tree_motion_data_synthesis, in the
#: repository's history), fitted by :func:`tree_sway_slope`; percentiles 10/25/50/75/90.
#: ``python tools/tree_motion_slopes.py CLONE`` recomputes them.
_MEASURED_SLOPES = (1.09, 2.20, 2.82, 3.30, 3.83)


def tree_sway_slope(x: np.ndarray, fs: float) -> float:
    """β of a horizontal motion ``x`` (N, 2) sampled at ``fs`` Hz, as Jackson et al.
    (2021) fit it: resampled to 4 Hz, projected on its main axis, Welch's PSD, and minus
    the least-squares slope of log PSD against log f over 0.05-2 Hz."""
    from fractions import Fraction

    from scipy import signal

    x = np.asarray(x, dtype=np.float64)
    x = x[np.all(np.isfinite(x), axis=1)]
    ratio = Fraction(4, 1) / Fraction(fs).limit_denominator(100)
    if ratio != 1:
        x = signal.resample_poly(x, ratio.numerator, ratio.denominator, axis=0)
    x = x - x.mean(0)
    _, vecs = np.linalg.eigh(np.cov(x.T))
    main = x @ vecs[:, -1]
    f, p = signal.welch(main, fs=4.0, nperseg=max(256, main.size // 4))
    band = (f >= 0.05) & (f <= 2.0) & (p > 0)
    return float(-np.polyfit(np.log(f[band]), np.log(p[band]), 1)[0])


def _literature(doc: _Doc) -> None:
    from leafwind.motion import ChannelSpec
    from leafwind.motion.layouts import canopy
    from leafwind.motion.wind import Wind, build_rig

    doc.add("## 7. Measured tree motion beside leafwind's", "",
            "Jackson et al. (\"The motion of trees in the wind: a data synthesis\", "
            "Biogeosciences 18, 4059-4072, 2021) find the two most descriptive features of "
            "measured tree motion to be the fundamental frequency (strongly related to tree "
            "height) and the slope of the sway's power spectrum, and that the slope stays "
            "constant from medium to high wind speeds. Their one-hour samples, published "
            "with their code, give the measured slopes below (160 samples of displacement, "
            "strain and inclination from trees in forests and in the open; fitted as their "
            "code does: 4 Hz, the main horizontal axis, Welch's PSD, a straight line in "
            "log-log over 0.05-2 Hz; `tools/tree_motion_slopes.py` recomputes them).", "",
            "Beside them, leafwind's trunk top by the same estimator, one hour at 4 Hz of a "
            "3-m canopy, 3 seeds per preset. An hour needs care: leafwind's channels loop "
            "(the branch sway after 12 s in the gentle breeze, the gust after 32 s), and a "
            "loop's spectrum is a comb of lines whose fitted slope means nothing, so the "
            "sway channel is given a 4096-s period and the gust is left out: this measures "
            "the sway model's spectrum, not a clip's. (That the default repeats within a "
            "minute is itself a difference from a real tree, invisible in a clip shorter "
            "than the loop.)", "")
    t = np.arange(0.0, 3600.0, 0.25)
    layout = canopy(40, rng=0)
    rows: list[list[str]] = []
    means: list[float] = []
    for name in ("gentle-breeze", "fresh-breeze", "near-gale", "gale"):
        slopes = []
        for seed in range(3):
            rig = build_rig(layout, wind=Wind.preset(name, gustiness=0.0, seed=seed),
                            rng=seed, branch_channel=ChannelSpec(beta=2.6, period=4096.0,
                                                                 seed=11 + seed))
            br = rig.branches
            m = br.poses(t)[0]
            top = m[:, :3, 3] + br.length[0] * m[:, :3, 2]
            slopes.append(tree_sway_slope(top[:, [0, 2]], 4.0))
        rows.append([f"leafwind, {name}", _mean_sd(np.array(slopes))])
        means.append(float(np.mean(slopes)))
    q = _MEASURED_SLOPES
    rows.append(["measured trees (Jackson et al. 2021 data)",
                 f"median {q[2]:.2f}, quartiles {q[1]:.2f}-{q[3]:.2f}, "
                 f"10-90 % {q[0]:.2f}-{q[4]:.2f}"])
    doc.table(["motion", "spectral slope β over 0.05-2 Hz"], rows)
    inside = q[1] <= min(means) and max(means) <= q[3]
    doc.add(f"leafwind's sway slope, {max(means):.2f} in the gentle breeze to "
            f"{min(means):.2f} in a gale, lies "
            + ("inside" if inside else "partly outside")
            + f" the measured interquartile range and below its median of {q[2]:.2f}: "
            "leafwind's trunk sways rougher than a typical measured tree, and it gets "
            "rougher with the wind (the presets lower the channels' β with turbulence), "
            "where Jackson et al. find the slope constant from medium to high winds. It "
            "also lacks the resonance: measured sway has a spectral peak at the fundamental "
            "frequency, leafwind's a plain power law, since its sway is 1/f^β noise and not "
            "a resonator, a known limit of noise-based animation. These disagreements are "
            "recorded, not fixed here: a branch channel nearer β = 3, kept out of the "
            "turbulence's reach, would follow the measurements more closely.", "")


# ------------------------------------------------------------------------ main
_SECTIONS: tuple[Callable[[_Doc], object], ...] = (
    _methods, _finding1, _finding2, _finding3, _fig2, _beaufort, _literature)


def reproduce(out_dir: str | Path = "docs", *, progress: bool = True) -> Path:
    """Write ``out_dir/reproduction.md`` and its figures in ``out_dir/reproduction/``;
    return the document's path. Deterministic: fixed seeds throughout."""
    from leafwind._io import check_outputs, write_files_atomic

    out = Path(out_dir)
    check_outputs(out / "reproduction.md", out / "reproduction" / "x.png")
    doc = _Doc(folder=out / "reproduction")
    doc.add("# Reproduction: the paper's findings and the noise methods, measured", "",
            "Generated by `make reproduce` (`python -m leafwind.reproduce`); do not edit by "
            "hand. Every figure comes from fixed seeds. The method is in "
            "[method.md](method.md); the paper's findings are its Section 3.", "")
    for i, section in enumerate(_SECTIONS):
        if progress:
            print(f"[{i + 1}/{len(_SECTIONS)}] {section.__name__.strip('_')}", file=sys.stderr)
        section(doc)
    # The document and its figures as one set: all of them, or the older ones untouched.
    path = out / "reproduction.md"
    files: dict[Path, bytes] = {path: ("\n".join(doc.lines).rstrip() + "\n").encode()}
    files.update({doc.folder / name: png for name, png in doc.figures.items()})
    write_files_atomic(files)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m leafwind.reproduce",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", nargs="?", default="docs",
                        help="folder for reproduction.md and reproduction/ (default: docs)")
    args = parser.parse_args(argv)
    from leafwind._signals import terminate_as_interrupt
    from leafwind.errors import LeafwindError

    try:
        with terminate_as_interrupt():
            path = reproduce(args.out_dir)
    except LeafwindError as exc:
        print(f"leafwind.reproduce: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("leafwind.reproduce: interrupted; nothing written", file=sys.stderr)
        return 130
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
