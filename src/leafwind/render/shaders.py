"""GLSL sources, read from the package's ``glsl/`` files and assembled per target.

The files hold no ``#version`` line: :func:`preamble` writes it (and, for GLSL ES 3.00,
the precision qualifiers), so the same text compiles for the native renderer (GLSL 3.30
core) and a WebGL2 page (GLSL ES 3.00). :func:`source` joins a program's files after
the preamble; :data:`PROGRAMS` names the files of each stage.

- Motion (the pose pass; one place to change the motion on the GPU): ``noise.glsl``
  (tables, lookup, monotone cubic interpolation, as :func:`leafwind.noise.loop_interp`),
  ``drive.glsl`` (:meth:`leafwind.motion.ChannelDrive.__call__`: the common and gust
  mixes, the gust lattice), ``sway.glsl`` (rotations, branch sway), then
  ``pose_pass.vert``: one vertex per leaf-bearing twig (``PART_TWIG``: its sway, first)
  or per leaf (``PART_LEAF``: eqs. 9-13 on its twig's matrix from the twig pass, lamina
  and petiole matrices; with ``FLUTTER`` the flutter F and the blade's (bend, curl)),
  captured by transform feedback once per frame. The draws then cost what a static
  scene costs: the motion is evaluated once per leaf and twig, not once per vertex in
  every pass. ``pose_pass.frag`` is empty (WebGL2 links no vertex-only program).
- Draws: ``bend.glsl`` (:func:`leafwind.motion.bend_lamina`, the blade's deformation
  per vertex from ``i_bend``) then ``draw.vert``, every draw (instanced meshes with a
  world matrix per instance, ``i_model``, from the CPU or the pose pass; ``SHADOW``
  renders depth from the sun only); ``lit.frag`` and ``shadow.frag``; ``sky.vert`` and
  ``sky.frag``. ``light.glsl`` (sky, shadows, tone mapping) comes before both lit
  fragment stages.

The module's constants (``MOTION_GLSL``, ``POSE_VERTEX``, ``VERTEX`` ...) are the
assembled bodies without a preamble, as the renderer compiles them.
"""

from __future__ import annotations

from functools import cache
from importlib import resources

__all__ = ["BEND_GLSL", "FRAGMENT", "LIGHT_GLSL", "MOTION_GLSL", "POSE_FRAGMENT",
           "POSE_VERTEX", "PROGRAMS", "SHADOW_FRAGMENT", "SKY_FRAGMENT", "SKY_VERTEX",
           "TARGETS", "VERTEX", "defines", "glsl_file", "preamble", "source"]

#: Shading-language targets of :func:`preamble`: the native renderer, and WebGL2.
TARGETS = ("glsl330", "es300")

#: Per program stage, its files in order (after the preamble).
PROGRAMS: dict[str, tuple[str, ...]] = {
    "motion": ("noise.glsl", "drive.glsl", "sway.glsl"),
    "pose.vert": ("noise.glsl", "drive.glsl", "sway.glsl", "pose_pass.vert"),
    "pose.frag": ("pose_pass.frag",),
    "draw.vert": ("bend.glsl", "draw.vert"),
    "lit.frag": ("light.glsl", "lit.frag"),
    "shadow.frag": ("shadow.frag",),
    "sky.vert": ("sky.vert",),
    "sky.frag": ("light.glsl", "sky.frag"),
}

# GLSL ES 3.00 has no default float precision in fragment shaders and none for shadow
# samplers; the float textures (noise tables, poses) need highp samplers to be read exact.
_ES_PRECISION = ("precision highp float;", "precision highp int;",
                 "precision highp sampler2D;", "precision highp sampler2DShadow;")


@cache
def glsl_file(name: str) -> str:
    """The text of ``glsl/NAME``, a file of the package."""
    return resources.files("leafwind.render").joinpath("glsl", name).read_text("utf-8")


def preamble(target: str = "glsl330", *names: str) -> str:
    """What goes before a program's files for ``target`` (one of :data:`TARGETS`).

    ``"glsl330"``: ``#version 330 core``; ``"es300"``: ``#version 300 es`` and highp
    precision for floats, ints and the samplers used. Then a ``#define`` per name.
    """
    if target == "glsl330":
        lines = ["#version 330 core"]
    elif target == "es300":
        lines = ["#version 300 es", *_ES_PRECISION]
    else:
        from leafwind.errors import RenderError

        raise RenderError(param="target", value=target, allowed=TARGETS)
    lines += [f"#define {n}" for n in names]
    return "\n".join(lines) + "\n"


def _body(program: str) -> str:
    return "".join("\n" + glsl_file(f) for f in PROGRAMS[program])


def source(program: str, target: str = "glsl330", *names: str) -> str:
    """The full source of a program stage (a key of :data:`PROGRAMS`) for ``target``,
    with ``#define`` s ``names``: what the driver compiles."""
    if program not in PROGRAMS:
        from leafwind.errors import RenderError

        raise RenderError(param="program", value=program, allowed=tuple(PROGRAMS))
    return preamble(target, *names) + _body(program)


def defines(*names: str) -> str:
    """The ``#version`` line and ``#define`` s to put before a source (GLSL 3.30)."""
    return preamble("glsl330", *names)


MOTION_GLSL = _body("motion")
POSE_VERTEX = "\n" + glsl_file("pose_pass.vert")
POSE_FRAGMENT = _body("pose.frag")
BEND_GLSL = "\n" + glsl_file("bend.glsl")
VERTEX = _body("draw.vert")
SHADOW_FRAGMENT = _body("shadow.frag")
LIGHT_GLSL = "\n" + glsl_file("light.glsl")
FRAGMENT = _body("lit.frag")
SKY_VERTEX = _body("sky.vert")
SKY_FRAGMENT = _body("sky.frag")
