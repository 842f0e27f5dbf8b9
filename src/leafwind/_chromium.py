"""A small headless-Chromium driver: the Chrome DevTools Protocol over a pipe.

For the web page's tests and benchmarks (``tests/web/``, ``bench/bench_web.py``): open a
``file://`` page at a viewport size, evaluate JavaScript (awaiting promises), read back
typed arrays, capture PNGs and collect the page's console errors. No dependency beyond
the standard library and numpy: the browser is started with ``--remote-debugging-pipe``
(it reads commands on fd 3 and writes replies on fd 4, JSON messages ended by NUL), a
fresh profile in a temporary folder, and SwiftShader's WebGL2 (no GPU needed). Every
wait has a deadline and raises :class:`ChromiumError` naming what it waited for; the
browser's process group is killed on :meth:`Chromium.close` (and at exit).

References
----------
Chrome DevTools Protocol, https://chromedevtools.github.io/devtools-protocol/ (Target,
Page, Runtime, Emulation, Log domains; ``--remote-debugging-pipe``).
"""

from __future__ import annotations

import atexit
import base64
import contextlib
import json
import os
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from leafwind.errors import LeafwindError

__all__ = ["BROWSERS", "Chromium", "ChromiumError", "PageError", "find_browser"]

#: Executables tried in order by :func:`find_browser` (Debian's packages).
BROWSERS = ("chromium-headless-shell", "chromium", "google-chrome")

#: Flags of every launch: headless, SwiftShader's WebGL2, nothing from the network.
FLAGS = ("--headless", "--no-sandbox", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", "--enable-webgl", "--ignore-gpu-blocklist",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-default-apps", "--disable-extensions", "--no-first-run",
         "--no-default-browser-check", "--mute-audio", "--hide-scrollbars",
         "--allow-file-access-from-files", "--remote-debugging-pipe")

# A typed array or ArrayBuffer as base64, chunked (String.fromCharCode takes so many args).
_B64 = """(a) => { const u = new Uint8Array(a.buffer || a, a.byteOffset || 0,
  a.byteLength); let s = ""; for (let i = 0; i < u.length; i += 32768)
  s += String.fromCharCode.apply(null, u.subarray(i, i + 32768)); return btoa(s); }"""


class ChromiumError(RuntimeError):
    """The browser failed to start, a wait ran past its deadline, or it went away."""


class PageError(ChromiumError):
    """JavaScript evaluated in the page threw (or a promise it awaited rejected)."""


def find_browser() -> str | None:
    """The first of :data:`BROWSERS` on ``PATH`` (or in ``/usr/lib/chromium``), or None."""
    for name in BROWSERS:
        for found in (shutil.which(name), f"/usr/lib/chromium/{name}"):
            if found and os.access(found, os.X_OK):
                return found
    return None


class Chromium:
    """A headless Chromium with one page, driven over the DevTools pipe.

    Parameters
    ----------
    browser : str, optional
        The executable; default :func:`find_browser`.
    timeout : float
        Default deadline of each command and wait, seconds.

    Use as a context manager (or call :meth:`close`): the browser and its profile go away
    at the end, whatever happened.
    """

    def __init__(self, browser: str | None = None, *, timeout: float = 60.0) -> None:
        exe = browser or find_browser()
        if exe is None:
            raise ChromiumError("no Chromium found (apt-get install chromium-headless-shell, "
                                "or `make chromium`)")
        if not timeout > 0:
            raise LeafwindError(param="timeout", value=timeout, allowed="> 0")
        self.timeout = float(timeout)
        self.browser = exe
        self._profile = tempfile.mkdtemp(prefix="leafwind-chromium-")
        self._next_id = 0
        self._cond = threading.Condition()
        self._replies: dict[int, dict[str, Any]] = {}
        self._events: list[dict[str, Any]] = []
        self._dead: str | None = None
        self._session: str | None = None
        #: Console errors, uncaught exceptions and error log entries of the page, in order.
        self.console_errors: list[str] = []
        self._stderr = tempfile.TemporaryFile()
        to_child, self._out = os.pipe()    # we write commands; the browser reads fd 3
        self._in, from_child = os.pipe()   # the browser writes fd 4; we read replies

        def child_fds() -> None:  # in the child, before exec: the pipe ends on fds 3 and 4
            hi_r, hi_w = os.dup(to_child), os.dup(from_child)
            os.dup2(hi_r, 3)
            os.dup2(hi_w, 4)

        try:
            self._proc = subprocess.Popen(
                [exe, *FLAGS, f"--user-data-dir={self._profile}", "about:blank"],
                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=self._stderr,
                preexec_fn=child_fds, pass_fds=(3, 4), start_new_session=True)
        except BaseException as exc:
            for fd in (to_child, from_child, self._out, self._in):
                os.close(fd)
            self._out = self._in = None
            shutil.rmtree(self._profile, ignore_errors=True)
            if isinstance(exc, OSError):
                raise ChromiumError(f"could not start {exe}: {exc.strerror}") from None
            raise
        else:
            os.close(to_child)
            os.close(from_child)
        atexit.register(self.close)
        self._reader = threading.Thread(target=self._read_loop, name="chromium-cdp",
                                        daemon=True)
        self._reader.start()
        try:
            target = self.send("Target.createTarget", url="about:blank")["targetId"]
            self._session = self.send("Target.attachToTarget", targetId=target,
                                      flatten=True)["sessionId"]
            for domain in ("Page", "Runtime", "Log"):
                self.send(f"{domain}.enable")
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ protocol
    def _read_loop(self) -> None:
        buf = b""
        while True:
            try:
                chunk = os.read(self._in, 1 << 20)
            except OSError:
                chunk = b""
            if not chunk:
                with self._cond:
                    self._dead = self._dead or "the browser closed its pipe"
                    self._cond.notify_all()
                return
            buf += chunk
            *msgs, buf = buf.split(b"\0")
            with self._cond:
                for raw in msgs:
                    msg = json.loads(raw)
                    if "id" in msg:
                        self._replies[msg["id"]] = msg
                    else:
                        self._on_event(msg)
                        self._events.append(msg)
                self._cond.notify_all()

    def _on_event(self, msg: dict[str, Any]) -> None:
        method, p = msg.get("method"), msg.get("params", {})
        if method == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            self.console_errors.append(" ".join(
                str(a.get("value", a.get("description", ""))) for a in p.get("args", ())))
        elif method == "Runtime.exceptionThrown":
            d = p.get("exceptionDetails", {})
            self.console_errors.append(d.get("exception", {}).get("description")
                                       or d.get("text", "uncaught exception"))
        elif method == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
            self.console_errors.append(p["entry"].get("text", ""))

    def _why_dead(self) -> str:
        code = self._proc.poll()
        self._stderr.seek(0)
        tail = self._stderr.read()[-600:].decode("utf-8", "replace").strip()
        return f"{self._dead or 'the browser went away'} (exit code {code}); stderr: {tail}"

    def send(self, method: str, *, timeout: float | None = None, **params: Any) -> Any:
        """Send a DevTools command (to the page, once attached) and return its result.

        Raises :class:`ChromiumError` when the reply does not come within ``timeout``
        (default :attr:`timeout`) or the protocol answers with an error.
        """
        with self._cond:
            if self._dead:
                raise ChromiumError(f"{method}: {self._why_dead()}")
            self._next_id += 1
            mid = self._next_id
        msg: dict[str, Any] = {"id": mid, "method": method, "params": params}
        if self._session and not method.startswith(("Target.", "Browser.")):
            msg["sessionId"] = self._session
        data = json.dumps(msg).encode() + b"\0"
        try:
            while data:
                data = data[os.write(self._out, data):]
        except OSError as exc:
            raise ChromiumError(f"{method}: could not write to the browser ({exc})") from None
        wait = self.timeout if timeout is None else timeout
        deadline = time.monotonic() + wait
        with self._cond:
            while mid not in self._replies:
                left = deadline - time.monotonic()
                if self._dead:
                    raise ChromiumError(f"{method}: {self._why_dead()}")
                if left <= 0:
                    raise ChromiumError(f"{method}: no reply within {wait:g} s")
                self._cond.wait(left)
            reply = self._replies.pop(mid)
        if "error" in reply:
            raise ChromiumError(f"{method}: {reply['error'].get('message')} "
                                f"({reply['error'].get('data', '')})")
        return reply.get("result", {})

    def wait_event(self, method: str, *, timeout: float | None = None,
                   since: int = 0) -> dict[str, Any]:
        """The first event ``method`` at or after index ``since`` of the event log
        (:meth:`mark`); raises :class:`ChromiumError` past the deadline."""
        wait = self.timeout if timeout is None else timeout
        deadline = time.monotonic() + wait
        with self._cond:
            while True:
                for ev in self._events[since:]:
                    if ev.get("method") == method:
                        return ev.get("params", {})
                left = deadline - time.monotonic()
                if self._dead:
                    raise ChromiumError(f"waiting for {method}: {self._why_dead()}")
                if left <= 0:
                    raise ChromiumError(f"no {method} within {wait:g} s")
                self._cond.wait(left)

    def mark(self) -> int:
        """The event log's length now: pass it as ``since`` to :meth:`wait_event`."""
        with self._cond:
            return len(self._events)

    # ------------------------------------------------------------------ pages
    def viewport(self, width: int, height: int) -> None:
        """Set the page's viewport to ``width`` x ``height`` CSS pixels at one device
        pixel per CSS pixel (``Emulation.setDeviceMetricsOverride``)."""
        for name, v in (("width", width), ("height", height)):
            if not isinstance(v, (int, np.integer)) or not 1 <= v <= 8192:
                raise LeafwindError(param=name, value=v, allowed="an integer in [1, 8192]")
        self.send("Emulation.setDeviceMetricsOverride", width=int(width), height=int(height),
                  deviceScaleFactor=1, mobile=False)

    def open(self, path: str | os.PathLike[str], *, size: tuple[int, int] | None = None,
             timeout: float | None = None) -> float:
        """Navigate to a local file (or a URL) and wait for its load event.

        ``size`` sets the viewport first. Returns the seconds from the navigation to the
        load event. Console errors of the previous page are cleared.
        """
        if size is not None:
            self.viewport(*size)
        url = str(path)
        if "://" not in url:
            p = Path(url)
            if not p.is_file():
                raise LeafwindError(param="path", value=url, allowed="an existing file")
            url = p.resolve().as_uri()
        self.console_errors.clear()
        since = self.mark()
        t0 = time.perf_counter()
        nav = self.send("Page.navigate", url=url, timeout=timeout)
        if nav.get("errorText"):
            raise ChromiumError(f"could not open {url}: {nav['errorText']}")
        self.wait_event("Page.loadEventFired", timeout=timeout, since=since)
        return time.perf_counter() - t0

    def evaluate(self, expression: str, *, timeout: float | None = None) -> Any:
        """The value of a JavaScript expression in the page, promises awaited, returned
        by value (JSON-able values). A thrown error raises :class:`PageError` with the
        page's message; a deadline :class:`ChromiumError`."""
        wait = self.timeout if timeout is None else timeout
        r = self.send("Runtime.evaluate", expression=expression, awaitPromise=True,
                      returnByValue=True, userGesture=True, timeout=wait)
        if "exceptionDetails" in r:
            d = r["exceptionDetails"]
            text = d.get("exception", {}).get("description") or d.get("text", "error")
            raise PageError(f"{expression[:80]!r} threw: {text}")
        return r.get("result", {}).get("value")

    def float32(self, expression: str, *, timeout: float | None = None) -> NDArray[np.float32]:
        """A Float32Array (or an expression giving one, awaited) read back exactly: sent
        as base64 of its bytes, returned as a float32 array."""
        b64 = self.evaluate(f"(async () => ({_B64})(await ({expression})))()",
                            timeout=timeout)
        if not isinstance(b64, str):
            raise PageError(f"{expression[:80]!r} did not give a typed array")
        return np.frombuffer(base64.b64decode(b64), dtype="<f4").copy()

    def wait_for(self, expression: str, *, timeout: float | None = None) -> Any:
        """Poll a JavaScript expression in the page (each animation frame or 10 ms) until
        it is truthy, then return its value; :class:`ChromiumError` past the deadline."""
        wait = self.timeout if timeout is None else timeout
        js = f"""new Promise((ok, no) => {{ const end = performance.now() + {wait * 1000};
          const poll = () => {{ let v; try {{ v = ({expression}); }} catch (e) {{ v = null; }}
            if (v) ok(v); else if (performance.now() > end) no(new Error("timeout"));
            else setTimeout(poll, 10); }}; poll(); }})"""
        try:  # the page's own deadline first: the reply's is later
            return self.evaluate(js, timeout=wait + 10.0)
        except PageError as exc:
            if "timeout" in str(exc):
                raise ChromiumError(f"{expression!r} not true within {wait:g} s") from None
            raise

    def screenshot(self) -> bytes:
        """A PNG of the viewport (``Page.captureScreenshot``)."""
        return base64.b64decode(self.send("Page.captureScreenshot", format="png")["data"])

    def canvas_rgba(self, selector: str = "canvas") -> NDArray[np.uint8]:
        """The pixels of a canvas element, ``(H, W, 4)`` uint8, row 0 at the top, read in
        the same task as the expression (so a WebGL canvas without
        ``preserveDrawingBuffer`` still holds its frame when read right after drawing)."""
        return self.canvas_after("", selector=selector)

    def canvas_after(self, expression: str, *, selector: str = "canvas",
                     timeout: float | None = None) -> NDArray[np.uint8]:
        """Evaluate ``expression`` (awaited), then, in the same task, copy the canvas
        ``selector`` through a 2D canvas: ``(H, W, 4)`` uint8, row 0 at the top."""
        js = f"""(async () => {{ {expression};
          const c = document.querySelector({json.dumps(selector)});
          if (!c) throw new Error("no element " + {json.dumps(selector)});
          const o = document.createElement("canvas"); o.width = c.width; o.height = c.height;
          const g = o.getContext("2d"); g.drawImage(c, 0, 0);
          const d = g.getImageData(0, 0, c.width, c.height);
          return [c.width, c.height, ({_B64})(d.data)]; }})()"""
        w, h, b64 = self.evaluate(js, timeout=timeout)
        return np.frombuffer(base64.b64decode(b64), np.uint8).reshape(h, w, 4).copy()

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        """Kill the browser's process group and remove its profile (idempotent)."""
        proc = getattr(self, "_proc", None)
        if proc is not None and proc.poll() is None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(timeout=10)
        reader = getattr(self, "_reader", None)
        if reader is not None and reader is not threading.current_thread():
            reader.join(timeout=5)  # the pipe's end (EOF) once the browser is gone
        for fd in ("_out", "_in"):
            v = getattr(self, fd, None)
            if v is not None:
                with contextlib.suppress(OSError):
                    os.close(v)
                setattr(self, fd, None)
        if getattr(self, "_stderr", None) is not None:
            self._stderr.close()
            self._stderr = None
        shutil.rmtree(getattr(self, "_profile", ""), ignore_errors=True)
        with contextlib.suppress(Exception):
            atexit.unregister(self.close)

    @property
    def pid(self) -> int:
        """The browser's process id (its process group's, too)."""
        return self._proc.pid

    def __enter__(self) -> Chromium:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
