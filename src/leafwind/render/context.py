"""The one place leafwind makes an OpenGL context: standalone (headless) EGL.

Mesa's llvmpipe gives OpenGL 4.5 on any CPU, NVIDIA's EGL on a GPU machine; both need no
display. Without a usable driver the error says what to install.
"""

from __future__ import annotations

from typing import Any

from leafwind.errors import RenderError

__all__ = ["MIN_GL_VERSION", "create_context"]

MIN_GL_VERSION = 330

_INSTALL = (
    "install an EGL/OpenGL driver: Debian/Ubuntu `apt-get install libegl1 libgl1-mesa-dri` "
    "(Mesa llvmpipe, CPU), or the NVIDIA driver's EGL on a GPU machine"
)


def create_context(*, backend: str = "egl", require: int = MIN_GL_VERSION) -> Any:
    """A standalone ``moderngl.Context`` (no window), OpenGL ``require`` (3.3) or newer.

    Parameters
    ----------
    backend : str
        ``"egl"`` (headless, the default) or ``""`` for the platform's default.
    require : int
        Least OpenGL version, e.g. 330 for 3.3.

    Raises
    ------
    RenderError
        When moderngl is missing, no context can be created, or its version is too old;
        the message names what to install.
    """
    try:
        import moderngl
    except ImportError as exc:  # pragma: no cover - moderngl is a core dependency
        raise RenderError(f"moderngl is not installed ({exc}); pip install moderngl") from None
    kwargs: dict[str, Any] = {"require": require}
    if backend:
        kwargs["backend"] = backend
    try:
        ctx = moderngl.create_standalone_context(**kwargs)
    except Exception as exc:  # moderngl raises plain Exception for driver failures
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise RenderError(
            f"no OpenGL {require // 100}.{require % 100 // 10}+ context could be created "
            f"({backend or 'default'} backend: {msg}); {_INSTALL}"
        ) from None
    if ctx.version_code < require:
        got = ctx.version_code
        ctx.release()
        raise RenderError(
            f"OpenGL {require // 100}.{require % 100 // 10}+ is needed, the driver gives "
            f"{got // 100}.{got % 100 // 10}; {_INSTALL}"
        )
    return ctx


def renderer_name(ctx: Any) -> str:
    """The driver's renderer string, e.g. ``llvmpipe (LLVM 15.0.6, 256 bits)``."""
    return str(ctx.info.get("GL_RENDERER", "unknown"))
