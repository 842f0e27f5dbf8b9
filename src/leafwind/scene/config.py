"""The scene file: pydantic v2 models of every TOML key, and located, one-line errors.

Unknown keys are errors (with a did-you-mean when a known key is close); every error names
the file, the key path, the value and what is allowed:
``scene.toml: wind.speed must be ≥ 0, got -3``. Each is a
:class:`~leafwind.errors.ConfigError` with ``param`` the key path and ``source`` the file;
:func:`scene_error` is the one place such an error is made, for the model's errors here and
for those :class:`~leafwind.scene.Scene` finds later (an outline file it cannot read).

Values are strict: a string where a number is expected is an error (``duration = "10"``),
as is a float for an integer; an integer is accepted for a float.
"""

from __future__ import annotations

import difflib
import math
import os
import re
import tomllib
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    StrictBool,
    StrictInt,
    StrictStr,
    ValidationError,
    model_validator,
)

from leafwind.errors import ConfigError
from leafwind.scene.limits import (
    DURATION_MAX,
    FPS_MAX,
    FPS_MIN,
    PHASE_MAX,
    SEED_MAX,
    SIZE_MAX,
    SIZE_MIN,
)

__all__ = [
    "SINGLE_LEAF_CAMERA",
    "CameraConfig",
    "ChannelConfig",
    "LayoutConfig",
    "LeafConfig",
    "MotionConfig",
    "OutputConfig",
    "SceneConfig",
    "WindConfig",
    "config_error",
    "default_scene_text",
    "load_scene_config",
    "parse_scene_config",
    "scene_error",
]

WIND_PRESETS = Literal["calm", "light-air", "light-breeze", "gentle-breeze", "breeze",
                       "moderate-breeze", "fresh-breeze", "strong-breeze", "near-gale", "gale"]


class _KeyError(ValueError):
    """A model validator's error about one key of its table: ``allowed`` and ``value``."""

    def __init__(self, key: str, allowed: str, value: Any) -> None:
        super().__init__(f"{key} must be {allowed}")
        self.key, self.allowed, self.value = key, allowed, value


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


#: A finite number; an int is accepted (and becomes a float), a string or a bool is not.
Float = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Int = StrictInt
Str = StrictStr


def _three(value: Any) -> Any:
    # Say "3 numbers" for [1, 2] (pydantic alone reports "position.2: missing").
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise ValueError("a list of 3 numbers")
    return value


Vec3 = Annotated[tuple[Float, Float, Float], BeforeValidator(_three)]


def _file_name(value: str) -> str:
    # os.stat and open() refuse a NUL byte with a bare ValueError; refuse it here, named.
    if "\0" in value:
        raise ValueError("a path without NUL bytes")
    return value


#: A file or folder name (relative to the scene file's folder).
PathStr = Annotated[Str, AfterValidator(_file_name)]
#: A seed: the poses file stores seeds as int64.
Seed = Annotated[Int, Field(ge=0, le=SEED_MAX)]


class LeafConfig(_Model):
    """The leaf's shape and look; unset dimensions come from the species preset."""

    species: Literal["cornus-walteri"] = "cornus-walteri"
    outline: PathStr | None = None
    texture: PathStr | None = None
    photo: PathStr | None = None
    petiole: Literal["straight", "bent"] = "straight"
    petiole_length: Float | None = Field(default=None, gt=0, le=1)
    petiole_base_radius: Float | None = Field(default=None, gt=0, le=0.1)
    petiole_top_radius: Float | None = Field(default=None, gt=0, le=0.1)
    scale: Float = Field(default=1.0, gt=0, le=100)


def _tree_preset(value: str) -> str:
    from leafwind.motion.layouts import TREE_PRESETS

    if value not in TREE_PRESETS and not value.lower().endswith(".toml"):
        raise ValueError("one of " + ", ".join(map(repr, TREE_PRESETS))
                         + " or a .toml preset file")
    return _file_name(value)


def _positions(value: Any) -> Any:
    if not isinstance(value, list | tuple) or not value or any(
            not isinstance(p, list | tuple) or len(p) != 2 for p in value):
        raise ValueError("a non-empty list of [x, z] pairs")
    return value


#: A tree preset: a built-in's name (a file of ``leafwind/data/trees``), or a ``.toml``
#: preset file of your own (relative to the scene file's folder).
TreePreset = Annotated[Str, AfterValidator(_tree_preset)]
Positions = Annotated[list[tuple[Annotated[Float, Field(ge=-1e4, le=1e4)],
                                 Annotated[Float, Field(ge=-1e4, le=1e4)]]],
                      BeforeValidator(_positions), Field(max_length=1000)]


class LayoutConfig(_Model):
    """What carries the leaves. ``tree`` and ``grove`` are Weber & Penn trees from a
    preset (docs/trees.md); ``count`` there is the leaves of each tree, when given."""

    kind: Literal["single", "twig", "canopy", "tree", "grove"] = "single"
    #: Leaves: a canopy's (unset: 1), each tree's (unset: the preset's).
    count: Int | None = Field(default=None, ge=1, le=10_000_000)
    preset: TreePreset = "cornus-walteri"
    trees: Int | None = Field(default=None, ge=1, le=1000)
    positions: Positions | None = None
    pairs: Int = Field(default=3, ge=1, le=100)
    twig_length: Float = Field(default=0.08, gt=0, le=10)
    twig_thickness: Float = Field(default=0.003, gt=0, le=1)
    height: Float = Field(default=3.0, gt=0, le=100)
    variation: Float = Field(default=0.2, ge=0, le=1)
    branches: Int | None = Field(default=None, ge=1, le=1000)

    @model_validator(mode="after")
    def _grove_keys(self) -> LayoutConfig:
        if self.trees is not None and self.positions is not None:
            raise _KeyError("positions", "unset when layout.trees is set (give one of them)",
                            self.positions)
        return self


class WindConfig(_Model):
    preset: WIND_PRESETS = "gentle-breeze"
    direction: Vec3 = (1.0, 0.0, 0.0)
    speed: Float | None = Field(default=None, ge=0, le=100)
    gustiness: Float | None = Field(default=None, ge=0, le=1)
    turbulence: Float | None = Field(default=None, ge=0, le=1)
    sync: Float = Field(default=0.0, ge=0, le=1)
    #: Across-wind correlation length of the gusts, m; ``inf``: one gust for the scene.
    gust_length: Annotated[float, Field(strict=True, gt=0, allow_inf_nan=True)] | None = None

    @model_validator(mode="after")
    def _horizontal(self) -> WindConfig:
        if math.hypot(self.direction[0], self.direction[2]) < 1e-9:
            raise _KeyError("direction", "a vector with a horizontal part (x or z)",
                            list(self.direction))
        g = self.gust_length
        if g is not None and (math.isnan(g) or (math.isfinite(g) and g > 1e6)):
            raise _KeyError("gust_length", "a length in (0, 1e6] metres or inf", g)
        return self


class ChannelConfig(_Model):
    beta: Float | None = Field(default=None, gt=1, lt=3)
    period: Float | None = Field(default=None, gt=0, le=3600)
    phase: Float | None = Field(default=None, ge=-PHASE_MAX, le=PHASE_MAX)
    seed: Seed | None = None
    method: Literal["mpd", "sra", "spectral", "exact"] | None = None
    anchored: StrictBool | None = None


class MotionConfig(_Model):
    """Overrides of the species' motion parameters (unset: the preset's)."""

    wx: Float | None = Field(default=None, ge=0, le=3.141592653589793)
    wy: Float | None = Field(default=None, ge=0, le=3.141592653589793)
    wr: Float | None = Field(default=None, ge=0, le=3.141592653589793)
    dx: Float | None = Field(default=None, ge=0, le=1)
    dy: Float | None = Field(default=None, ge=0, le=1)
    a: Float | None = Field(default=None, ge=-10, le=10)
    #: Flutter and bend (leafwind.motion.flutter): strength multipliers, 0 = off, and
    #: amplitudes at strength 1 in the gentle breeze (unset: the species' defaults).
    flutter: Float = Field(default=1.0, ge=0, le=4)
    bend: Float = Field(default=1.0, ge=0, le=4)
    flutter_pitch: Float | None = Field(default=None, ge=0, le=1.5707963267948966)
    flutter_twist: Float | None = Field(default=None, ge=0, le=1.5707963267948966)
    bend_angle: Float | None = Field(default=None, ge=0, le=1.5707963267948966)
    curl_angle: Float | None = Field(default=None, ge=0, le=3.141592653589793)
    x: ChannelConfig = ChannelConfig()
    y: ChannelConfig = ChannelConfig()
    r: ChannelConfig = ChannelConfig()


class CameraConfig(_Model):
    """Where the camera is and what it looks at. Unset (no ``[camera]`` in the file), a
    canopy or a twig is framed automatically on the scene's bounds and the single leaf is
    seen from a little below, against the sky, the horizon in the lower third
    (:data:`SINGLE_LEAF_CAMERA`, these defaults)."""

    position: Vec3 = (0.21, 0.015, 0.19)
    target: Vec3 = (0.13, 0.035, 0.0)
    up: Vec3 = (0.0, 1.0, 0.0)
    fov: Float = Field(default=40.0, gt=1, lt=170)  # degrees; the renderer's range

    @model_validator(mode="after")
    def _looks_somewhere(self) -> CameraConfig:
        if self.position == self.target:
            raise _KeyError("target", "different from camera.position", list(self.target))
        if not any(self.up):
            raise _KeyError("up", "a non-zero vector", list(self.up))
        return self


#: The single leaf's default view, from a little below and in front, looking up 6 degrees
#: so the sky and the horizon show behind the leaf (a scene with ``layout.kind = "single"`` and no
#: ``[camera]`` uses it; other layouts without one are framed on their bounds).
SINGLE_LEAF_CAMERA = CameraConfig()


class OutputConfig(_Model):
    path: PathStr = "leafwind.mp4"
    width: Int = Field(default=1280, ge=SIZE_MIN, le=SIZE_MAX)
    height: Int = Field(default=720, ge=SIZE_MIN, le=SIZE_MAX)
    background: Vec3 = (0.85, 0.9, 0.95)


class SceneConfig(_Model):
    """A whole scene file."""

    seed: Seed = 0
    duration: Float = Field(default=10.0, gt=0, le=DURATION_MAX)
    fps: Float = Field(default=30.0, ge=FPS_MIN, le=FPS_MAX)
    #: Quantise every noise period to ``duration / m`` (m ≥ 1 whole cycles, the nearest)
    #: so the motion at ``t + duration`` is the motion at ``t``: a looping clip.
    loop: StrictBool = False
    leaf: LeafConfig = LeafConfig()
    layout: LayoutConfig = LayoutConfig()
    wind: WindConfig = WindConfig()
    motion: MotionConfig = MotionConfig()
    camera: CameraConfig = SINGLE_LEAF_CAMERA
    output: OutputConfig = OutputConfig()

    @model_validator(mode="after")
    def _layout_camera(self) -> SceneConfig:
        # The renderer frames the scene's bounds when the camera is unset; framed whole,
        # one leaf on its twig is small and seen from the side, so an unset camera of the
        # single layout is its face-on view, and counts as set (``camera`` in
        # ``model_fields_set``, which is what the renderer asks).
        if "camera" not in self.model_fields_set and self.layout.kind == "single":
            self.model_fields_set.add("camera")
        return self


# ----------------------------------------------------------------------------- errors
def _model_at(loc: tuple[Any, ...]) -> type[BaseModel] | None:
    model: Any = SceneConfig
    for key in loc:
        field = model.model_fields.get(key) if isinstance(key, str) else None
        if field is None:
            return None
        ann = field.annotation
        if not (isinstance(ann, type) and issubclass(ann, BaseModel)):
            return None
        model = ann
    return model


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return repr(value) if value.is_integer() and abs(value) < 1e15 else f"{value:g}"
    if isinstance(value, dict):
        return "a table"
    return repr(value)


def _allowed(err: dict[str, Any]) -> str:
    """What a pydantic error says is allowed, as the phrase after "must be"."""
    ctx = err.get("ctx") or {}
    kind = err["type"]
    words = {"greater_than_equal": ("≥", "ge"), "greater_than": (">", "gt"),
             "less_than_equal": ("≤", "le"), "less_than": ("<", "lt")}
    if kind in words:
        sym, key = words[kind]
        bound = ctx[key]
        return f"{sym} {f'{bound:g}' if isinstance(bound, float) else _fmt(bound)}"
    if kind == "literal_error":
        return f"one of {ctx.get('expected')}"
    return (err["msg"].removeprefix("Input should be ").removeprefix("Value error, ")
            .removeprefix("must be "))


def _fields(err: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """(key path, ConfigError fields) of one pydantic error."""
    loc = tuple(k for k in err["loc"] if not (isinstance(k, str) and k.endswith("]")))
    # Drop pydantic's union/literal branch tags from the location.
    loc = tuple(k for k in loc if k not in ("literal['mpd','sra','spectral','exact']",))
    own = (err.get("ctx") or {}).get("error")
    if isinstance(own, _KeyError):
        return (".".join(str(k) for k in (*loc, own.key)),
                {"allowed": own.allowed, "value": own.value})
    path = ".".join(str(k) for k in loc) or "(top level)"
    kind = err["type"]
    if kind == "extra_forbidden":
        parent = _model_at(loc[:-1])
        known = list(parent.model_fields) if parent else []
        close = difflib.get_close_matches(str(loc[-1]), known, n=1, cutoff=0.6)
        hint = f"; did you mean {'.'.join([*map(str, loc[:-1]), close[0]])!r}?" if close else (
            f"; allowed keys: {', '.join(known)}" if known else "")
        return path, {"message": f"unknown key{hint}"}
    if kind == "missing":
        return path, {"message": "missing"}
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        # pydantic names its class here ("instance of LayoutConfig"); say what TOML needs.
        return path, {"allowed": f"a table ([{path}])", "value": err.get("input")}
    allowed = _allowed(err)
    fields: dict[str, Any] = {"allowed": allowed, "value": err.get("input")}
    value = err.get("input")
    if isinstance(value, str) and kind in ("literal_error", "value_error"):
        names = re.findall(r"'([^']+)'", allowed)
        close = difflib.get_close_matches(value, names, n=1, cutoff=0.6)
        if close and close[0] != value:
            fields["hint"] = f"did you mean {close[0]!r}?"
    return path, fields


def scene_error(key: str | None, message: str | None = None,
                source: str | os.PathLike[str] | None = None, **fields: Any) -> ConfigError:
    """The one form of every scene error: ``FILE: key.path must be ...`` from the fields
    (``value``, ``allowed``), or ``FILE: key.path: message``.

    ``FILE:`` is left out without a ``source`` (a scene built in Python), ``key.path``
    for an error about the whole file (not found, not TOML).
    """
    shown = os.fspath(source) if source is not None else None
    return ConfigError(message, param=key, source=shown or None, **fields)


def config_error(exc: ValidationError,
                 source: str | os.PathLike[str] | None = None) -> ConfigError:
    """The first error of a pydantic ``ValidationError`` (and how many more), located."""
    errs = exc.errors()
    # A None-able field reports one error per union branch; keep the first per location.
    seen: dict[tuple, dict] = {}
    for e in errs:
        key = tuple(k for k in e["loc"] if not (isinstance(k, str) and "[" in k))
        if key not in seen or e["type"] == "extra_forbidden":
            seen[key] = {**e, "loc": key}
    first = next(iter(seen.values()))
    path, fields = _fields(first)
    return scene_error(path, source=source, more=len(seen) - 1, **fields)


def parse_scene_config(data: dict[str, Any], *,
                       source: str | os.PathLike[str] | None = None) -> SceneConfig:
    """Validate a parsed TOML table; raise :class:`ConfigError` naming the key path."""
    try:
        return SceneConfig.model_validate(data)
    except ValidationError as exc:
        raise config_error(exc, source) from None


def load_scene_config(path: str | Path | None = None, *,
                      text: str | None = None) -> SceneConfig:
    """Read and validate a scene file (or ``text``); None and no text: the default scene."""
    if text is None and path is None:
        text = default_scene_text()
    source = None if path is None else os.fspath(path)
    if text is None:
        p = Path(path)  # type: ignore[arg-type]
        if p.is_dir():
            raise scene_error(None, "is a directory, expected a scene file (.toml)", source)
        if not p.exists():
            raise scene_error(None, "scene file not found", source)
        try:
            raw = p.read_bytes()
        except OSError as exc:
            raise scene_error(None, f"cannot read scene file: {exc.strerror or exc}",
                              source) from None
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise scene_error(None, "not a scene file: not UTF-8 text (a scene is a TOML "
                              "file, see `leafwind scene default`)", source) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise scene_error(None, f"invalid TOML: {exc}", source) from None
    return parse_scene_config(data, source=source)


def default_scene_text() -> str:
    """The embedded default scene, a commented TOML file to start from."""
    return resources.files("leafwind").joinpath("data/default_scene.toml").read_text("utf-8")
