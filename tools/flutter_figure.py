"""Draw docs/flutter.png: the lamina rotation's spectrum with and without flutter + bend,
and the wind-speed factors of the flutter and the curl (docs/method.md, "Flutter and bend").

Run from the repository root: ``.venv/bin/python tools/flutter_figure.py [OUT.png]``. The
spectra are those the test of the 2-8 Hz band measures (tests/motion/test_flutter.py):
Welch PSD of the lamina's X axis and normal, taken from ``Poses.world``.
"""

from __future__ import annotations

import sys

import matplotlib
import numpy as np
from scipy.signal import welch

from leafwind.motion.flutter import flutter_factor, reconfiguration
from leafwind.scene import Scene

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # after the backend is chosen

FPS = 60.0
RIGID = {"flutter": 0.0, "bend": 0.0}


def rotation_psd(sc: Scene, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies and the median over leaves of the rotation's PSD (summed over the six
    direction cosines of the lamina's X axis and normal)."""
    r = sc.poses(t).world[:, :, :3, :3]
    sig = np.concatenate([r[..., :, 0], r[..., :, 1]], -1)
    f, p = welch(sig, fs=FPS, nperseg=256, axis=1)
    return f, np.median(p.sum(-1), 0)


def main(out: str) -> None:
    t = np.arange(0.0, 16.0, 1.0 / FPS)
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4))
    for ax, preset in zip(axes[:2], ("light-air", "gale"), strict=True):
        base = Scene.default().with_(layout={"kind": "canopy", "count": 30},
                                     wind={"preset": preset}, seed=4)
        for sc, style, label in ((base, "-", "flutter + bend"),
                                 (base.with_(motion=RIGID), "--", "rigid (eqs. 9-13)")):
            f, p = rotation_psd(sc, t)
            ax.loglog(f[1:], p[1:], style, label=label)
        ax.axvspan(2, 8, color="0.9")
        ax.set_title(f"{preset}: lamina rotation PSD (median of 30 leaves)", fontsize=9)
        ax.set_xlabel("Hz")
        ax.legend(fontsize=8)
    v = np.linspace(0.0, 25.0, 200)
    axes[2].plot(v, [flutter_factor(x) for x in v], label="flutter φ(v)")
    axes[2].plot(v, [reconfiguration(x) for x in v], label="curl r(v)")
    axes[2].set_xlabel("wind speed (m/s)")
    axes[2].set_title("amplitude factors", fontsize=9)
    axes[2].legend(fontsize=8)
    axes[2].grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=90)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "docs/flutter.png")
