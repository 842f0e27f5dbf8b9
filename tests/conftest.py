"""Fixtures shared by every test folder."""

from __future__ import annotations

import errno
import os
import signal
import sys
import time

import pytest

from leafwind import _io


def pytest_configure(config: pytest.Config) -> None:
    # A suite started in the background by a shell without job control inherits SIGINT
    # ignored, and so would the processes it starts: the Ctrl-C tests need it delivered,
    # as a terminal delivers it. A Python handler here resets to the default across exec.
    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


class Faults:
    """Make the ``at``-th file-system step of leafwind._io fail with ENOSPC.

    Steps are the temporaries' creation (``os.open``), their writes (``_write``) and the
    renames (``os.replace``), counted only when leafwind._io makes them.
    """

    def __init__(self, monkeypatch: pytest.MonkeyPatch, at: int | None) -> None:
        self.at, self.count = at, 0
        for owner, name in ((_io, "_write"), (os, "open"), (os, "replace")):
            monkeypatch.setattr(owner, name, self._wrap(getattr(owner, name), name))

    def _wrap(self, real, name: str):
        ours = name == "_write"

        def step(*args, **kwargs):
            if name == "open" and not args[1] & os.O_CREAT:
                return real(*args, **kwargs)  # a folder opened to lock or sync it
            if ours or sys._getframe(1).f_globals.get("__name__") == "leafwind._io":
                self.count += 1
                if self.count - 1 == self.at:
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return real(*args, **kwargs)

        return step


@pytest.fixture
def full_disk():
    """``full_disk(monkeypatch, at)``: the ``at``-th step of leafwind._io fails with
    ENOSPC (None: none fails, the steps are only counted); returns the counter."""
    return Faults


def wait_for(predicate, *, what: str, proc=None, timeout: float = 60.0,
             every: float = 0.02):
    """Poll ``predicate()`` until it returns something true (returned), within
    ``timeout`` seconds; fail saying ``what`` did not happen (or that ``proc`` exited
    first). Tests never sleep a fixed time: they wait for what they need."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if proc is not None and proc.poll() is not None:
            _, err = proc.communicate()
            raise AssertionError(f"exited ({proc.returncode}) before {what}: {err}")
        if time.monotonic() > deadline:
            if proc is not None:
                proc.kill()
            raise AssertionError(f"{what}: not within {timeout} s")
        time.sleep(every)


@pytest.fixture
def poll():
    """:func:`wait_for`, for tests in any folder."""
    return wait_for


@pytest.fixture(scope="session")
def gl():
    """One headless GL context (EGL) for the session's renders; the tests that need it skip,
    saying why, where none can be created."""
    from leafwind.errors import RenderError
    from leafwind.render import create_context

    try:
        ctx = create_context()
    except RenderError as exc:
        pytest.skip(str(exc))
    yield ctx
    ctx.release()
