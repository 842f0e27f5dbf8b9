"""Figures as PNG bytes (matplotlib, Agg backend), imported only when a plot is asked for."""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from leafwind._io import write_bytes_atomic
from leafwind.errors import ExportError

__all__ = ["check_png_path", "figure_png", "noise_figure", "wind_figure"]

#: Points drawn per series line (every k-th sample beyond it).
_MAX_LINE_POINTS = 8192


def check_png_path(path: str | os.PathLike[str], name: str = "plot") -> Path:
    p = Path(path)
    if p.suffix.lower() != ".png":
        raise ExportError(param=name, value=str(path), allowed="a .png file")
    return p


def _pyplot():
    try:
        import matplotlib
    except ImportError as exc:  # pragma: no cover - a core dependency
        raise ExportError("plots need matplotlib: pip install matplotlib") from exc
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def figure_png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    _pyplot().close(fig)
    return buf.getvalue()


def noise_figure(
    x: np.ndarray, *, beta_target: float, method: str, fs: float = 1.0,
    max_series: int = 6,
) -> bytes:
    """Series (left) and their log–log Welch PSD with fitted and target slopes (right).

    Parameters
    ----------
    x : ndarray of shape (count, N)
    beta_target : float
        The β the noise was generated with (the dashed target line).
    """
    from leafwind.noise import psd, spectral_exponent

    plt = _pyplot()
    x2 = np.atleast_2d(x)
    f, p = psd(x2, fs)
    mean_p = p.mean(axis=0)
    fitted = np.atleast_1d(spectral_exponent(x2, fs))
    b = float(fitted.mean())
    lo, hi = 4 * f[0], fs / 8
    sel = (f >= lo) & (f <= hi)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    # A line of more points than the figure has pixels draws the same picture slower.
    stride = max(1, -(-x2.shape[-1] // _MAX_LINE_POINTS))
    t = np.linspace(0.0, 1.0, x2.shape[-1])[::stride]
    for row in x2[:max_series]:
        ax1.plot(t, row[::stride], lw=0.7)
    ax1.set_xlabel("t")
    ax1.set_ylabel("X(t)")
    ax1.set_title(f"{method}: {min(len(x2), max_series)} of {len(x2)} series")
    ax2.loglog(f, mean_p, color="0.3", lw=0.8, label="mean Welch PSD")
    # Anchor both lines at the geometric centre of the fitted band.
    fc = np.sqrt(lo * hi)
    pc = float(np.exp(np.interp(np.log(fc), np.log(f), np.log(mean_p))))
    fb = f[sel]
    ax2.loglog(fb, pc * (fb / fc) ** (-b), color="tab:red", lw=2,
               label=f"fitted β = {b:.3f} ± {fitted.std():.3f}")
    ax2.loglog(fb, pc * (fb / fc) ** (-beta_target), "k--", lw=1,
               label=f"target β = {beta_target:g}")
    ax2.set_xlabel("frequency")
    ax2.set_ylabel("PSD")
    ax2.legend(loc="lower left")
    ax2.set_title("log–log power spectral density")
    fig.tight_layout()
    return figure_png(fig)


#: Grid of the wind map, cells a side.
_WIND_MAP_CELLS = 160


def wind_figure(scene, arrays: dict, *, time: float | None = None) -> bytes:
    """The gust field of ``scene`` (:meth:`Scene.wind_field`): a top view of its X input
    over the ground at one ``time`` (default: mid-clip), with the leaves, the sample
    points and the wind's direction (left), and the X, Y, R inputs at the points over
    ``arrays["times"]`` (right; ``arrays`` as ``leafwind wind`` writes them)."""
    plt = _pyplot()
    times, pts, gust = arrays["times"], arrays["points"], arrays["gust"]
    t0 = float(times[times.size // 2]) if time is None and times.size else float(time or 0.0)
    wind = scene.wind
    leaves = scene.layout.leaf_rest[:, :3, 3][:, [0, 2]]
    both = np.concatenate([leaves, pts])
    lo, hi = both.min(axis=0), both.max(axis=0)
    length = wind.correlation_length
    pad = max(0.25 * float(np.max(hi - lo)), 2.0 * length if np.isfinite(length) else 0.0, 2.0)
    centre = (lo + hi) / 2
    half = float(np.max(hi - lo)) / 2 + pad
    xs = centre[0] + np.linspace(-half, half, _WIND_MAP_CELLS)
    zs = centre[1] + np.linspace(-half, half, _WIND_MAP_CELLS)
    gx, gz = np.meshgrid(xs, zs)
    grid = np.stack([gx.ravel(), gz.ravel()], -1)
    field = scene.wind_field(grid, np.array([t0]))[:, 0, 0].reshape(gx.shape)
    g = max(wind.gustiness, 1e-12)
    fig = plt.figure(figsize=(12, 5.2))
    gs = fig.add_gridspec(3, 2, width_ratios=(1.0, 1.25))
    ax = fig.add_subplot(gs[:, 0])
    im = ax.imshow(field, origin="lower", extent=(xs[0], xs[-1], zs[0], zs[-1]),
                   cmap="RdBu_r", vmin=-g, vmax=g, interpolation="bilinear")
    ax.plot(leaves[:, 0], leaves[:, 1], ".", color="0.15", ms=1.5, alpha=0.5,
            label="leaves")
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (x, z) in enumerate(pts):
        ax.plot(x, z, "o", mfc="none", mec=colours[i % len(colours)], mew=2, ms=9)
        ax.annotate(str(i), (x, z), textcoords="offset points", xytext=(6, 6),
                    color=colours[i % len(colours)], weight="bold")
    d = wind.unit_direction
    ax.annotate("", xy=(xs[0] + 0.1 * 2 * half + 0.12 * 2 * half * d[0],
                        zs[-1] - 0.1 * 2 * half + 0.12 * 2 * half * d[2]),
                xytext=(xs[0] + 0.1 * 2 * half, zs[-1] - 0.1 * 2 * half),
                arrowprops={"arrowstyle": "->", "lw": 2.5, "color": "k"})
    ax.text(xs[0] + 0.04 * 2 * half, zs[-1] - 0.2 * 2 * half,
            f"wind {wind.speed:g} m/s", fontsize=9)
    ax.invert_yaxis()  # seen from above: +x right, +z down (right-handed, +Y up)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_title(f"gust input to NX at t = {t0:.2f} s, top view "
                 f"(L = {length:.3g} m)", fontsize=10)
    fig.colorbar(im, ax=ax, shrink=0.8, label="gustiness × gust")
    for k, name in enumerate(("NX", "NY", "NR")):
        a = fig.add_subplot(gs[k, 1])
        for i in range(len(pts)):
            a.plot(times, gust[i, :, k], lw=0.9, color=colours[i % len(colours)],
                   label=f"{i}: ({pts[i, 0]:g}, {pts[i, 1]:g})")
        a.axvline(t0, color="0.6", lw=0.8, ls=":")
        a.set_ylim(-1.05 * g, 1.05 * g)
        a.set_ylabel(f"gust → {name}")
        if k < 2:
            a.tick_params(labelbottom=False)
        if k == 0 and len(pts) <= 8:
            a.legend(fontsize=7, loc="upper right", ncol=min(4, len(pts)))
    a.set_xlabel("t (s)")
    fig.tight_layout()
    return figure_png(fig)


def save_png(path: str | os.PathLike[str], png: bytes) -> Path:
    return write_bytes_atomic(check_png_path(path), png)
