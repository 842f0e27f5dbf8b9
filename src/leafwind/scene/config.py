"""The scene file: pydantic v2 models of every TOML key, and located, one-line errors.

Unknown keys are errors (with a did-you-mean when a known key is close); every error names
the key path, the value and what is allowed: ``wind.speed: must be ≥ 0, got -3``.
"""

from __future__ import annotations

import difflib
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictBool, ValidationError

from leafwind.errors import ConfigError

__all__ = [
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
]

WIND_PRESETS = Literal["calm", "light-air", "light-breeze", "gentle-breeze", "breeze",
                       "moderate-breeze", "fresh-breeze", "strong-breeze", "near-gale", "gale"]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


Vec3 = tuple[float, float, float]


class LeafConfig(_Model):
    """The leaf's shape and look; unset dimensions come from the species preset."""

    species: Literal["cornus-walteri"] = "cornus-walteri"
    outline: str | None = None
    texture: str | None = None
    photo: str | None = None
    petiole: Literal["straight", "bent"] = "straight"
    petiole_length: float | None = Field(default=None, gt=0, le=1)
    petiole_base_radius: float | None = Field(default=None, gt=0, le=0.1)
    petiole_top_radius: float | None = Field(default=None, gt=0, le=0.1)
    scale: float = Field(default=1.0, gt=0, le=100)


class LayoutConfig(_Model):
    kind: Literal["single", "twig", "canopy"] = "single"
    count: int = Field(default=1, ge=1, le=10_000_000)
    pairs: int = Field(default=3, ge=1, le=100)
    twig_length: float = Field(default=0.08, gt=0, le=10)
    twig_thickness: float = Field(default=0.003, gt=0, le=1)
    height: float = Field(default=3.0, gt=0, le=100)
    variation: float = Field(default=0.2, ge=0, le=1)


class WindConfig(_Model):
    preset: WIND_PRESETS = "gentle-breeze"
    direction: Vec3 = (1.0, 0.0, 0.0)
    speed: float | None = Field(default=None, ge=0, le=100)
    gustiness: float | None = Field(default=None, ge=0, le=1)
    turbulence: float | None = Field(default=None, ge=0, le=1)
    sync: float = Field(default=0.0, ge=0, le=1)


class ChannelConfig(_Model):
    beta: float | None = Field(default=None, gt=1, lt=3)
    period: float | None = Field(default=None, gt=0, le=3600)
    phase: float | None = None
    seed: int | None = Field(default=None, ge=0)
    method: Literal["mpd", "sra", "spectral", "exact"] | None = None


class MotionConfig(_Model):
    """Overrides of the species' motion parameters (unset: the preset's)."""

    wx: float | None = Field(default=None, ge=0, le=3.141592653589793)
    wy: float | None = Field(default=None, ge=0, le=3.141592653589793)
    wr: float | None = Field(default=None, ge=0, le=3.141592653589793)
    dx: float | None = Field(default=None, ge=0, le=1)
    dy: float | None = Field(default=None, ge=0, le=1)
    a: float | None = Field(default=None, ge=-10, le=10)
    x: ChannelConfig = ChannelConfig()
    y: ChannelConfig = ChannelConfig()
    r: ChannelConfig = ChannelConfig()


class CameraConfig(_Model):
    position: Vec3 = (0.13, 0.22, 0.20)
    target: Vec3 = (0.11, 0.03, 0.0)
    up: Vec3 = (0.0, 1.0, 0.0)
    fov: float = Field(default=40.0, gt=0, lt=180)


class OutputConfig(_Model):
    path: str = "leafwind.mp4"
    width: int = Field(default=1280, ge=16, le=16384)
    height: int = Field(default=720, ge=16, le=16384)
    background: Vec3 = (0.85, 0.9, 0.95)


class SceneConfig(_Model):
    """A whole scene file."""

    seed: int = Field(default=0, ge=0)
    duration: float = Field(default=10.0, gt=0, le=3600)
    fps: float = Field(default=30.0, gt=0, le=1000)
    #: Quantise every noise period to ``duration / m`` (m ≥ 1 whole cycles, the nearest)
    #: so the motion at ``t + duration`` is the motion at ``t``: a looping clip.
    loop: StrictBool = False
    leaf: LeafConfig = LeafConfig()
    layout: LayoutConfig = LayoutConfig()
    wind: WindConfig = WindConfig()
    motion: MotionConfig = MotionConfig()
    camera: CameraConfig = CameraConfig()
    output: OutputConfig = OutputConfig()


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
        return f"{value:g}"
    if isinstance(value, dict):
        return "a table"
    return repr(value)


def _allowed(err: dict[str, Any]) -> str:
    ctx = err.get("ctx") or {}
    kind = err["type"]
    words = {"greater_than_equal": ("≥", "ge"), "greater_than": (">", "gt"),
             "less_than_equal": ("≤", "le"), "less_than": ("<", "lt")}
    if kind in words:
        sym, key = words[kind]
        return f"must be {sym} {_fmt(ctx[key])}"
    if kind == "literal_error":
        return f"must be one of {ctx.get('expected')}"
    return "must be " + err["msg"].removeprefix("Input should be ").removeprefix("Value error, ")


def _one(err: dict[str, Any]) -> str:
    loc = tuple(k for k in err["loc"] if not (isinstance(k, str) and k.endswith("]")))
    # Drop pydantic's union/literal branch tags from the location.
    loc = tuple(k for k in loc if k not in ("literal['mpd','sra','spectral','exact']",))
    path = ".".join(str(k) for k in loc) or "(top level)"
    if err["type"] == "extra_forbidden":
        parent = _model_at(loc[:-1])
        known = list(parent.model_fields) if parent else []
        close = difflib.get_close_matches(str(loc[-1]), known, n=1, cutoff=0.6)
        hint = f"; did you mean {'.'.join([*map(str, loc[:-1]), close[0]])!r}?" if close else (
            f"; allowed keys: {', '.join(known)}" if known else "")
        return f"{path}: unknown key{hint}"
    if err["type"] == "missing":
        return f"{path}: missing"
    return f"{path}: {_allowed(err)}, got {_fmt(err.get('input'))}"


def config_error(exc: ValidationError, source: str = "") -> ConfigError:
    errs = exc.errors()
    # A None-able field reports one error per union branch; keep the first per location.
    seen: dict[tuple, dict] = {}
    for e in errs:
        key = tuple(k for k in e["loc"] if not (isinstance(k, str) and "[" in k))
        if key not in seen or e["type"] == "extra_forbidden":
            seen[key] = {**e, "loc": key}
    msgs = [_one(e) for e in seen.values()]
    more = f" (and {len(msgs) - 1} more)" if len(msgs) > 1 else ""
    return ConfigError(f"{source}{msgs[0]}{more}")


def parse_scene_config(data: dict[str, Any], *, source: str = "") -> SceneConfig:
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
    source = f"{path}: " if path is not None else ""
    if text is None:
        p = Path(path)  # type: ignore[arg-type]
        if not p.is_file():
            raise ConfigError(f"scene file not found: {str(path)!r}")
        try:
            text = p.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigError(f"{source}cannot read scene file: {exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}invalid TOML: {exc}") from None
    return parse_scene_config(data, source=source)


def default_scene_text() -> str:
    """The embedded default scene, a commented TOML file to start from."""
    return resources.files("leafwind").joinpath("data/default_scene.toml").read_text("utf-8")
