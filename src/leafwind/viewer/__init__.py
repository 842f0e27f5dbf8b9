"""``leafwind view``: the interactive viewer (extra ``viewer``: moderngl-window + glfw,
Dear ImGui through imgui-bundle).

``import leafwind.viewer`` imports neither a window library nor imgui; they load when
:func:`run_viewer` opens the window, and a missing extra is one line naming the install
command, ``pip install 'leafwind[viewer]'``.

- :mod:`leafwind.viewer.state`: settings edits, the clock, the scene worker thread, the
  channel probe (no window, no GL).
- :mod:`leafwind.viewer.app`: :class:`~leafwind.viewer.app.ViewerCore` (renderer + state)
  and the window loop.
"""

from __future__ import annotations

from typing import Any

__all__ = ["run_viewer"]


def run_viewer(*args: Any, **kwargs: Any) -> int:
    """Open the viewer; see :func:`leafwind.viewer.app.run_viewer`."""
    from leafwind.viewer.app import run_viewer as run

    return run(*args, **kwargs)
