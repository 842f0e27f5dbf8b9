"""Draw a scene's leaves, petioles and branches with OpenGL (moderngl), one frame at a time.

One instanced draw per mesh kind (the lamina at three levels of detail: full, middle and
card; the petiole at two; twig tube, branch tube), each reading a world matrix per
instance. The look (sky, light, tone mapping, ground, fog) is a :class:`Look`, described
in docs/rendering.md. The matrices come either from the CPU
(``motion="cpu"``: the motion module's poses uploaded every frame, the reference) or from
the GPU (``motion="gpu"``: a pose pass, a vertex shader run once per twig and once per
leaf each frame with transform feedback, from per-leaf parameters uploaded once and the
noise channels' tables as a texture), so the CPU's work per frame does not grow with the
number of leaves and the draws cost what a static scene's do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from leafwind.errors import RenderError
from leafwind.render import shaders as S
from leafwind.render.camera import Camera, frame_bounds, mat_look_at, mat_ortho
from leafwind.render.context import create_context, renderer_name
from leafwind.scene.limits import check_frame_size

__all__ = ["LOD_LEVELS", "MOTIONS", "STYLES", "Look", "Renderer", "scene_bounds"]

MOTIONS = ("gpu", "cpu")
#: The leaves' levels of detail, nearest first (:attr:`Renderer.lod_levels` indexes it).
LOD_LEVELS = ("full", "mid", "card")


#: Shading styles of :class:`Look`: the filmic look, and the look before it.
STYLES = ("filmic", "classic")


@dataclass(frozen=True)
class Look:
    """How a frame looks: a clear summer afternoon. Colours are linear RGB.

    The ``"filmic"`` style (docs/rendering.md): a sky whose gradient pales toward the
    horizon and brightens around the sun's disc; sun plus hemispherical sky light and the
    ground's bounce on every surface, so shadows are dark but not black; sunlight through
    the leaves; a grass-and-soil ground with detail in metres; aerial perspective over the
    distance in metres; ACES filmic tone mapping at ``exposure``, then the exact sRGB
    encoding. ``"classic"`` (:meth:`classic`) is the shading before it, kept to compare:
    a fixed ambient of the mean sky colour, ground of two octaves of value noise at the
    scene's scale, fog from ``fog`` scene sizes, a ``c / (1 + 0.15 c)`` shoulder and a
    2.2 power for sRGB.
    """

    sun_direction: tuple[float, float, float] = (-0.45, 0.80, 0.55)   # towards the sun
    sun_color: tuple[float, float, float] = (1.55, 1.42, 1.20)
    sky_zenith: tuple[float, float, float] = (0.23, 0.40, 0.70)
    sky_horizon: tuple[float, float, float] = (0.70, 0.79, 0.88)
    ground_color: tuple[float, float, float] = (0.085, 0.095, 0.045)
    petiole_color: tuple[float, float, float] = (0.22, 0.16, 0.06)
    bark_color: tuple[float, float, float] = (0.17, 0.12, 0.085)
    ground: bool = True
    ground_drop: float = 1.2      # ground below the scene's lowest point, × scene size
    fog: float = 6.0              # classic: fog starts at this many scene sizes from the eye
    fold: float = 0.12            # lamina fold about the midrib, rad
    #: Tangent of the sun's apparent radius, sky glare included, for shadows whose penumbra
    #: widens with the distance from the occluder (PCSS); 0: a fixed-width soft edge.
    shadow_softness: float = 0.03
    curl: float = 0.25            # lamina curl along the midrib, rad
    style: str = "filmic"         # one of STYLES
    exposure: float = 1.2         # filmic: scale of the linear colour before tone mapping
    #: Filmic: the sky light's strength, × the cosine-weighted mean of the sky's radiance
    #: (what a clear sky gives a level surface; more stands for light scattered around).
    sky_light: float = 2.2
    fog_density: float = 0.003    # filmic: aerial perspective's extinction, per metre
    #: Filmic: sunlight through the lamina, × its albedo (yellow-green: more red and
    #: green than a leaf reflects, little blue).
    leaf_transmission: tuple[float, float, float] = (1.1, 1.35, 0.30)
    sun_size: float = 0.6         # filmic: the sun disc's apparent radius, degrees

    def __post_init__(self) -> None:
        if self.style not in STYLES:
            raise RenderError(param="look.style", value=self.style,
                              allowed="one of " + ", ".join(map(repr, STYLES)))
        for name in ("exposure", "sky_light", "fog_density", "sun_size"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0) or (name == "exposure" and v == 0):
                raise RenderError(param=f"look.{name}", value=getattr(self, name),
                                  allowed="a finite number > 0" if name == "exposure"
                                  else "a finite number >= 0")

    @classmethod
    def classic(cls, **changes: Any) -> Look:
        """The look before the filmic one (see the class docstring), e.g. to compare."""
        return cls(style="classic", **changes)


#: Renderer strings of Mesa's software rasterisers.
_SOFTWARE = ("llvmpipe", "softpipe", "swrast", "software rasterizer")


def leaf_anisotropy(gl_renderer: str, samples: int) -> float:
    """The leaf textures' anisotropic filtering for a driver and an MSAA sample count.

    8 (sharp leaves seen edge-on), except with MSAA on a software rasteriser: there Mesa's
    llvmpipe (22.3 measured) can spend seconds to minutes on one draw when depth-tested,
    sub-pixel-thin triangles (a distant twig, a leaf edge-on) sample an anisotropic texture
    (a 3000-leaf canopy's 4x-MSAA frame at 640x360: 72 s, 0.28 s with anisotropy off; one
    twig tube 0.004 px thick: 88 s against 0.18 s). Without MSAA it is not hit, and
    hardware GPUs filter anisotropically at no cost.
    """
    software = any(name in gl_renderer.lower() for name in _SOFTWARE)
    return 1.0 if software and samples > 1 else 8.0


def _mat_cols(m: NDArray) -> NDArray[np.float32]:
    """(N, 4, 4) row-major column-vector matrices → GLSL column-major float32 (N, 16)."""
    return np.ascontiguousarray(np.asarray(m, dtype=np.float32).transpose(0, 2, 1)).reshape(-1, 16)


def _u(prog: Any, name: str, value: Any) -> None:
    if name in prog:
        u = prog[name]
        if isinstance(value, np.ndarray) and value.shape == (4, 4):
            u.write(np.ascontiguousarray(value.T, dtype=np.float32).tobytes())
        else:
            u.value = value


def scene_bounds(scene: Any) -> NDArray[np.float64]:
    """Axis-aligned bounds ``(2, 3)`` of a scene at rest: branches and leaves."""
    lay = scene.layout
    spec = scene.leaf_spec
    reach = (spec.petiole_length + spec.lamina_length) * scene.leaf_scale
    tips = lay.leaf_rest[:, :3, 3] + reach[:, None] * lay.leaf_rest[:, :3, 2]
    ends = lay.branch_rest[:, :3, 3] + lay.branch_length[:, None] * lay.branch_rest[:, :3, 2]
    pts = np.concatenate([lay.leaf_rest[:, :3, 3], tips, lay.branch_rest[:, :3, 3], ends])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.5 * float(np.max(reach)) * 0.6
    lo, hi = lo - pad, hi + pad
    if lay.ground is not None:  # a tree on the ground: nothing of it below
        lo[1] = max(lo[1], lay.ground)
    return np.stack([lo, hi])


def scene_ground_y(scene: Any, look: Look, bounds: NDArray | None = None) -> float:
    """The ground plane's height (:attr:`Renderer.ground_y`), GL-free."""
    ground = scene.layout.ground
    if ground is not None:
        return float(ground)
    lo, hi = scene_bounds(scene) if bounds is None else bounds
    return float(lo[1] - look.ground_drop * 0.25 * float(np.linalg.norm(hi - lo)))


def sky_light(look: Look) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The filmic look's ambient light: the sky's on an upward normal (``sky_light`` x
    its cosine-weighted mean radiance) and the ground's bounce on a downward one (the
    ground's albedo x the sun and sky light it receives). GL-free."""
    from leafwind.render.ground import sky_irradiance

    d = np.asarray(look.sun_direction, dtype=np.float64)
    d /= np.linalg.norm(d)
    sky = look.sky_light * sky_irradiance(
        sun_direction=d, sun_color=look.sun_color, zenith=look.sky_zenith,
        horizon=look.sky_horizon, ground_color=look.ground_color)
    bounce = np.asarray(look.ground_color) * (
        sky + np.asarray(look.sun_color) * max(float(d[1]), 0.0))
    return tuple(map(float, sky)), tuple(map(float, bounce))


def scene_camera(scene: Any, size: tuple[int, int], look: Look | None = None) -> Camera:
    """The camera a render of ``scene`` at ``size`` uses by default: the scene's
    ``[camera]``, or one framed on its bounds for that aspect (GL-free; the web export
    shows the scene from it)."""
    bounds = scene_bounds(scene)
    cfg = getattr(scene, "config", None)
    cam = getattr(cfg, "camera", None)
    aspect = size[0] / size[1]
    span = float(np.linalg.norm(bounds[1] - bounds[0]))
    if cam is not None and "camera" in cfg.model_fields_set:
        dist = float(np.linalg.norm(np.subtract(cam.position, cam.target)))
        return Camera(eye=tuple(cam.position), target=tuple(cam.target), up=tuple(cam.up),
                      fov=float(cam.fov), near=max(1e-3, 0.05 * min(dist, span)),
                      far=max(100.0, 200 * span))
    return frame_bounds(bounds, aspect=aspect,
                        floor=scene_ground_y(scene, look or Look(), bounds))


@dataclass
class _Mesh:
    vbo: Any
    ibo: Any
    triangles: int


@dataclass
class _Stats:
    triangles: int = 0
    full_leaves: int = 0
    lod_leaves: int = 0      # cards
    mid_leaves: int = 0
    extra: dict = field(default_factory=dict)


#: Texels a side of the pose pass's noise texture (one row per channel): the size every
#: OpenGL 3.3 driver supports; a rig past it is posed on the CPU.
_NOISE_TEXELS = 16384


def _noise_channels(rig: Any) -> list[Any]:
    """Every distinct noise channel that drives ``rig``, in the noise texture's row order."""
    from leafwind.motion.packed import noise_channels

    return noise_channels(rig)


def _lattice_rows(drive: Any, chans: list[Any]) -> int | None:
    """The first noise-texture row of ``drive``'s gust lattice when its channels are
    consecutive rows (the pose pass reads node k at that row + k), else None."""
    from leafwind.motion.packed import lattice_first_row

    return lattice_first_row(drive, {id(ch): i for i, ch in enumerate(chans)})


class Renderer:
    """Render frames of a :class:`leafwind.scene.Scene`.

    Parameters
    ----------
    scene : leafwind.scene.Scene
    size : (int, int)
        Width, height in pixels.
    samples : int
        MSAA samples (clamped to what the driver offers; 0 or 1 for none).
    motion : {"gpu", "cpu"}
        Where the motion is evaluated (see the module docstring). ``"gpu"`` falls back to
        the CPU for rigs the pose pass cannot pose (a branch hanging on a leaf-bearing
        branch, or drives with different gust delays or places in the gust field);
        :attr:`motion_used` says which ran and :attr:`motion_fallback` why.
    shadows : bool
        Sun shadow map, soft: PCSS-lite, the penumbra widening with the distance from the
        occluder (``Look.shadow_softness``; 0 for a fixed-width PCF edge).
    shadow_size : int
        Shadow map resolution.
    detail : int
        Lamina grid refinement of the full-detail mesh (``lamina_mesh(detail=...)``).
    lod_pixels : float
        Leaves whose lamina spans fewer pixels than this at rest (its length over its
        distance from the eye, times the focal length in pixels) use the card: a
        4-triangle lamina, no petiole. 0: no cards.
    mid_pixels : float
        Leaves spanning at least ``lod_pixels`` but fewer than this use the middle level:
        a lamina of at most 16 triangles (``lamina_mesh(max_triangles=16)``, the same
        fold, curl and texture frame) on a 3-sided petiole (6 triangles); from this size
        up, the full lamina (``detail``) on an 8-sided petiole. 0: no middle level. A
        single leaf is always drawn in full. :attr:`lod_levels` says which leaf got which.
    camera : Camera, optional
        Default: the scene's camera, or one framed on the scene's bounds.
    ctx : moderngl.Context, optional
        Default: :func:`~leafwind.render.create_context`.
    """

    def __init__(self, scene: Any, *, size: tuple[int, int] = (1280, 720), samples: int = 4,
                 motion: str = "gpu", shadows: bool = True, shadow_size: int = 2048,
                 detail: int = 6, lod_pixels: float = 14.0, mid_pixels: float = 48.0,
                 camera: Camera | None = None, look: Look | None = None,
                 ctx: Any = None) -> None:
        import moderngl

        if motion not in MOTIONS:
            raise RenderError(param="motion", value=motion,
                              allowed="one of " + ", ".join(map(repr, MOTIONS)))
        w, h = self.size = check_frame_size(size, error=RenderError)
        self.scene = scene
        self.look = look or Look()
        self.rig = scene.rig
        self.spec = scene.leaf_spec
        self.leaf_scale = np.asarray(scene.leaf_scale, dtype=np.float64)
        self.n_leaves = len(self.rig.leaves)
        self.bounds = scene_bounds(scene)
        self.camera = camera or self._scene_camera(scene)
        self.camera.view()  # a degenerate camera fails here, before any output opens
        self._own_ctx = ctx is None
        self.ctx = create_context() if ctx is None else ctx
        ctx = self.ctx
        self.samples = max(0, min(int(samples), int(ctx.max_samples))) if samples > 1 else 0
        #: The leaf textures' anisotropic filtering: 8, or 1 (none) with MSAA on a software
        #: rasteriser (see :func:`leaf_anisotropy`).
        self.anisotropy = leaf_anisotropy(renderer_name(ctx), self.samples)
        self.shadows = bool(shadows)
        self.stats = _Stats()
        self._wanted_motion = motion
        #: Why GPU motion was asked for but not used (None when it was, or was not asked).
        self.motion_fallback: str | None = None
        self._choose_motion()
        self._lod_pixels = (float(lod_pixels), float(mid_pixels))
        # --- targets
        self._make_targets(w, h)
        self._shadow_tex = ctx.depth_texture((shadow_size, shadow_size))
        self._shadow_tex.compare_func = "<="
        self._shadow_tex.repeat_x = self._shadow_tex.repeat_y = False
        self._shadow_fbo = ctx.framebuffer(depth_attachment=self._shadow_tex)
        # The same depths, read raw (no compare) for the soft shadows' blocker search.
        self._shadow_raw = ctx.sampler(filter=(moderngl.NEAREST, moderngl.NEAREST),
                                       repeat_x=False, repeat_y=False, compare_func="")
        self._shadow_size = shadow_size
        self._light_radius = float(np.linalg.norm(self.bounds[1] - self.bounds[0])) / 2
        # --- meshes and texture
        from leafwind.geometry import lamina_mesh, petiole_mesh

        frame = scene.texture_frame  # the one frame of the uvs and the texture
        lam = lamina_mesh(self.spec.outline, petiole_length=self.spec.petiole_length,
                          detail=detail, fold=self.look.fold, curl=self.look.curl,
                          sides="upper", frame=frame)
        mid = lamina_mesh(self.spec.outline, petiole_length=self.spec.petiole_length,
                          max_triangles=16, fold=self.look.fold, curl=self.look.curl,
                          sides="upper", frame=frame)
        lod = lamina_mesh(self.spec.outline, petiole_length=self.spec.petiole_length,
                          max_triangles=4, sides="upper", frame=frame)
        pet = petiole_mesh(self.spec.petiole_base_radius, self.spec.petiole_top_radius,
                           self.spec.petiole_length, 8, 1)
        mid_pet = petiole_mesh(self.spec.petiole_base_radius, self.spec.petiole_top_radius,
                               self.spec.petiole_length, 3, 1)
        tube = petiole_mesh(1.0, 1.0, 1.0, 10, 1)
        #: The rest lamina meshes the draws use, by level of detail (``"lamina"`` full,
        #: ``"mid"``, ``"lod"`` the card), before the vertex shader's bend
        #: (:meth:`lamina_vertices`).
        self.lamina_meshes = {"lamina": lam, "mid": mid, "lod": lod}
        self._meshes = {k: self._upload(m) for k, m in
                        (("lamina", lam), ("mid", mid), ("lod", lod), ("petiole", pet),
                         ("mid_petiole", mid_pet), ("tube", tube))}
        self._texture, self._texture_lower = self._leaf_textures()
        self._ground_tex = None
        if self.look.style == "filmic":
            from leafwind.render.ground import default_ground_texture

            self._ground_tex = self._gl_texture(default_ground_texture(512), repeat=True)
            # Anisotropic filtering of a full-screen layer costs llvmpipe seconds a frame.
            software = any(n in renderer_name(ctx).lower() for n in _SOFTWARE)
            self._ground_tex.anisotropy = 1.0 if software else 8.0
        # --- LOD split (static: the camera does not move during a render)
        self._lod_split(*self._lod_pixels)
        # --- programs
        self._progs: dict[tuple[str, bool], Any] = {
            ("static", shadow): self._program(shadow) for shadow in (False, True)}
        self._pose_progs: dict[str, Any] = {}
        self._sky = ctx.program(vertex_shader=self._source("sky.vert"),
                                fragment_shader=self._source("sky.frag"))
        self._sky_vao = ctx.vertex_array(self._sky, [])
        #: Weight of the previous noise tables (the viewer's cross-fade, see update_scene).
        self.prev_weight = 0.0
        self._prev_tex: tuple[Any, Any] | None = None
        self._setup_instances()
        self._moderngl = moderngl

    # ------------------------------------------------------------------ setup
    def _scene_camera(self, scene: Any) -> Camera:
        return scene_camera(scene, self.size, self.look)

    def _gpu_unsupported(self) -> str | None:
        """Why the pose pass cannot pose this rig (None: it can)."""
        br = self.rig.branches
        bearing = np.zeros(len(br), dtype=bool)
        bearing[np.unique(self.rig.branch_index)] = True
        par = br.parent
        # A leaf-bearing branch's parent, and every structural branch's parent, must be
        # structural (or the world): then the CPU poses a bounded set of branches.
        bad = np.flatnonzero((par >= 0) & bearing[np.maximum(par, 0)])
        if bad.size:
            b = int(bad[0])
            kind = "leaf-bearing" if bearing[b] else "structural"
            return (f"{kind} branch {b} hangs on leaf-bearing branch {int(par[b])} "
                    f"({bad.size} such branches)")
        drives = self.rig.leaves.drives
        if not all(np.array_equal(d.delay, drives[0].delay) for d in drives):
            return "the leaves' X, Y and R drives have different gust delays"
        chans = _noise_channels(self.rig)
        for who, group in (("leaves'", drives), ("branches'", br.drives or ())):
            gusty = [d for d in group if d.gust_weight > 0]
            if not all(np.array_equal(d.gust_node, gusty[0].gust_node)
                       and np.array_equal(d.gust_frac, gusty[0].gust_frac) for d in gusty):
                return f"the {who} drives read the gust field at different places"
            if not all(_lattice_rows(d, chans) is not None for d in gusty):
                return f"the {who} gust lattice is not a run of distinct channels"
        width = max(c.table.size for c in chans)
        if width > _NOISE_TEXELS or len(chans) > _NOISE_TEXELS:
            # A channel of period P holds about 8·P samples: P > 2048 s is past a row.
            return (f"its noise tables ({len(chans)} x {width} samples) exceed a texture's "
                    f"{_NOISE_TEXELS} texels a side")
        return None

    def _choose_motion(self) -> None:
        self.motion = self._wanted_motion
        self.motion_fallback = None
        if self.motion == "gpu":
            self.motion_fallback = self._gpu_unsupported()
            if self.motion_fallback is not None:
                self.motion = "cpu"

    @property
    def motion_used(self) -> str:
        """Where the motion is evaluated now: ``"gpu"`` or ``"cpu"``.

        ``"cpu"`` when asked for, or when GPU motion was asked for but the rig is one the
        pose pass cannot pose; :attr:`motion_fallback` then says why.
        """
        return self.motion

    def _upload(self, mesh: Any) -> _Mesh:
        data = np.concatenate([mesh.positions, mesh.normals, mesh.uvs], axis=1)
        vbo = self.ctx.buffer(np.ascontiguousarray(data, dtype=np.float32).tobytes())
        ibo = self.ctx.buffer(np.ascontiguousarray(mesh.indices, dtype=np.uint32).tobytes())
        return _Mesh(vbo, ibo, mesh.triangle_count)

    def _leaf_textures(self) -> tuple[Any, Any | None]:
        """The lamina's upper and lower side textures, from the scene (its one owner).

        A texture file or photo gives the upper side only: the lower side is then ``None``
        and the shader pales the upper image for back faces.
        """
        upper = self.scene.leaf_texture("upper", resolution=512)
        lower = self.scene.leaf_texture("lower", resolution=512)
        return self._gl_texture(upper), None if lower is None else self._gl_texture(lower)

    def _gl_texture(self, img: NDArray, *, repeat: bool = False) -> Any:
        tex = self.ctx.texture((img.shape[1], img.shape[0]), 4, np.ascontiguousarray(img).tobytes())
        tex.build_mipmaps()
        tex.filter = (self._mgl().LINEAR_MIPMAP_LINEAR, self._mgl().LINEAR)
        tex.anisotropy = self.anisotropy
        tex.repeat_x = tex.repeat_y = repeat
        return tex

    def _source(self, program: str, *names: str) -> str:
        """``S.source`` (GLSL 3.30) with the look's style (``CLASSIC`` for the classic
        look)."""
        return S.source(program, "glsl330", *names,
                        *(["CLASSIC"] if self.look.style == "classic" else []))

    @staticmethod
    def _mgl() -> Any:
        import moderngl

        return moderngl

    def _lod_split(self, card: float, mid: float) -> None:
        """Each leaf's level of detail from its lamina's projected size at rest (pixels):
        below ``card`` the card, below ``mid`` the middle level, else full."""
        n = self.n_leaves
        pos = self.scene.layout.leaf_rest[:, :3, 3]
        dist = np.maximum(self.camera.distance(pos), 1e-6)
        focal = self.size[1] / (2 * math.tan(math.radians(self.camera.fov) / 2))
        px = focal * self.spec.lamina_length * self.leaf_scale / dist
        level = np.zeros(n, dtype=np.int8)
        if n > 1:
            if mid > 0:
                level[px < mid] = 1
            if card > 0:
                level[px < card] = 2
        self._leaf_pixels = np.broadcast_to(px, (n,)).astype(np.float64)
        self._lod_level = level
        self._full_idx = np.flatnonzero(level == 0)
        self._mid_idx = np.flatnonzero(level == 1)
        self._lod_idx = np.flatnonzero(level == 2)
        self.stats.full_leaves = int(self._full_idx.size)
        self.stats.mid_leaves = int(self._mid_idx.size)
        self.stats.lod_leaves = int(self._lod_idx.size)

    @property
    def lod_levels(self) -> NDArray[np.int8]:
        """Each leaf's level of detail, ``(L,)``: an index into :data:`LOD_LEVELS` (0 full,
        1 middle, 2 card), from :attr:`leaf_pixels` and the two thresholds."""
        return self._lod_level.copy()

    @property
    def leaf_pixels(self) -> NDArray[np.float64]:
        """Each lamina's projected length at rest, pixels, ``(L,)``: what the level of
        detail is chosen by (lamina length x scale / distance x focal length)."""
        return self._leaf_pixels.copy()

    def _program(self, shadow: bool) -> Any:
        vs = self._source("draw.vert", *(["SHADOW"] if shadow else []))
        fs = self._source("shadow.frag" if shadow else "lit.frag")
        try:
            return self.ctx.program(vertex_shader=vs, fragment_shader=fs)
        except Exception as exc:  # the driver's compile log
            raise RenderError(f"shader compile failed ({'shadow' if shadow else 'main'}): "
                              f"{exc}") from None

    def _pose_program(self, part: str) -> Any:
        """The pose pass of ``part`` (``"leaf"`` or ``"twig"``), compiled once."""
        flutter = part == "leaf" and self._flutter_on
        key = part + ("+flutter" if flutter else "")
        if key not in self._pose_progs:
            out = [f"tf_c{i}" for i in range(4)]
            if part == "leaf":
                out += [f"tf_p{i}" for i in range(4)]
            if flutter:
                out.append("tf_bend")
            names = ["PART_LEAF" if part == "leaf" else "PART_TWIG"] + (["FLUTTER"] * flutter)
            vs = S.source("pose.vert", "glsl330", *names)
            try:
                self._pose_progs[key] = self.ctx.program(vertex_shader=vs, varyings=out)
            except Exception as exc:  # the driver's compile log
                raise RenderError(f"shader compile failed (pose pass, {part}): {exc}") from None
        return self._pose_progs[key]

    @property
    def _flutter_on(self) -> bool:
        return getattr(self.rig, "flutter", None) is not None

    def lamina_frame(self) -> tuple[float, float, float]:
        """:attr:`leafwind.geometry.LeafSpec.lamina_frame` of the scene's leaf: the frame
        the vertex shader bends every lamina level of detail in (``u_lamina``)."""
        return self.spec.lamina_frame

    # ---------------------------------------------------------------- instances
    def _setup_instances(self) -> None:
        br = self.rig.branches
        nb = len(br)
        size = np.zeros((nb, 4), dtype=np.float32)
        size[:, 0] = br.thickness / 2
        size[:, 1] = br.length
        size[:, 2] = self.scene.layout.top_ratio
        self._vaos: list[tuple[str, Any, Any, int, str]] = []  # (part, vao, prog, n, mesh)
        self._dyn: dict[str, Any] = {}
        self._inst_bufs: list[Any] = []
        self._pose_passes: list[tuple[Any, Any, Any, int]] = []  # (prog, vao, out, n)
        self._pose_out: dict[str, Any] = {}
        if self.motion == "cpu":
            self._setup_cpu(size)
        else:
            self._setup_gpu(size)

    def _vao(self, prog: Any, mesh: str, inst: list[tuple[Any, str, list[str]]]) -> Any:
        m = self._meshes[mesh]
        content = [(m.vbo, "3f 3f 2f", "in_pos", "in_normal", "in_uv")]
        for buf, fmt, attrs in inst:
            content.append((buf, fmt + " /i", *attrs))
            self._inst_bufs.append(buf)  # released by update_scene
        return self.ctx.vertex_array(prog, content, index_buffer=m.ibo, index_element_size=4,
                                     skip_errors=True)

    def _zero_sizes(self, n: int) -> Any:
        """A buffer of ``n`` zero ``i_size`` rows (at least one): the leaves' sizes."""
        return self.ctx.buffer(np.zeros((max(n, 1), 4), np.float32).tobytes())

    #: Per level of detail: (its leaves' key, lamina mesh, petiole mesh or None).
    _KINDS = (("full", "lamina", "petiole"), ("mid", "mid", "mid_petiole"), ("lod", "lod", None))

    def _kind_idx(self, key: str) -> NDArray[np.intp]:
        return {"full": self._full_idx, "mid": self._mid_idx, "lod": self._lod_idx}[key]

    def _setup_cpu(self, size: NDArray) -> None:
        ctx = self.ctx
        nb = len(self.rig.branches)
        self._dyn = {"branch": ctx.buffer(reserve=nb * 64)}
        bsize = ctx.buffer(size.tobytes())
        self._inst_bufs.append(bsize)
        parts = []
        for key, lam, pet in self._KINDS:
            cnt = self._kind_idx(key).size
            self._dyn[key] = ctx.buffer(reserve=max(cnt, 1) * 64)
            # The blades' (bend, curl, 0, 0), uploaded each frame with flutter on.
            self._dyn[key + "_bend"] = ctx.buffer(reserve=max(cnt, 1) * 16)
            zeros = self._zero_sizes(cnt)
            # Released by update_scene even where no draw uses them (no leaves of a kind).
            self._inst_bufs.append(zeros)
            parts.append(("lamina", lam, self._dyn[key], zeros, cnt, key + "_bend"))
            if pet is not None:
                self._dyn[key + "_pet"] = ctx.buffer(reserve=max(cnt, 1) * 64)
                parts.append(("petiole", pet, self._dyn[key + "_pet"], zeros, cnt, None))
        parts.append(("bark", "tube", self._dyn["branch"], bsize, nb, None))
        for shadow in (False, True):
            prog = self._progs[("static", shadow)]
            for part, mesh, mats, sz, n, bend in parts:
                if n == 0:
                    continue
                inst = [(mats, "16f", ["i_model"]), (sz, "4f", ["i_size"])]
                if bend is not None and self._flutter_on:
                    inst.append((self._dyn[bend], "4f", ["i_bend"]))
                vao = self._vao(prog, mesh, inst)
                self._vaos.append((part, vao, prog, n, "shadow" if shadow else "main"))

    def _noise_textures(self, pk: Any) -> None:
        """The packed noise tables and channel info as the pose pass's textures."""
        nc, width = pk.noise.shape[:2]
        if width > _NOISE_TEXELS or nc > _NOISE_TEXELS:  # _gpu_unsupported fell back
            raise RenderError(f"noise tables too large for a texture: {nc} x {width}")
        self._noise_tex = self.ctx.texture((width, nc), 2, pk.noise.tobytes(), dtype="f4")
        self._chan_tex = self.ctx.texture((nc, 1), 4, pk.chan_info.tobytes(), dtype="f4")
        for t in (self._noise_tex, self._chan_tex):
            t.filter = (self._mgl().NEAREST, self._mgl().NEAREST)

    def _setup_gpu(self, size: NDArray) -> None:
        from leafwind.motion import BranchPoser, BranchSet
        from leafwind.motion.packed import pack_rig

        ctx = self.ctx
        rig = self.rig
        br = rig.branches
        nb = len(br)
        # Everything the pose pass reads, GL-free (leafwind.motion.packed).
        pk = self._packed = pack_rig(self.rig, leaf_scale=self.leaf_scale,
                                     petiole_length=self.spec.petiole_length,
                                     top_ratio=self.scene.layout.top_ratio)
        self._noise_textures(pk)
        # Drives' shared channels as uniforms: per name, one value per axis.
        self._leaf_mix = tuple([float(v) for v in r] for r in pk.leaf_mix)
        self._twig_mix = tuple([float(v) for v in r] for r in pk.twig_mix)
        bdr = br.drives
        # Structural branches (not leaf-bearing): posed on the CPU, a bounded set.
        struct = pk.struct_index
        self._struct_set = None
        self._struct_poses: BranchPoser | None = None
        if struct.size:
            remap = -np.ones(nb, dtype=np.intp)
            remap[struct] = np.arange(struct.size)
            par = np.where(br.parent[struct] >= 0, remap[np.maximum(br.parent[struct], 0)], -1)
            sub_drives = None
            if bdr is not None:
                sub_drives = tuple(d.take(struct) for d in bdr)
            self._struct_set = BranchSet(par, br.rest_world[struct], br.length[struct],
                                         br.thickness[struct], br.amplitude[struct], sub_drives)
            self._struct_poses = BranchPoser(self._struct_set)
        ns = max(struct.size, 1)
        self._struct_tex = ctx.texture((4, ns), 4, _mat_cols(np.tile(np.eye(4), (ns, 1, 1)))
                                       .tobytes(), dtype="f4")
        self._struct_tex.filter = (self._mgl().NEAREST, self._mgl().NEAREST)
        tw_idx = pk.twig_index
        # The twig texture holds ``per_row`` twigs (4 texels each) per row, so that it
        # stays within the 16384-texel limit of a side for any number of twigs.
        limit = int(ctx.info.get("GL_MAX_TEXTURE_SIZE", 16384))
        self._twigs_per_row = max(1, -(-tw_idx.size // limit))
        if 4 * self._twigs_per_row > limit:
            raise RenderError(f"too many twigs for the GPU's textures: {tw_idx.size}")
        leaf = pk.leaf_records()
        leaf_attrs = ["i_att0", "i_att1", "i_att2", "i_amp", "i_disp", "i_chan", "i_off",
                      "i_gust"]
        fmts = ["4f"] * 7 + ["2f"]
        fs = rig.flutter
        if fs is not None:  # the FLUTTER pose pass: rows, offsets, pivot, amplitudes
            leaf_attrs += ["i_fchan", "i_foff", "i_famp"]
            fmts += ["4f"] * 3
        fmt = " ".join(fmts)
        bufs = {key: ctx.buffer(leaf[self._kind_idx(key)].tobytes())
                for key, *_ in self._KINDS if self._kind_idx(key).size}
        # Twig tubes (leaf-bearing) on the GPU; structural branches as CPU matrices.
        twig_buf = ctx.buffer(pk.twig_records().tobytes())
        ssize = ctx.buffer(np.ascontiguousarray(size[struct] if struct.size else size[:1])
                           .tobytes())
        self._dyn["struct"] = ctx.buffer(reserve=ns * 64)
        self._struct_idx = struct
        nt = tw_idx.size
        self._twig_idx = tw_idx
        # The pose pass: one point per leaf / twig, its matrices captured by transform
        # feedback (lamina then petiole, 128 bytes a leaf; 64 bytes a twig) into the
        # buffers the draws read as i_model.
        # The parameters are per-vertex here (one point per leaf, not one instance per
        # leaf): a software rasteriser shades vertices in SIMD batches but instances one
        # by one (10x slower on llvmpipe).
        p_leaf, p_twig = self._pose_program("leaf"), self._pose_program("twig")
        per_row = self._twigs_per_row
        rows_tw = max(1, -(-nt // per_row))
        if nt:  # first: the leaves read their twig's matrix from it (_pose_pass)
            out = self._pose_out["twig"] = ctx.buffer(reserve=rows_tw * per_row * 64)
            vao = ctx.vertex_array(p_twig, [(twig_buf, " ".join(["4f"] * 6) + " 2f", "i_tr0",
                                             "i_tr1", "i_tr2", "i_tw", "i_toff", "i_size",
                                             "i_gust")],
                                   skip_errors=True)
            self._pose_passes.append((p_twig, vao, out, nt))
            self._inst_bufs.append(out)
        self._twig_tex = ctx.texture((4 * per_row, rows_tw), 4, dtype="f4")
        self._twig_tex.filter = (self._mgl().NEAREST, self._mgl().NEAREST)
        #: Bytes a leaf of the pose pass's output: lamina and petiole matrices, then with
        #: flutter the lamina's (bend, curl, 0, 0).
        self._leaf_stride = 144 if fs is not None else 128
        for key in bufs:
            cnt = self._kind_idx(key).size
            out = self._pose_out[key] = ctx.buffer(reserve=cnt * self._leaf_stride)
            vao = ctx.vertex_array(p_leaf, [(bufs[key], fmt, *leaf_attrs)], skip_errors=True)
            self._pose_passes.append((p_leaf, vao, out, cnt))
            self._inst_bufs += [bufs[key], out]
        tsize_buf = ctx.buffer(np.ascontiguousarray(size[tw_idx] if nt else size[:1]).tobytes())
        # Released by update_scene even where no draw or pass uses them (no leaves of a
        # kind, no structural branches, no twigs).
        self._inst_bufs += [tsize_buf, ssize, twig_buf]
        lam_fmt, lam_attrs, pet_fmt = "16f 64x", ["i_model"], "64x 16f"
        if fs is not None:  # the lamina's matrix and its bend, the petiole's matrix
            lam_fmt, lam_attrs, pet_fmt = "16f 64x 4f", ["i_model", "i_bend"], "64x 16f 16x"
        parts = []
        for key, lam, pet in self._KINDS:
            cnt = self._kind_idx(key).size
            zeros = self._zero_sizes(cnt)
            self._inst_bufs.append(zeros)
            parts.append(("lamina", lam, key, lam_fmt, zeros, cnt))
            if pet is not None:
                parts.append(("petiole", pet, key, pet_fmt, zeros, cnt))
        parts.append(("bark", "tube", "twig", "16f", tsize_buf, nt))
        for shadow in (False, True):
            tag = "shadow" if shadow else "main"
            prog = self._progs[("static", shadow)]
            for part, mesh, key, mfmt, sz, cnt in parts:
                if cnt:
                    attrs = lam_attrs if part == "lamina" else ["i_model"]
                    vao = self._vao(prog, mesh, [(self._pose_out[key], mfmt, attrs),
                                                 (sz, "4f", ["i_size"])])
                    self._vaos.append((part, vao, prog, cnt, tag))
            if struct.size:
                vao = self._vao(prog, "tube", [(self._dyn["struct"], "16f", ["i_model"]),
                                               (ssize, "4f", ["i_size"])])
                self._vaos.append(("bark", vao, prog, struct.size, tag))

    # ---------------------------------------------------------------- per frame
    def _update(self, t: float) -> None:
        if self.motion == "cpu":
            from leafwind.motion import mat_petiole_straight

            p = self.rig.poses(np.array([t]))
            s = self.leaf_scale
            sm = np.zeros((self.n_leaves, 4, 4))
            sm[:, 0, 0] = sm[:, 1, 1] = sm[:, 2, 2] = s
            sm[:, 3, 3] = 1.0
            world = p.world[:, 0] @ sm
            for key, _, pet_mesh in self._KINDS:
                idx = self._kind_idx(key)
                if not idx.size:
                    continue
                self._dyn[key].write(_mat_cols(world[idx]).tobytes())
                if pet_mesh is not None:
                    local = p.local[idx, 0].copy()
                    local[:, :3, 3] /= s[idx, None]
                    pet = p.base[idx, 0] @ mat_petiole_straight(
                        local, self.spec.petiole_length) @ sm[idx]
                    self._dyn[key + "_pet"].write(_mat_cols(pet).tobytes())
            self._dyn["branch"].write(_mat_cols(p.branch[:, 0]).tobytes())
            if p.bend is not None:
                bend = np.zeros((self.n_leaves, 4), np.float32)
                bend[:, :2] = p.bend[:, 0]
                for key, *_ in self._KINDS:
                    idx = self._kind_idx(key)
                    if idx.size:
                        self._dyn[key + "_bend"].write(bend[idx].tobytes())
        else:
            if self._struct_poses is not None:
                cols = _mat_cols(self._struct_poses.at(t))
                self._struct_tex.write(cols.tobytes())
                self._dyn["struct"].write(cols.tobytes())

    def _pose_pass(self, t: float) -> None:
        """GPU motion: every leaf's and twig's matrices at ``t``, by transform feedback
        (the textures must be bound). Constant CPU work: one call per pass."""
        if not self._pose_passes:
            return
        self._fbo.use()  # EGL without a surface has no default framebuffer to bind
        mgl = self._mgl()
        for prog, vao, out, n in self._pose_passes:
            self._set_motion(prog, t)
            vao.transform(out, mode=mgl.POINTS, vertices=n)
            if out is self._pose_out.get("twig"):  # the twigs come first
                self._twig_tex.write(out)
                self._twig_tex.use(9)

    def _light_vp(self) -> NDArray:
        lo, hi = self.bounds
        centre = (lo + hi) / 2
        radius = self._light_radius
        d = np.asarray(self.look.sun_direction, dtype=np.float64)
        d /= np.linalg.norm(d)
        view = mat_look_at(centre + d * radius * 3, centre)
        return mat_ortho(radius, radius, radius * 1.0, radius * 5.0) @ view

    def _set_common(self, prog: Any, vp: NDArray, light_vp: NDArray) -> None:
        """The draws' uniforms: camera, light, look, shadow, and the texture units."""
        look = self.look
        d = np.asarray(look.sun_direction, dtype=np.float64)
        d /= np.linalg.norm(d)
        _u(prog, "u_viewproj", vp)
        _u(prog, "u_light_vp", light_vp)
        _u(prog, "u_sun_dir", tuple(d))
        _u(prog, "u_sun_color", look.sun_color)
        _u(prog, "u_sky_zenith", look.sky_zenith)
        _u(prog, "u_sky_horizon", look.sky_horizon)
        _u(prog, "u_ground_color", look.ground_color)
        _u(prog, "u_eye", tuple(float(x) for x in self.camera.eye))
        _u(prog, "u_shadow_texel", 1.0 / self._shadow_size)
        _u(prog, "u_shadow_on", int(self.shadows))
        span = float(np.linalg.norm(self.bounds[1] - self.bounds[0]))
        texel = self._light_radius * 2 / self._shadow_size
        _u(prog, "u_penumbra", max(1.0, 0.004 * span / texel))
        # Light depth in [0, 1] spans 4 light radii = 2 * shadow_size texels (_light_vp).
        _u(prog, "u_shadow_depth", 8)
        _u(prog, "u_pcss_scale", 2.0 * self.look.shadow_softness * self._shadow_size)
        _u(prog, "u_pcss_min", 1.5)
        _u(prog, "u_pcss_max", max(2.0, 0.02 * span / texel))
        _u(prog, "u_ground_scale", 0.35 * span)
        _u(prog, "u_fog_start", look.fog * span)
        _u(prog, "u_fog_end", look.fog * span * 8)
        if look.style == "filmic":
            amb_sky, amb_ground = self._sky_light
            _u(prog, "u_amb_sky", amb_sky)
            _u(prog, "u_amb_ground", amb_ground)
            _u(prog, "u_fog_density", float(look.fog_density))
            _u(prog, "u_exposure", float(look.exposure))
            _u(prog, "u_sun_cos", math.cos(math.radians(look.sun_size)))
            _u(prog, "u_leaf_trans", tuple(float(x) for x in look.leaf_transmission))
        # Texture units: 0 leaf (upper side), 1 shadow, 2 noise, 3 channel info,
        # 4 structural poses, 5-6 previous noise, 7 leaf lower side, 8 shadow depth,
        # 9 this frame's twig matrices (the pose pass), 10 the ground's detail.
        _u(prog, "u_ground_tex", 10)
        _u(prog, "u_tex", 0)
        _u(prog, "u_tex_lower", 7)
        _u(prog, "u_two_sided", int(self._texture_lower is not None))
        _u(prog, "u_shadow", 1)

    def _set_motion(self, prog: Any, t: float) -> None:
        """The pose pass's uniforms: time, the drives' shared channels, the noise tables'
        texture units and the cross-fade."""
        _u(prog, "u_time", float(t))
        for pre, mix in (("u_leaf_", self._leaf_mix), ("u_twig_", self._twig_mix)):
            for name, val in zip(("common", "cw", "gust", "gw", "gk"), mix, strict=True):
                _u(prog, pre + name, tuple(val))
        _u(prog, "u_noise", 2)
        _u(prog, "u_chan", 3)
        _u(prog, "u_struct", 4)
        _u(prog, "u_twig_tex", 9)
        _u(prog, "u_twigs_per_row", self._twigs_per_row)
        _u(prog, "u_noise_prev", 5)
        _u(prog, "u_chan_prev", 6)
        _u(prog, "u_prev_weight", float(self.prev_weight) if self._prev_tex else 0.0)
        if self._flutter_on:
            _u(prog, "u_flutter_lag", float(self.rig.flutter.lag))
            _u(prog, "u_flutter_step", float(self.rig.flutter.step))

    @property
    def _sky_light(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        look = self.look
        key = (look.sun_direction, look.sun_color, look.sky_zenith, look.sky_horizon,
               look.ground_color, look.sky_light)
        if getattr(self, "_sky_light_key", None) != key:
            self._sky_light_key = key
            self._sky_light_val = sky_light(look)
        return self._sky_light_val

    def _bind(self) -> None:
        self._texture.use(0)
        if self._ground_tex is not None:
            self._ground_tex.use(10)
        (self._texture if self._texture_lower is None else self._texture_lower).use(7)
        self._shadow_tex.use(1)
        self._shadow_tex.use(8)
        self._shadow_raw.use(8)
        if self.motion == "gpu":
            self._noise_tex.use(2)
            self._chan_tex.use(3)
            self._struct_tex.use(4)
            prev = self._prev_tex or (self._noise_tex, self._chan_tex)
            prev[0].use(5)
            prev[1].use(6)

    def _draw(self, pass_: str, vp: NDArray, light_vp: NDArray) -> None:
        colours = {"petiole": self.look.petiole_color, "bark": self.look.bark_color}
        for part, vao, prog, n, tag in self._vaos:
            if tag != pass_:
                continue
            self._set_common(prog, vp, light_vp)
            _u(prog, "u_part", {"lamina": 0, "petiole": 1, "bark": 2}[part])
            _u(prog, "u_color", colours.get(part, (0.0, 0.0, 0.0)))
            _u(prog, "u_bend_on", int(part == "lamina" and self._flutter_on))
            _u(prog, "u_lamina", self.lamina_frame())
            vao.render(self._mgl().TRIANGLES, instances=n)

    def render(self, t: float) -> NDArray[np.uint8]:
        """The frame at time ``t`` (s): ``(H, W, 3)`` uint8 sRGB, row 0 at the top."""
        self.render_to_fbo(t)
        return self.read()

    def render_to_fbo(self, t: float) -> None:
        """Render the frame at ``t`` into the (resolved) framebuffer, without reading it."""
        ctx = self.ctx
        mgl = self._mgl()
        self._update(float(t))
        light_vp = self._light_vp()
        ctx.enable(mgl.DEPTH_TEST)
        ctx.disable(mgl.CULL_FACE)
        self._bind()
        if self.motion == "gpu":
            self._pose_pass(float(t))
        if self.shadows:
            self._shadow_fbo.use()
            self._shadow_fbo.clear(depth=1.0)
            ctx.viewport = (0, 0, self._shadow_size, self._shadow_size)
            self._draw("shadow", light_vp, light_vp)
        self._fbo.use()
        ctx.viewport = (0, 0, *self.size)
        self._fbo.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
        vp = self.camera.projection(self.size[0] / self.size[1]) @ self.camera.view()
        self._bind()
        self._set_common(self._sky, vp, light_vp)
        _u(self._sky, "u_inv_viewproj", np.linalg.inv(vp))
        _u(self._sky, "u_ground_y", float(self.ground_y))
        _u(self._sky, "u_ground_on", float(self.look.ground))
        self._sky_vao.render(mgl.TRIANGLES, vertices=3)
        self._draw("main", vp, light_vp)
        if self.samples:
            ctx.copy_framebuffer(self._resolve, self._fbo)

    def silhouette(self, t: float) -> NDArray[np.bool_]:
        """Which pixels a leaf covers in the frame at ``t``: ``(H, W)`` bool, row 0 at the
        top.

        The frame's camera, motion, levels of detail and draws (laminae with their bend
        and alpha test, petioles; bark occludes but is not a leaf), into a target without
        multisampling, unlit: no sky, fog or tone mapping. The web page's
        ``setSilhouette(true)`` draws the same mask, so the two can be compared pixel
        by pixel (intersection over union).
        """
        ctx = self.ctx
        mgl = self._mgl()
        w, h = self.size
        color = ctx.renderbuffer((w, h), 4)
        depth = ctx.depth_renderbuffer((w, h))
        fbo = ctx.framebuffer([color], depth)
        try:
            self._update(float(t))
            ctx.enable(mgl.DEPTH_TEST)
            ctx.disable(mgl.CULL_FACE)
            self._bind()
            if self.motion == "gpu":
                self._pose_pass(float(t))
            fbo.use()
            ctx.viewport = (0, 0, w, h)
            fbo.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
            vp = self.camera.projection(w / h) @ self.camera.view()
            self._bind()
            progs = {prog for _, _, prog, _, tag in self._vaos if tag == "main"}
            for prog in progs:
                _u(prog, "u_silhouette", 1)
            try:
                self._draw("main", vp, self._light_vp())
            finally:
                for prog in progs:
                    _u(prog, "u_silhouette", 0)
            data = fbo.read(components=1, alignment=1)
        finally:
            for obj in (fbo, color, depth):
                obj.release()
        return (np.frombuffer(data, np.uint8).reshape(h, w) > 127)[::-1].copy()

    @property
    def ground_y(self) -> float:
        """The ground plane's height: the layout's ground (trees stand at y = 0), else
        ``Look.ground_drop`` scene sizes below the scene."""
        return scene_ground_y(self.scene, self.look, self.bounds)

    @property
    def triangles_per_frame(self) -> int:
        """Triangles of one frame's main pass (the shadow pass draws as many again)."""
        m = self._meshes
        st = self.stats
        n = st.full_leaves * (m["lamina"].triangles + m["petiole"].triangles)
        n += st.mid_leaves * (m["mid"].triangles + m["mid_petiole"].triangles)
        return n + st.lod_leaves * m["lod"].triangles + len(self.rig.branches) * \
            m["tube"].triangles

    # ------------------------------------------------------------ live updates
    def update_scene(self, scene: Any, *, fade: bool = False) -> None:
        """Show ``scene`` from now on, keeping the programs, meshes, texture and targets.

        For the interactive viewer: a changed wind, motion parameter or layout re-uploads
        the per-leaf parameters and the noise tables only (milliseconds, no shader
        compile). The leaf shape and look must be the same as the current scene's.

        With ``fade`` (GPU motion, same channel layout), the previous noise tables stay
        bound and :attr:`prev_weight` (set here to 1) mixes them into every channel's value;
        lower it to 0 over a few frames for a change without a jump in the motion.
        """
        # The old tables are detached: the new scene makes its own (GPU motion) or none
        # (CPU motion); they then become the fade's previous tables or are released.
        old_tex = (getattr(self, "_noise_tex", None), getattr(self, "_chan_tex", None))
        self._release_instances(keep_noise=True)
        self._noise_tex = self._chan_tex = None
        if self._prev_tex is not None:  # an unfinished fade: never the current tables
            for t in self._prev_tex:
                t.release()
            self._prev_tex = None
        self.scene = scene
        self.rig = scene.rig
        self.leaf_scale = np.asarray(scene.leaf_scale, dtype=np.float64)
        self.n_leaves = len(self.rig.leaves)
        self.bounds = scene_bounds(scene)
        self._light_radius = float(np.linalg.norm(self.bounds[1] - self.bounds[0])) / 2
        self._choose_motion()
        self._lod_split(*self._lod_pixels)
        self._setup_instances()
        new_tex = (self._noise_tex, self._chan_tex)
        same = all(t is not None for t in (*old_tex, *new_tex)) and \
            tuple(t.size for t in new_tex) == tuple(t.size for t in old_tex)
        if fade and same:
            self._prev_tex = old_tex  # type: ignore[assignment]
            self.prev_weight = 1.0
        else:
            self.prev_weight = 0.0
            for t in old_tex:
                if t is not None:
                    t.release()

    def _release_instances(self, *, keep_noise: bool = False) -> None:
        seen: set[int] = set()
        for _, vao, *_ in getattr(self, "_vaos", ()):
            vao.release()
        for _, vao, *_ in getattr(self, "_pose_passes", ()):
            vao.release()
        for buf in [*getattr(self, "_dyn", {}).values(), *getattr(self, "_inst_bufs", ())]:
            if buf is not None and id(buf) not in seen:
                seen.add(id(buf))
                buf.release()
        self._vaos, self._dyn, self._inst_bufs = [], {}, []
        self._pose_passes, self._pose_out = [], {}
        for name in ("_struct_tex", "_twig_tex"):
            if getattr(self, name, None) is not None:
                getattr(self, name).release()
                setattr(self, name, None)
        if not keep_noise:
            self._release_noise_textures()

    def _release_noise_textures(self) -> None:
        for name in ("_noise_tex", "_chan_tex"):
            tex = getattr(self, name, None)
            if tex is not None:
                tex.release()
                setattr(self, name, None)

    def resize(self, size: tuple[int, int]) -> None:
        """New target size in pixels (the viewer's window was resized)."""
        w, h = check_frame_size(size, error=RenderError)
        if (w, h) == self.size:
            return
        for obj in (self._fbo, self._color_rb, self._depth_rb):
            obj.release()
        if self.samples:
            self._resolve.release()
            self._resolve_rb.release()
        self.size = (w, h)
        self._make_targets(w, h)

    def _make_targets(self, w: int, h: int) -> None:
        """The multisampled colour/depth target and, with MSAA, its resolve target."""
        ctx = self.ctx
        self._color_rb = ctx.renderbuffer((w, h), 4, samples=self.samples)
        self._depth_rb = ctx.depth_renderbuffer((w, h), samples=self.samples)
        self._fbo = ctx.framebuffer([self._color_rb], self._depth_rb)
        if self.samples:
            self._resolve_rb = ctx.renderbuffer((w, h), 4)
            self._resolve = ctx.framebuffer([self._resolve_rb])
        else:
            self._resolve = self._fbo

    def read(self) -> NDArray[np.uint8]:
        """The last rendered frame: ``(H, W, 3)`` uint8 sRGB, row 0 at the top."""
        w, h = self.size
        data = self._resolve.read(components=3, alignment=1)
        return np.frombuffer(data, dtype=np.uint8).reshape(h, w, 3)[::-1]

    def blit(self, target: Any, viewport: tuple[int, int, int, int] | None = None) -> None:
        """Copy the last rendered frame into ``target`` (e.g. a window's ``ctx.screen``)."""
        if viewport is None or tuple(viewport[2:]) == self.size:
            self.ctx.copy_framebuffer(target, self._resolve)
            return
        raise RenderError(f"blit needs a target of the renderer's size {self.size}, "
                          f"got {viewport[2:]}")

    # ------------------------------------------------------------- parity check
    def gpu_matrices(self, t: float) -> dict[str, NDArray[np.float64]]:
        """The world matrices the pose pass computes at ``t``, read back from the very
        buffers the draws read: ``"lamina"`` ``(L, 4, 4)`` in leaf order (``world ·
        diag(s, s, s, 1)``), ``"petiole"`` ``(L, 4, 4)`` (NaN for far leaves, which are
        drawn without one) and ``"branch"`` ``(B, 4, 4)`` (the leaf-bearing twigs'; NaN
        for the structural branches, which the CPU poses)."""
        if self.motion != "gpu":
            raise RenderError("gpu_matrices needs motion='gpu'")
        self._update(float(t))
        self._bind()
        self._pose_pass(float(t))
        lam = np.empty((self.n_leaves, 4, 4))
        pet = np.full((self.n_leaves, 4, 4), np.nan)
        bend = np.zeros((self.n_leaves, 2))
        for key, _, pet_mesh in self._KINDS:
            idx = self._kind_idx(key)
            if idx.size:
                rec = np.frombuffer(self._pose_out[key].read(), dtype=np.float32)
                rec = rec.reshape(idx.size, self._leaf_stride // 4)
                cols = rec[:, :32].reshape(idx.size, 2, 4, 4).transpose(0, 1, 3, 2)
                lam[idx] = cols[:, 0]
                if pet_mesh is not None:
                    pet[idx] = cols[:, 1]
                if self._leaf_stride > 128:
                    bend[idx] = rec[:, 32:34]
        branch = np.full((len(self.rig.branches), 4, 4), np.nan)
        if "twig" in self._pose_out:
            # The buffer fills whole texture rows: slots past the last twig are padding.
            rec = np.frombuffer(self._pose_out["twig"].read(), dtype=np.float32)
            branch[self._twig_idx] = rec.reshape(-1, 4, 4)[: self._twig_idx.size] \
                .transpose(0, 2, 1)
        return {"lamina": lam, "petiole": pet, "branch": branch, "bend": bend}

    def lamina_vertices(self, t: float, *, mesh: str = "lamina") -> NDArray[np.float64]:
        """The model-space lamina vertices the draws use at ``t``, bend and curl applied by
        the vertex shader (its own source, compiled with a transform-feedback output):
        ``(n, V, 3)`` for the ``n`` leaves drawn with ``mesh`` (``"lamina"``: the full
        level, ``"mid"``, ``"lod"``: the card; each in leaf order), ``V`` the mesh's
        vertices. For parity tests against :func:`leafwind.motion.bend_lamina`."""
        keys = {"lamina": "full", "mid": "mid", "lod": "lod"}
        if mesh not in keys:
            raise RenderError(param="mesh", value=mesh, allowed="'lamina', 'mid' or 'lod'")
        key = keys[mesh]
        prog = self.ctx.program(vertex_shader=S.source("draw.vert", "glsl330", "CAPTURE"),
                                varyings=["tf_model"])
        self._update(float(t))
        self._bind()
        if self.motion == "gpu":
            self._pose_pass(float(t))
        idx = self._kind_idx(key)
        m = self._meshes[mesh]
        nv = m.vbo.size // 32
        if idx.size == 0:
            prog.release()
            return np.zeros((0, nv, 3))
        content = [(m.vbo, "3f 3f 2f", "in_pos", "in_normal", "in_uv")]
        zero = self.ctx.buffer(np.zeros((idx.size, 4), np.float32).tobytes())
        if self.motion == "gpu":
            lam_fmt = "16f 64x 4f" if self._flutter_on else "16f 64x"
            attrs = ["i_model", "i_bend"] if self._flutter_on else ["i_model"]
            content.append((self._pose_out[key], lam_fmt + " /i", *attrs))
        else:
            content.append((self._dyn[key], "16f /i", "i_model"))
            if self._flutter_on:
                content.append((self._dyn[key + "_bend"], "4f /i", "i_bend"))
        content.append((zero, "4f /i", "i_size"))
        vao = self.ctx.vertex_array(prog, content, skip_errors=True)
        out = self.ctx.buffer(reserve=idx.size * nv * 12)
        try:
            _u(prog, "u_bend_on", int(self._flutter_on))
            _u(prog, "u_lamina", self.lamina_frame())
            vao.transform(out, mode=self._mgl().POINTS, vertices=nv, instances=idx.size)
            rec = np.frombuffer(out.read(), dtype=np.float32).reshape(idx.size, nv, 3)
        finally:
            for obj in (vao, out, zero, prog):
                obj.release()
        return rec.astype(np.float64)

    def gpu_lamina_matrices(self, t: float) -> NDArray[np.float64]:
        """``gpu_matrices(t)["lamina"]``."""
        return self.gpu_matrices(t)["lamina"]

    def release(self) -> None:
        """Free the GL objects (and the context, if this renderer made it). The renderer
        cannot draw afterwards; a second call does nothing."""
        if getattr(self, "_released", False):
            return
        self._released = True
        if self._own_ctx:
            self.ctx.release()  # takes every object of the context with it
            return
        self._release_instances()
        objs: list[Any] = [self._sky_vao, self._sky, *self._progs.values(),
                           *self._pose_progs.values(), self._texture, self._texture_lower,
                           self._ground_tex,
                           self._shadow_fbo, self._shadow_tex, self._shadow_raw,
                           self._fbo, self._color_rb, self._depth_rb]
        if self.samples:
            objs += [self._resolve, self._resolve_rb]
        for m in self._meshes.values():
            objs += [m.vbo, m.ibo]
        if self._prev_tex is not None:
            objs += list(self._prev_tex)
        for obj in objs:
            if obj is not None:
                obj.release()
