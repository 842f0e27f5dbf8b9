"""OpenGL rendering (moderngl, headless EGL): the leaves in wind, to frames and video.

``import leafwind`` never imports this package (moderngl loads only here).

- :func:`create_context`: the standalone EGL context (Mesa llvmpipe or NVIDIA).
- :class:`Renderer`: instanced draws of a :class:`leafwind.scene.Scene`, motion on the
  GPU or the CPU, shadows, MSAA, level of detail.
- :func:`render_video`: the ``leafwind render`` job (frames streamed to the encoder).
"""

from leafwind.render.camera import Camera, frame_bounds
from leafwind.render.context import create_context
from leafwind.render.renderer import MOTIONS, Look, Renderer, scene_bounds

__all__ = ["MOTIONS", "Camera", "Look", "Renderer", "create_context", "frame_bounds",
           "scene_bounds"]
