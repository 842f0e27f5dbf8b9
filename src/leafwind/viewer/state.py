"""The viewer's state without a window: settings edits, the playback clock, the scene
worker thread and the channel probe. Pure Python + numpy, so it is tested headless.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import ValidationError

from leafwind.errors import ConfigError, LeafwindError
from leafwind.scene.config import SceneConfig, config_error

__all__ = ["PARAMS", "Clock", "Param", "Probe", "SceneWorker", "effective", "with_value"]


@dataclass(frozen=True)
class Param:
    """One slider of the panel: its TOML key path, label, range and format."""

    path: str
    label: str
    lo: float
    hi: float
    fmt: str = "%.3f"
    integer: bool = False


AXIS_NAMES = {"x": "X", "y": "Y", "r": "R"}

#: The panel's sliders, in order, grouped by their first path component.
PARAMS: tuple[Param, ...] = (
    Param("wind.azimuth", "direction (deg)", -180.0, 180.0, "%.0f"),
    Param("wind.speed", "speed (m/s)", 0.0, 25.0, "%.1f"),
    Param("wind.gustiness", "gustiness", 0.0, 1.0, "%.2f"),
    Param("wind.sync", "sync", 0.0, 1.0, "%.2f"),
    Param("wind.gust_length", "gust length (m)", 0.5, 60.0, "%.1f"),
    *(p for ax in "xyr" for p in (
        Param(f"motion.{ax}.beta", f"beta {AXIS_NAMES[ax]}", 1.05, 2.95, "%.2f"),
        Param(f"motion.{ax}.period", f"period {AXIS_NAMES[ax]} (s)", 0.5, 30.0, "%.1f"),
        Param(f"motion.{ax}.phase", f"phase {AXIS_NAMES[ax]} (s)", 0.0, 30.0, "%.2f"),
        Param(f"motion.{ax}.seed", f"seed {AXIS_NAMES[ax]}", 0, 1000, "%d", integer=True),
    )),
    Param("motion.wx", "WX (rad)", 0.0, 1.5, "%.3f"),
    Param("motion.wy", "WY (rad)", 0.0, 1.5, "%.3f"),
    Param("motion.wr", "WR (rad)", 0.0, 1.5, "%.3f"),
    Param("motion.dx", "DX (m)", 0.0, 0.05, "%.4f"),
    Param("motion.dy", "DY (m)", 0.0, 0.05, "%.4f"),
    Param("motion.a", "a (helix)", -2.0, 2.0, "%.2f"),
    Param("motion.flutter", "flutter", 0.0, 2.0, "%.2f"),
    Param("motion.bend", "bend", 0.0, 2.0, "%.2f"),
    Param("layout.count", "leaves (canopy, each tree)", 1, 20000, "%d", integer=True),
    Param("layout.pairs", "pairs per twig", 1, 10, "%d", integer=True),
    Param("seed", "scene seed", 0, 1000, "%d", integer=True),
)


def _dump(cfg: SceneConfig) -> dict[str, Any]:
    return cfg.model_dump(exclude_unset=False)


def _validate(data: dict[str, Any], keep_camera: bool) -> SceneConfig:
    try:
        cfg = SceneConfig.model_validate(data)
    except ValidationError as exc:
        raise config_error(exc) from None
    return cfg


def with_value(cfg: SceneConfig, path: str, value: Any) -> SceneConfig:
    """A copy of ``cfg`` with the key ``path`` (e.g. ``motion.x.beta``) set to ``value``.

    ``wind.azimuth`` (degrees, 0 = +X, 90 = +Z) sets ``wind.direction``;
    ``wind.preset`` clears the speed, gustiness and turbulence overrides so the preset's
    apply. Raises :class:`ConfigError` naming the key when the value is not allowed.
    """
    data = _dump(cfg)
    keys = path.split(".")
    if path == "wind.azimuth":
        try:
            a = math.radians(float(value))
        except (TypeError, ValueError):
            raise ConfigError(param=path, value=value, allowed="a valid number") from None
        if not math.isfinite(a):
            raise ConfigError(param=path, value=value, allowed="a finite number")
        keys, value = ["wind", "direction"], (math.cos(a), 0.0, math.sin(a))
    elif path == "wind.preset":
        for k in ("speed", "gustiness", "turbulence"):
            data["wind"][k] = None
    node = data
    for i, k in enumerate(keys):
        last = i == len(keys) - 1
        if k not in node:
            raise _unknown(keys[:i], k, node)
        if not last and not isinstance(node[k], dict):
            raise _unknown(keys[:i + 1], keys[i + 1], node[k])
        if not last:
            node = node[k]
    node[keys[-1]] = value
    new = _validate(data, True)
    # Keep "camera is set" as it was (the renderer frames the scene when it is not).
    if "camera" not in cfg.model_fields_set:
        fields = set(new.model_fields_set) - {"camera"}
        new = SceneConfig.model_construct(_fields_set=fields, **dict(new))
    return new


def _unknown(parent: list[str], key: str, node: Any) -> ConfigError:
    """``a.b.key: unknown key; did you mean 'a.b.kee'?``, as the scene files say it."""
    import difflib

    path = ".".join([*parent, key]) or "(top level)"
    if not isinstance(node, dict):
        return ConfigError(f"unknown key ({'.'.join(parent)} is a value, not a table)",
                           param=path)
    known = [k for k in node if k != "direction" or parent != ["wind"]]
    if parent == ["wind"]:
        known = ["azimuth", "direction", *known]
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    if close:
        return ConfigError(f"unknown key; did you mean {'.'.join([*parent, close[0]])!r}?",
                           param=path)
    return ConfigError(f"unknown key; allowed keys: {', '.join(known)}", param=path)


def effective(cfg: SceneConfig, path: str) -> float:
    """The value a key has in effect: the file's, or the preset's / species' default."""
    from leafwind.motion import PRESETS, LeafMotionParams

    if path == "wind.azimuth":
        d = cfg.wind.direction
        return math.degrees(math.atan2(d[2], d[0]))
    if path == "layout.count" and cfg.layout.count is None:
        from leafwind.scene.budget import leaf_count

        c = cfg.layout
        trees = 1 if c.kind != "grove" else (
            len(c.positions) if c.positions is not None else (c.trees or 5))
        return leaf_count(cfg) // trees  # a canopy's 1, a tree's preset leaves
    keys = path.split(".")
    node: Any = cfg
    for k in keys:
        node = getattr(node, k)
    if node is not None:
        return node
    if path == "wind.gust_length":  # unset: what the preset's (or the set) speed gives
        from leafwind.motion import Wind

        return min(Wind(speed=effective(cfg, "wind.speed")).correlation_length, 1e6)
    if keys[0] == "wind":
        from leafwind.motion.wind import ALIASES

        preset = PRESETS[ALIASES.get(cfg.wind.preset, cfg.wind.preset)]
        return {"speed": preset[1], "gustiness": preset[2], "turbulence": preset[3]}[keys[1]]
    base: Any = LeafMotionParams()
    for k in keys[1:]:
        base = getattr(base, k)
    return base


class Clock:
    """Playback time: play/pause, step, scrub and speed. ``t`` is scene seconds."""

    SPEEDS = (0.0625, 0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0)

    def __init__(self, fps: float = 30.0) -> None:
        self.t = 0.0
        self.playing = True
        self.speed = 1.0
        self.fps = float(fps)

    def advance(self, dt: float) -> float:
        """Move on by ``dt`` wall seconds (when playing); returns the new time."""
        if self.playing:
            self.t += max(0.0, float(dt)) * self.speed
        return self.t

    def toggle(self) -> None:
        self.playing = not self.playing

    def step(self, frames: int = 1) -> None:
        """Pause and move ``frames`` frames (1/fps each; negative goes back)."""
        self.playing = False
        self.t = max(0.0, self.t + frames / self.fps)

    def scrub(self, seconds: float) -> None:
        self.t = max(0.0, self.t + float(seconds))

    def seek(self, t: float) -> None:
        self.t = max(0.0, float(t))

    def faster(self, up: bool) -> None:
        i = min(range(len(self.SPEEDS)), key=lambda k: abs(self.SPEEDS[k] - self.speed))
        self.speed = self.SPEEDS[min(max(i + (1 if up else -1), 0), len(self.SPEEDS) - 1)]


class Probe:
    """Leaf 0's three channel values (NX, NY, NR) over time, and each channel's spectrum.

    Built once per scene (on the worker) so the frame loop's cost does not grow with the
    number of leaves. :meth:`window` is the frame loop's plot: samples on a fixed time grid
    kept in a sliding buffer, computed a block ahead (one noise read per block of
    ``ahead`` grid steps, not per frame), blended to the frame's exact times.
    """

    def __init__(self, scene: Any, *, window: float = 5.0, samples: int = 200,
                 ahead: int = 96) -> None:
        from leafwind.noise import psd

        self.drives = []
        self.spectra: list[tuple[NDArray, NDArray]] = []
        for d in scene.rig.leaves.drives:
            self.drives.append(d.take([0]))
            ch = d.bank[int(d.index[0])]
            tab = np.tile(ch.table, 4)  # the table loops: four periods for Welch's segments
            f, p = psd(tab, fs=ch.samples_per_second, nperseg=min(tab.size, 1024))
            keep = f > 0
            self.spectra.append((f[keep], p[keep]))
        self._log_spectra = [np.log10(np.maximum(p, 1e-30)).astype(np.float32)
                             for _, p in self.spectra]
        self.span = float(window)
        self.samples = int(samples)
        self.ahead = max(1, int(ahead))
        self._h = self.span / (self.samples - 1)  # the grid step
        self._k0 = 0  # grid index of the buffer's first column
        self._buf = np.zeros((3, 0))

    def values(self, t: float, *, window: float = 5.0, samples: int = 200) -> NDArray:
        """``(3, samples)`` float32 values over ``[t − window, t]`` (read exactly)."""
        times = np.linspace(t - window, t, samples)
        return np.stack([d(times)[0] for d in self.drives]).astype(np.float32)

    def _grid(self, k_from: int, k_to: int) -> NDArray:
        times = np.arange(k_from, k_to) * self._h
        return np.stack([d(times)[0] for d in self.drives])

    def window(self, t: float) -> NDArray:
        """``values(t)`` for the frame loop: ``(3, samples)`` float32 over
        ``[t − window, t]``, linear between grid samples ``window / (samples − 1)`` apart.

        Playing forward reads only the new grid samples, a block at a time; a jump back
        or beyond the buffer (seek, scrub, step back) reads the window afresh.
        """
        u = (float(t) - self.span) / self._h
        ka = math.floor(u)
        frac = u - ka
        need = ka + self.samples + 1  # one past the last grid index the blend reads
        end = self._k0 + self._buf.shape[1]
        if ka < self._k0 or ka > end:  # a jump: start the buffer afresh
            self._k0, self._buf = ka, self._grid(ka, need + self.ahead)
        elif need > end:  # playing on: append the next block, drop what slid out
            new = self._grid(end, need + self.ahead)
            self._buf = np.concatenate([self._buf[:, ka - self._k0:], new], axis=1)
            self._k0 = ka
        i = ka - self._k0
        a = self._buf[:, i:i + self.samples]
        b = self._buf[:, i + 1:i + 1 + self.samples]
        return (a + frac * (b - a)).astype(np.float32)

    def log_spectra(self) -> list[NDArray]:
        """log10 power of each channel, float32 (for a small plot); computed once."""
        return self._log_spectra


@dataclass
class Built:
    """What the worker hands back: a scene ready to upload, or the error it raised."""

    config: SceneConfig
    scene: Any = None
    probe: Probe | None = None
    error: str | None = None
    fade: bool = True


class SceneWorker:
    """Builds scenes (noise tables, rig, probe) on a thread, so the window never stalls.

    ``submit`` replaces any build still waiting: while a slider is dragged only the
    newest settings are built. ``poll`` returns the newest finished build, or None.
    """

    def __init__(self, base_dir: Path | None = None) -> None:
        self.base_dir = base_dir
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._pending: tuple[SceneConfig, bool] | None = None
        self._done: Built | None = None
        self._busy = False
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="leafwind-scene", daemon=True)
        self._thread.start()

    def submit(self, cfg: SceneConfig, *, fade: bool = True) -> None:
        with self._wake:
            self._pending = (cfg, fade)
            self._wake.notify()

    @property
    def busy(self) -> bool:
        with self._lock:
            return self._busy or self._pending is not None

    def poll(self) -> Built | None:
        with self._lock:
            done, self._done = self._done, None
        return done

    def wait(self, timeout: float = 30.0) -> Built | None:
        """Block until the queue is empty and return the last build (tests, scripts)."""
        import time

        end = time.monotonic() + timeout
        while self.busy and time.monotonic() < end:
            time.sleep(0.005)
        return self.poll()

    def close(self) -> None:
        with self._wake:
            self._stop = True
            self._wake.notify()
        self._thread.join(timeout=5)

    def _run(self) -> None:
        from leafwind.scene import Scene

        while True:
            with self._wake:
                while self._pending is None and not self._stop:
                    self._wake.wait()
                if self._stop:
                    return
                (cfg, fade), self._pending = self._pending, None
                self._busy = True
            out = Built(cfg, fade=fade)
            try:
                scene = Scene(cfg, base_dir=self.base_dir)
                scene.rig  # noqa: B018 - the noise tables and the rig are built here
                scene.leaf_spec  # noqa: B018
                out.scene, out.probe = scene, Probe(scene)
            except LeafwindError as exc:
                out.error = " ".join(str(exc).split())
            with self._lock:
                self._done = out
                self._busy = False
