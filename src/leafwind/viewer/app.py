"""The ``leafwind view`` window: the renderer's look in real time, the wind under the
user's hands (moderngl-window + glfw, Dear ImGui through imgui-bundle).

:class:`ViewerCore` holds everything but the window (renderer, clock, settings, worker,
probe, saving), so the benchmark drives it headless; :func:`run_viewer` opens the window
and runs the loop.
"""

from __future__ import annotations

import io
import json
import math
import os
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from leafwind.errors import LeafwindError, RenderError
from leafwind.motion.layouts import LAYOUTS
from leafwind.viewer.state import PARAMS, Clock, Probe, SceneWorker, effective, with_value

__all__ = ["HELP", "Action", "ViewerCore", "check_actions", "check_video_path", "parse_action",
           "run_viewer"]

#: The on-screen help: key → what it does.
HELP: tuple[tuple[str, str], ...] = (
    ("Space", "play / pause"),
    (". ,", "step a frame fwd / back"),
    ("<- ->", "scrub 0.5 s (Shift: 5 s)"),
    ("Home", "back to t = 0"),
    ("[ ]", "speed / 2, x 2"),
    ("Up Down", "wind speed +- 0.5 m/s"),
    ("drag L", "orbit"),
    ("drag R", "pan (or Shift+L)"),
    ("wheel", "zoom"),
    ("C", "reset camera"),
    ("Ctrl+S", "save settings (TOML)"),
    ("P", "screenshot (PNG)"),
    ("V", "render video / cancel"),
    ("H F1", "hide / show keys"),
    ("Esc Q", "quit"),
)

_LAYOUTS = LAYOUTS  # the one list of layouts
_MISSING = object()
_FADE_SECONDS = 0.4
_WINDOW_PNG = "leafwind-view-window.png"


@dataclass(frozen=True)
class Action:
    """A scripted step: at scene time ``t`` do ``name`` (with ``arg``)."""

    t: float
    name: str
    arg: str = ""


_ACTIONS = ("screenshot", "window", "save", "set", "video", "pause", "play", "quit")


def parse_action(text: str) -> Action:
    """``"1.5:screenshot=a.png"`` → ``Action(1.5, "screenshot", "a.png")``."""
    t, sep, rest = text.partition(":")
    name, _, arg = rest.partition("=")
    try:
        tt = float(t)
    except ValueError:
        tt = math.nan
    if not sep or not math.isfinite(tt) or tt < 0 or name not in _ACTIONS:
        raise LeafwindError(param="action", value=text,
                            allowed=f"TIME:ACTION[=ARG] with TIME ≥ 0 and ACTION one of "
                                    f"{', '.join(_ACTIONS)}")
    return Action(tt, name, arg)


def _text(a: Action) -> str:
    return f"{a.t:g}:{a.name}" + (f"={a.arg}" if a.arg else "")


def check_video_path(path: str | os.PathLike[str]) -> None:
    """Raise :class:`LeafwindError` unless ``leafwind render`` could write ``path``."""
    from leafwind._io import check_writable as check_output_path
    from leafwind.export.video import output_format

    if output_format(path) != "frames":
        check_output_path(path, error=LeafwindError)


def check_actions(actions: list[Action] | tuple[Action, ...], *,
                  save_to: str | os.PathLike[str], config: Any = None) -> None:
    """Check, before the window opens, every path the viewer may write and every scripted
    action: ``save_to`` (and so the screenshots beside it), each action's file, and each
    ``set=key.path=value`` against ``config`` (applied in order, as the script will), with
    the scene files' key-path messages. Raises :class:`LeafwindError` with
    ``param="actions"``, naming the action."""
    from leafwind._io import check_writable as check_output_path

    check_output_path(save_to, error=LeafwindError)
    cfg = config
    for a in sorted(actions, key=lambda a: a.t):
        try:
            if a.name in ("screenshot", "window", "save") and a.arg:
                check_output_path(a.arg, error=LeafwindError)
            elif a.name == "window":
                check_output_path(_WINDOW_PNG, error=LeafwindError)
            elif a.name == "video":
                check_video_path(a.arg or Path(save_to).with_suffix(".mp4"))
            elif a.name in ("pause", "play", "quit") and a.arg:
                raise LeafwindError(f"{a.name} takes no argument, got {a.arg!r}")
            elif a.name == "set":
                key, eq, value = a.arg.partition("=")
                if not key or not eq:
                    raise LeafwindError("set needs key.path=value, e.g. set=motion.wx=0.3")
                if cfg is not None:
                    cfg = with_value(cfg, key, _number(value))
        except LeafwindError as exc:
            raise type(exc)(f"{_text(a)!r}: {exc}", param="actions") from None


@dataclass
class VideoJob:
    path: Path
    proc: subprocess.Popen
    done: int = 0
    total: int = 0
    error: str = ""
    toml: Path | None = None
    thread: threading.Thread | None = field(default=None, repr=False)


class ViewerCore:
    """The viewer without its window.

    Parameters
    ----------
    scene : leafwind.scene.Scene
    ctx : moderngl.Context
        The window's context (or a standalone one, headless).
    size : (int, int)
    quality : {"draft", "normal", "high"}
        As ``leafwind render --quality``.
    motion : {"gpu", "cpu"}
    save_to : path
        Where Ctrl+S writes the scene TOML; screenshots and videos go beside it.
    """

    def __init__(self, scene: Any, ctx: Any, *, size: tuple[int, int] = (960, 540),
                 quality: str = "normal", motion: str = "gpu",
                 save_to: str | os.PathLike[str] = "leafwind-view.toml") -> None:
        from leafwind.render import Renderer
        from leafwind.render.job import QUALITY

        if quality not in QUALITY:
            raise RenderError(param="quality", value=quality,
                              allowed="one of " + ", ".join(map(repr, QUALITY)))
        samples, shadow, detail = QUALITY[quality]
        self.quality = quality
        self.scene = scene
        self.config = scene.config
        self.renderer = Renderer(scene, size=size, samples=samples, shadow_size=shadow,
                                 detail=detail, motion=motion, ctx=ctx)
        self.home_camera = self.renderer.camera
        self.clock = Clock(fps=scene.config.fps)
        self.worker = SceneWorker(scene.base_dir)
        self.probe = Probe(scene)
        self.save_to = Path(save_to)
        self.status = ""
        self.error = ""
        self.video: VideoJob | None = None
        self._shots = 0
        self._fade_left = 0.0
        self.frame_t = 0.0
        self.history = np.zeros((3, 200), np.float32)
        self._values: dict[str, Any] = {}
        self._values_of: Any = None

    # ----------------------------------------------------------- settings
    @property
    def camera(self) -> Any:
        return self.renderer.camera

    @camera.setter
    def camera(self, cam: Any) -> None:
        self.renderer.camera = cam

    def value(self, path: str) -> Any:
        """The value ``path`` has in effect (cached until the settings change)."""
        if self._values_of is not self.config:
            self._values, self._values_of = {}, self.config
        v = self._values.get(path, _MISSING)
        if v is _MISSING:
            v = self._values[path] = effective(self.config, path)
        return v

    def set(self, path: str, value: Any) -> None:
        """Change one setting; the new scene is built on the worker and swapped in."""
        try:
            cfg = with_value(self.config, path, value)
        except LeafwindError as exc:
            self.error = str(exc)
            return
        if cfg == self.config:
            return
        structural = path.startswith("layout.") or path == "seed"
        self.config = cfg
        self.error = ""
        self.worker.submit(cfg, fade=not structural)

    def saved_config(self) -> Any:
        """The settings as a scene config, with the camera as it is now."""
        from leafwind.scene import SceneConfig
        from leafwind.scene.config import CameraConfig

        cam = self.camera
        data = self.config.model_dump()
        data["camera"] = CameraConfig(position=cam.eye, target=cam.target, up=cam.up,
                                      fov=cam.fov).model_dump()
        return SceneConfig.model_validate(data)

    def save_toml(self, path: str | os.PathLike[str] | None = None) -> Path | None:
        """Write the settings as a scene TOML (default ``save_to``); returns the path, or
        None when the write failed (the error is on the status line, :attr:`error`)."""
        from leafwind._io import write_bytes_atomic
        from leafwind.scene import scene_toml

        out = Path(path) if path else self.save_to
        try:
            write_bytes_atomic(out, scene_toml(self.saved_config()).encode("utf-8"))
        except (OSError, LeafwindError) as exc:
            self._failed(out, exc)
            return None
        self.status, self.error = f"saved {out}", ""
        print(f"saved {out}", flush=True)
        return out

    def _failed(self, path: Path, exc: BaseException) -> None:
        """A write that failed while the viewer runs: say so on the status line (and on
        stderr, for scripts) and keep running."""
        if isinstance(exc, OSError):
            msg = f"cannot write {str(path)!r}: {exc.strerror or type(exc).__name__}"
        else:
            msg = " ".join(str(exc).split())
        self.error = msg
        print(f"leafwind: {msg} (the viewer goes on)", file=sys.stderr, flush=True)

    def screenshot(self, path: str | os.PathLike[str] | None = None, *,
                   image: np.ndarray | None = None) -> Path | None:
        """The last frame (the 3-D view, without the panel) as a PNG; returns the path, or
        None when the write failed (the error is on the status line)."""
        from PIL import Image

        from leafwind._io import write_bytes_atomic

        if path is None:
            self._shots += 1
            path = self.save_to.with_name(f"{self.save_to.stem}-{self._shots:03d}.png")
        img = self.renderer.read() if image is None else image
        buf = io.BytesIO()
        Image.fromarray(np.ascontiguousarray(img)).save(buf, format="PNG")
        try:
            out = write_bytes_atomic(path, buf.getvalue())
        except (OSError, LeafwindError) as exc:
            self._failed(Path(path), exc)
            return None
        self.status, self.error = f"saved {out} (t = {self.frame_t:.3f} s)", ""
        print(f"screenshot {out} t={self.frame_t!r}", flush=True)
        return out

    # -------------------------------------------------------------- video
    def toggle_video(self, path: str | os.PathLike[str] | None = None) -> None:
        """Start ``leafwind render`` of the current settings in a background process
        (its progress shows in the panel); while one runs, cancel it."""
        job = self.video
        if job is not None and job.proc.poll() is None:
            import signal

            job.proc.send_signal(signal.SIGINT)  # the render job removes its partial file
            self.status = "video cancelled"
            return
        out = Path(path) if path else self.save_to.with_suffix(".mp4")
        try:
            check_video_path(out)
        except LeafwindError as exc:
            self._failed(out, exc)
            return
        fd, tmp = tempfile.mkstemp(prefix="leafwind-view-", suffix=".toml")
        os.close(fd)
        if self.save_toml(tmp) is None:
            Path(tmp).unlink(missing_ok=True)
            return
        cmd = [sys.executable, "-m", "leafwind.viewer._job", tmp, str(out), self.quality]
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        job = VideoJob(out, proc, toml=Path(tmp))
        job.thread = threading.Thread(target=self._follow, args=(job,), daemon=True)
        job.thread.start()
        self.video = job
        self.status = f"rendering {out}"

    @staticmethod
    def _follow(job: VideoJob) -> None:
        assert job.proc.stdout is not None
        for line in job.proc.stdout:
            parts = line.split()
            if len(parts) == 2 and parts[0].isdigit():
                job.done, job.total = int(parts[0]), int(parts[1])
        err = job.proc.stderr.read() if job.proc.stderr else ""
        if job.proc.wait() != 0:
            job.error = (err.strip().splitlines() or ["failed"])[-1]
        if job.toml is not None:
            job.toml.unlink(missing_ok=True)

    # ---------------------------------------------------------- per frame
    def tick(self, dt: float) -> float:
        """The frame's CPU work before drawing: the clock, a finished scene from the
        worker (uploaded, cross-faded), the fade, the plot's samples. Returns the time."""
        t = self.clock.advance(dt)
        built = self.worker.poll()
        if built is not None:
            if built.error:
                self.error = built.error
            elif built.config == self.config:
                self.scene, self.probe = built.scene, built.probe
                self.renderer.update_scene(built.scene, fade=built.fade)
                self._fade_left = _FADE_SECONDS if self.renderer.prev_weight > 0 else 0.0
        if self._fade_left > 0:
            self._fade_left = max(0.0, self._fade_left - max(dt, 1e-3))
            w = self._fade_left / _FADE_SECONDS
            self.renderer.prev_weight = w * w * (3 - 2 * w)  # smoothstep, no kink at the ends
        self.history = self.probe.window(t)
        self.frame_t = t
        return t

    def draw(self) -> None:
        self.renderer.render_to_fbo(self.frame_t)

    def close(self) -> None:
        self.worker.close()
        job = self.video
        if job is not None and job.proc.poll() is None:
            import signal

            job.proc.send_signal(signal.SIGINT)
            try:
                job.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                job.proc.kill()
        if job is not None and job.toml is not None:
            # _follow removes it too, but its thread may not run again before we exit.
            job.toml.unlink(missing_ok=True)
        self.renderer.release()


# ------------------------------------------------------------------- the panel
def build_panel(core: ViewerCore, imgui: Any, *, fps: float, show_help: bool,
                rects: dict[str, list[float]] | None = None) -> None:
    """Lay out the panel for this frame and apply what the user changed.

    ``rects`` (optional) receives each slider's screen rectangle, keyed by TOML path.
    """
    def note(path: str) -> None:
        if rects is not None:
            # The widget's frame (where a click sets the value), not its label.
            a, b = imgui.get_item_rect_min(), imgui.get_item_rect_max()
            rects[path] = [a.x, a.y, min(b.x - a.x, imgui.calc_item_width()), b.y - a.y]

    imgui.set_next_window_pos((8, 8), imgui.Cond_.once)
    h_max = max(100.0, imgui.get_io().display_size.y - 16)
    imgui.set_next_window_size_constraints((200, 60), (420, h_max))
    imgui.set_next_window_size((300, h_max), imgui.Cond_.once)
    imgui.begin("leafwind")
    imgui.push_item_width(150)
    c = core.clock
    state = "playing" if c.playing else "paused"
    imgui.text(f"t = {c.t:7.3f} s   x{c.speed:g}   {state}   {fps:5.1f} fps")
    changed, t = imgui.slider_float("time (s)", float(c.t), 0.0,
                                    max(float(core.config.duration), c.t), "%.2f")
    note("time")
    if changed:
        c.seek(t)
    if core.worker.busy:
        imgui.text_colored((0.9, 0.8, 0.3, 1.0), "regenerating noise ...")
    # --- the live plot
    labels = ("NX", "NY", "NR")
    for k in range(3):
        imgui.plot_lines(labels[k], core.history[k], scale_min=-1.0, scale_max=1.0,
                         graph_size=(230, 30))
    if imgui.collapsing_header("spectrum (log P vs log f)"):
        for k, s in enumerate(core.probe.log_spectra()):
            imgui.plot_lines(f"P{labels[k][1]}", s, graph_size=(230, 30))
    # --- wind
    if imgui.collapsing_header("wind", imgui.TreeNodeFlags_.default_open):
        from leafwind.motion import PRESETS

        names = list(PRESETS)
        cur = names.index(core.config.wind.preset) if core.config.wind.preset in names else 3
        ch, idx = imgui.combo("preset", cur, names)
        note("wind.preset")
        if ch:
            core.set("wind.preset", names[idx])
        for p in PARAMS:
            if p.path.startswith("wind."):
                _slider(core, imgui, p, note)
    for ax in "xyr":
        if imgui.collapsing_header(f"channel {ax.upper()}", imgui.TreeNodeFlags_.default_open
                                   if ax == "x" else 0):
            for p in PARAMS:
                if p.path.startswith(f"motion.{ax}."):
                    _slider(core, imgui, p, note)
    if imgui.collapsing_header("amplitudes (eqs. 9-13)", imgui.TreeNodeFlags_.default_open):
        for p in PARAMS:
            if p.path.startswith("motion.") and p.path.count(".") == 1:
                _slider(core, imgui, p, note)
    if imgui.collapsing_header("layout"):
        kind = core.config.layout.kind
        ch, idx = imgui.combo("layout", _LAYOUTS.index(kind), list(_LAYOUTS))
        note("layout.kind")
        if ch:
            core.set("layout.kind", _LAYOUTS[idx])
        for p in PARAMS:
            if p.path.startswith("layout.") or p.path == "seed":
                _slider(core, imgui, p, note)
    # --- files
    if imgui.button("save TOML"):
        core.save_toml()
    imgui.same_line()
    if imgui.button("screenshot"):
        core.screenshot()
    imgui.same_line()
    job = core.video
    running = job is not None and job.proc.poll() is None
    if imgui.button("cancel video" if running else "render video"):
        core.toggle_video()
    if job is not None:
        frac = job.done / job.total if job.total else 0.0
        text = job.error or (f"{job.path.name} {job.done}/{job.total}" if running
                             else f"wrote {job.path}" if job.proc.returncode == 0 else "")
        imgui.progress_bar(frac, (230, 0), text)
    if core.error:
        imgui.text_wrapped(f"error: {core.error}")
    elif core.status:
        imgui.text_wrapped(core.status)
    imgui.pop_item_width()
    imgui.end()
    if show_help:
        w, h = imgui.get_io().display_size
        imgui.set_next_window_pos((w - 8, h - 8), imgui.Cond_.always, (1.0, 1.0))
        imgui.set_next_window_bg_alpha(0.6)
        imgui.begin("keys", None, imgui.WindowFlags_.no_focus_on_appearing
                    | imgui.WindowFlags_.always_auto_resize | imgui.WindowFlags_.no_inputs)
        for key, what in HELP:
            imgui.text(f"{key:<7} {what}")
        imgui.end()


def _slider(core: ViewerCore, imgui: Any, p: Any, note: Any) -> None:
    v = core.value(p.path)
    if p.integer:
        ch, nv = imgui.slider_int(p.label, int(v), int(p.lo), int(p.hi))
    else:
        ch, nv = imgui.slider_float(p.label, float(v), p.lo, p.hi, p.fmt)
    note(p.path)
    if ch:
        core.set(p.path, int(nv) if p.integer else float(nv))


# -------------------------------------------------------------------- the window
def _check_display() -> None:
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                 or os.environ.get("WAYLAND_DISPLAY")):
        raise LeafwindError("leafwind view needs a display: DISPLAY is not set (run it on a "
                            "desktop, or under Xvfb: xvfb-run leafwind view)")


def _import_window() -> tuple[Any, Any, Any, Any]:
    try:
        import moderngl_window as mglw
        from imgui_bundle import imgui
        from moderngl_window.context.glfw import Window
        from moderngl_window.integrations.imgui_bundle import ModernglWindowRenderer
    except ImportError as exc:
        raise LeafwindError(f"leafwind view needs the viewer extra ({exc.name} is missing): "
                            "pip install 'leafwind[viewer]'") from None
    return mglw, imgui, Window, ModernglWindowRenderer


def check_view_budget(scene: Any, *, size: tuple[int, int], quality: str,
                      max_memory: int | str | None = None) -> None:
    """Refuse, before the window opens, a scene the viewer's renderer would need more
    memory for than the budget (:func:`leafwind.scene.budget.render_estimate`)."""
    from leafwind._budget import check_estimate, memory_budget
    from leafwind.render.job import QUALITY
    from leafwind.scene.budget import render_estimate

    samples, shadow, _ = QUALITY.get(quality, QUALITY["normal"])
    check_estimate(render_estimate(scene, size=size, samples=samples, shadow_size=shadow,
                                   fmt="", what="view"), memory_budget(max_memory))


def run_viewer(scene_path: str | os.PathLike[str] | None = None, *,
               size: tuple[int, int] = (960, 540), quality: str = "normal",
               motion: str = "gpu", save_to: str | os.PathLike[str] = "leafwind-view.toml",
               actions: list[Action] | tuple[Action, ...] = (), help: bool = True,
               layout_json: str | os.PathLike[str] | None = None,
               max_memory: int | str | None = None) -> int:
    """Open the viewer window on a scene file (None: the default scene) and run it.

    ``actions`` script it (screenshots, saves, parameter changes, quit at scene times).
    Raises :class:`LeafwindError` when the extra is missing or no display is there, and,
    before the window opens, for a path the viewer could not write or a bad action (see
    :func:`check_actions`), or a scene past the memory budget (``max_memory``,
    :func:`check_view_budget`). Writes that fail later show on the status line instead.
    """
    from leafwind.scene import load_scene

    check_actions(actions, save_to=save_to)  # paths and syntax first: no scene needed
    scene = load_scene(scene_path)
    check_actions(actions, save_to=save_to, config=scene.config)
    check_view_budget(scene, size=size, quality=quality, max_memory=max_memory)
    _check_display()
    mglw, imgui, Window, ImguiRenderer = _import_window()
    try:
        wnd = Window(size=size, title="leafwind view", gl_version=(3, 3), vsync=False,
                     resizable=True, aspect_ratio=None)
    except Exception as exc:  # glfw raises its own errors when no display can be opened
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise LeafwindError(f"leafwind view cannot open a window ({msg}); a display with "
                            "OpenGL 3.3 is needed") from None
    mglw.activate_context(window=wnd)
    imgui.create_context()
    imgui.get_io().set_ini_filename("")  # no imgui.ini left in the user's folder
    gui = ImguiRenderer(wnd)
    core = ViewerCore(scene, wnd.ctx, size=tuple(wnd.buffer_size), quality=quality,
                      motion=motion, save_to=save_to)
    ui = _WindowInput(core, wnd, gui, imgui, show_help=help)
    todo = sorted(actions, key=lambda a: a.t)
    last = time.perf_counter()
    fps = 0.0
    frames = 0
    rects: dict[str, list[float]] | None = {} if layout_json else None
    try:
        while not wnd.is_closing and not ui.quit:
            now = time.perf_counter()
            dt, last = now - last, now
            fps = 0.9 * fps + 0.1 / max(dt, 1e-6) if frames else 0.0
            if tuple(wnd.buffer_size) != core.renderer.size:
                core.renderer.resize(tuple(wnd.buffer_size))
            t = core.tick(dt if frames else 0.0)
            core.draw()
            wnd.use()
            core.renderer.blit(wnd.ctx.screen)
            imgui.new_frame()
            build_panel(core, imgui, fps=fps, show_help=ui.show_help, rects=rects)
            imgui.render()
            gui.render(imgui.get_draw_data())
            frames += 1
            while todo and todo[0].t <= t:
                ui.run_action(todo.pop(0))
            if rects is not None and frames == 3:
                from leafwind._io import write_bytes_atomic

                write_bytes_atomic(layout_json, json.dumps(  # type: ignore[arg-type]
                    {"size": list(wnd.buffer_size), "widgets": rects}).encode())
            wnd.swap_buffers()
    finally:
        core.close()
        wnd.destroy()
    return 0


class _WindowInput:
    """Keys and mouse: the viewer's own controls, after imgui has had its say."""

    def __init__(self, core: ViewerCore, wnd: Any, gui: Any, imgui: Any, *,
                 show_help: bool) -> None:
        self.core, self.wnd, self.gui, self.imgui = core, wnd, gui, imgui
        self.show_help = show_help
        self.quit = False
        wnd.key_event_func = self.key
        wnd.mouse_position_event_func = self.move
        wnd.mouse_press_event_func = self.press
        wnd.mouse_release_event_func = self.release
        wnd.mouse_drag_event_func = self.drag
        wnd.mouse_scroll_event_func = self.scroll
        wnd.unicode_char_entered_func = gui.unicode_char_entered
        wnd.resize_func = gui.resize

    def key(self, key: Any, action: Any, mods: Any) -> None:
        self.gui.key_event(key, action, mods)
        keys = self.wnd.keys
        if action != keys.ACTION_PRESS or self.imgui.get_io().want_text_input:
            return
        core, c = self.core, self.core.clock
        if key == keys.SPACE:
            c.toggle()
        elif key == keys.PERIOD:
            c.step(1)
        elif key == keys.COMMA:
            c.step(-1)
        elif key in (keys.LEFT, keys.RIGHT):
            c.scrub((5.0 if mods.shift else 0.5) * (1 if key == keys.RIGHT else -1))
        elif key == keys.HOME:
            c.seek(0.0)
        elif key in (keys.LEFT_BRACKET, keys.RIGHT_BRACKET):
            c.faster(key == keys.RIGHT_BRACKET)
        elif key in (keys.UP, keys.DOWN):
            v = core.value("wind.speed") + (0.5 if key == keys.UP else -0.5)
            core.set("wind.speed", round(min(max(v, 0.0), 100.0), 6))
        elif key == keys.C:
            core.camera = core.home_camera
        elif key == keys.S and mods.ctrl:
            core.save_toml()
        elif key == keys.P:
            core.screenshot()
        elif key == keys.V:
            core.toggle_video()
        elif key in (keys.H, keys.F1):
            self.show_help = not self.show_help
        elif key in (keys.ESCAPE, keys.Q):
            self.quit = True

    # imgui's input queue (not the integration's io.mouse_down flags): a click whose press
    # and release arrive in one frame, as synthetic input does, is still a click.
    def _button(self, button: int) -> int:
        m = self.wnd.mouse
        return {m.left: 0, m.right: 1, m.middle: 2}.get(button, 0)

    def move(self, x: int, y: int, dx: int, dy: int) -> None:
        self.imgui.get_io().add_mouse_pos_event(float(x), float(y))

    def press(self, x: int, y: int, button: int) -> None:
        io = self.imgui.get_io()
        io.add_mouse_pos_event(float(x), float(y))
        io.add_mouse_button_event(self._button(button), True)

    def release(self, x: int, y: int, button: int) -> None:
        io = self.imgui.get_io()
        io.add_mouse_pos_event(float(x), float(y))
        io.add_mouse_button_event(self._button(button), False)

    def drag(self, x: int, y: int, dx: int, dy: int) -> None:
        from leafwind.render.camera import orbit, pan

        self.imgui.get_io().add_mouse_pos_event(float(x), float(y))
        if self.imgui.get_io().want_capture_mouse:
            return
        states = self.wnd.mouse_states
        h = max(self.wnd.size[1], 1)
        if states.right or states.middle or (states.left and self.wnd.modifiers.shift):
            self.core.camera = pan(self.core.camera, -dx / h, dy / h)
        elif states.left:
            self.core.camera = orbit(self.core.camera, -dx * 0.01, dy * 0.01)

    def scroll(self, x_offset: float, y_offset: float) -> None:
        from leafwind.render.camera import zoom

        self.imgui.get_io().add_mouse_wheel_event(float(x_offset), float(y_offset))
        if not self.imgui.get_io().want_capture_mouse:
            self.core.camera = zoom(self.core.camera, 0.9 ** y_offset)

    def run_action(self, a: Action) -> None:
        core = self.core
        if a.name == "screenshot":
            core.screenshot(a.arg or None)
        elif a.name == "window":
            self._window_png(a.arg or _WINDOW_PNG)
        elif a.name == "save":
            core.save_toml(a.arg or None)
        elif a.name == "set":
            path, _, value = a.arg.partition("=")
            core.set(path, _number(value))
            core.worker.wait()  # a script wants the change in effect at once
            core.worker.submit(core.config, fade=False)
            built = core.worker.wait()
            if built is not None and built.scene is not None:
                core.scene, core.probe = built.scene, built.probe
                core.renderer.update_scene(built.scene)
        elif a.name == "video":
            core.toggle_video(a.arg or None)
        elif a.name == "pause":
            core.clock.playing = False
        elif a.name == "play":
            core.clock.playing = True
        elif a.name == "quit":
            self.quit = True

    def _window_png(self, path: str) -> None:
        w, h = self.wnd.buffer_size
        data = self.wnd.ctx.screen.read(components=3, alignment=1)
        img = np.frombuffer(data, np.uint8).reshape(h, w, 3)[::-1]
        self.core.screenshot(path, image=img)


def _number(text: str) -> Any:
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text

