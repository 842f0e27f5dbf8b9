"""A batch plan: a base scene, a sweep of scene keys, the outputs of each job.

Read from TOML (:func:`load_plan`) and checked whole before any job runs: every sweep key
against the scene model, every job's scene validated, its render settings and budgets
checked, so that a typo fails in a second and not after an hour.
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import json
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import BaseModel

from leafwind.errors import ConfigError, LeafwindError

__all__ = ["OUTPUT_KINDS", "Job", "Plan", "job_scene", "job_scene_text", "load_plan"]

#: The output a file name asks for, by its suffix (a name ending in ``/``: a folder of PNG
#: frames; ``.png``: the poster, the middle frame).
OUTPUT_KINDS: dict[str, str] = {
    ".mp4": "video", ".m4v": "video", ".mov": "video", ".gif": "video", "/": "frames",
    ".png": "poster", ".npz": "poses", ".glb": "export", ".gltf": "export",
    ".usda": "export", ".usdc": "export", ".usd": "export", ".usdz": "export",
}
#: The keys of a plan file, and what each takes (docs/cluster.md lists them).
PLAN_KEYS = ("scene", "outputs", "duration", "fps", "size", "quality", "motion",
             "texture_size", "sweep", "resources")
RESOURCE_KEYS = ("num_cpus", "num_gpus", "retries")
#: Job ids longer than this are cut and end in a hash of the parameters.
ID_MAX = 96
_ID_UNSAFE = re.compile(r"[^A-Za-z0-9._=,+-]")
#: The file each job folder gets beside its outputs: its whole scene, to render it alone.
JOB_SCENE = "scene.toml"
#: Scene keys a job's seed-like values leave alone: changing them changes no check's
#: outcome, so :meth:`Plan.check` builds one scene per combination of the other keys.
_NO_CHECK_KEYS = ("seed",)


@dataclass(frozen=True)
class Resources:
    """What each job asks of the executor (the plan's ``[resources]`` table).

    ``num_cpus``: cores per job (Ray reserves them; llvmpipe is told to use as many
    threads, ``LP_NUM_THREADS``). ``num_gpus``: ``"auto"`` (one GPU per rendering job
    where the Ray cluster has GPUs, none elsewhere), or a number. ``retries``: how many
    times a failed job is tried again.
    """

    num_cpus: float = 1.0
    num_gpus: float | str = "auto"
    retries: int = 2


@dataclass(frozen=True)
class Job:
    """One job of a plan: its id, its sweep values, its whole scene and outputs.

    ``scene`` is the job's scene configuration as a plain table (the keys its file set,
    so an unset camera is still framed automatically); ``spec`` is a hash of everything
    that decides the job's files, which resume compares with the manifest's.
    """

    index: int
    id: str
    params: dict[str, Any]
    scene: dict[str, Any]
    outputs: tuple[str, ...]
    base_dir: str
    quality: str
    motion: str
    texture_size: int
    spec: str

    @property
    def renders(self) -> bool:
        """Whether the job draws frames (a video, frames or a poster): Ray gives it a GPU
        where the cluster has them."""
        return any(output_kind(o) in ("video", "frames", "poster") for o in self.outputs)

    def to_dict(self) -> dict[str, Any]:
        """The job as plain data (what is sent to a worker)."""
        return {"index": self.index, "id": self.id, "params": self.params,
                "scene": self.scene, "outputs": list(self.outputs),
                "base_dir": self.base_dir, "quality": self.quality, "motion": self.motion,
                "texture_size": self.texture_size, "spec": self.spec}


@dataclass(frozen=True)
class Plan:
    """A checked plan (:func:`load_plan`): its jobs, in sweep order, and their resources.

    Attributes
    ----------
    jobs : tuple of Job
        The Cartesian product of the sweep's lists, the first key varying slowest.
    source : str or None
        The plan file, named in errors.
    resources : Resources
    """

    jobs: tuple[Job, ...]
    source: str | None = None
    resources: Resources = field(default_factory=Resources)
    sweep: dict[str, list[Any]] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.jobs)

    def job(self, job_id: str) -> Job:
        """The job of this id (:class:`ConfigError` naming ``job`` if there is none)."""
        for j in self.jobs:
            if j.id == job_id:
                return j
        raise ConfigError(param="job", value=job_id,
                          allowed=f"one of the plan's {len(self.jobs)} job ids")


def output_kind(name: str) -> str:
    """``"video"``, ``"frames"``, ``"poster"``, ``"poses"`` or ``"export"`` for an output
    name of a plan (see :data:`OUTPUT_KINDS`)."""
    if name.endswith("/"):
        return "frames"
    return OUTPUT_KINDS[Path(name).suffix.lower()]


def _err(source: str | None, key: str, message: str | None = None, **fields: Any
         ) -> ConfigError:
    return ConfigError(message, param=key, source=source, **fields)


def _sweep_key(key: str) -> str:
    """How an error names a sweep key: ``sweep.seed``, ``sweep."wind.preset"``."""
    return f"sweep.{key}" if "." not in key else f'sweep."{key}"'


def _check_key(key: str, source: str | None) -> None:
    """A dotted scene key (``motion.x.beta``) must name a value of the scene model."""
    from leafwind.scene.config import SceneConfig

    model: type[BaseModel] = SceneConfig
    parts = key.split(".")
    for i, name in enumerate(parts):
        fields = model.model_fields
        if name not in fields:
            where = ".".join(parts[:i])
            close = difflib.get_close_matches(name, list(fields), n=1, cutoff=0.6)
            hint = (f"did you mean {'.'.join([*parts[:i], close[0]])!r}?" if close else
                    f"{'the scene' if not where else repr(where)} has the keys "
                    f"{', '.join(fields)}")
            raise _err(source, _sweep_key(key), f"not a scene key; {hint}")
        ann = fields[name].annotation
        is_table = isinstance(ann, type) and issubclass(ann, BaseModel)
        if i == len(parts) - 1:
            if is_table:
                raise _err(source, _sweep_key(key),
                           f"is a table; sweep one of its keys "
                           f"({', '.join(f'{key}.{k}' for k in list(ann.model_fields)[:3])}"
                           f", ...)")
            return
        if not is_table:
            raise _err(source, _sweep_key(key),
                       f"{'.'.join(parts[:i + 1])!r} is a value, not a table")
        model = ann


def _set(data: dict[str, Any], key: str, value: Any) -> None:
    parts = key.split(".")
    for name in parts[:-1]:
        data = data.setdefault(name, {})
    data[parts[-1]] = value


def _id_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, list | tuple):
        return "_".join(_id_value(x) for x in v)
    return str(v)


def _params_hash(params: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(params, sort_keys=True).encode()).hexdigest()[:8]


def job_ids(combos: list[dict[str, Any]]) -> list[str]:
    """Readable, stable ids: ``seed=2,wind.preset=gale`` from the job's sweep values.

    Made of the values and not of the job's place in the sweep, so adding a value to a
    list leaves the other jobs' ids (and their finished outputs) as they were. A long id
    is cut to :data:`ID_MAX` characters and ends in a hash of the values; so does each of
    two ids that come out alike once unsafe characters are replaced.
    """
    ids = []
    for params in combos:
        text = ",".join(f"{k}={_id_value(v)}" for k, v in params.items()) or "base"
        text = _ID_UNSAFE.sub("_", text)
        if len(text) > ID_MAX:
            text = text[:ID_MAX - 9] + "~" + _params_hash(params)
        ids.append(text)
    seen: dict[str, int] = {}
    for i in ids:
        seen[i] = seen.get(i, 0) + 1
    return [i if seen[i] == 1 else f"{i[:ID_MAX - 9]}~{_params_hash(p)}"
            for i, p in zip(ids, combos, strict=True)]


def _scene_source(plan: dict[str, Any], base: Path, source: str | None
                  ) -> tuple[dict[str, Any], Path, str | None]:
    """The base scene's table (keys it sets), the folder its file names are read from."""
    from leafwind.scene.config import load_scene_config

    scene = plan.get("scene")
    if scene is None:
        cfg = load_scene_config()
        return cfg.model_dump(mode="json", exclude_unset=True), Path.cwd(), None
    if not isinstance(scene, str) or not scene or "\0" in scene:
        raise _err(source, "scene", value=scene, allowed="a scene file name (base.toml)")
    path = base / scene
    cfg = load_scene_config(path)  # its errors name that file and its keys
    return cfg.model_dump(mode="json", exclude_unset=True), path.parent.resolve(), str(path)


def _check_outputs(value: Any, source: str | None) -> tuple[str, ...]:
    allowed = ("a list of file names: clip.mp4, clip.gif, frames/, poster.png, poses.npz, "
               "scene.glb, scene.gltf, scene.usda, scene.usdc, scene.usd, scene.usdz")
    if not isinstance(value, list) or not value:
        raise _err(source, "outputs", value=value, allowed=allowed)
    seen: set[str] = set()
    for i, name in enumerate(value):
        key = f"outputs[{i}]"
        if not isinstance(name, str) or not name or "\0" in name:
            raise _err(source, key, value=name, allowed=allowed)
        bare = name.rstrip("/")
        if (not bare or "/" in bare or "\\" in bare or bare in (".", "..")
                or bare == JOB_SCENE):
            raise _err(source, key, value=name,
                       allowed=f"a plain file name in the job's folder (no '/' inside, "
                               f"not {JOB_SCENE!r}, which each job folder gets)")
        if not name.endswith("/") and Path(name).suffix.lower() not in OUTPUT_KINDS:
            raise _err(source, key, value=name, allowed=allowed)
        if bare.lower() in seen:
            raise _err(source, key, value=name, allowed="each name once")
        seen.add(bare.lower())
    if sum(output_kind(o) == "poster" for o in value) > 1:
        raise _err(source, "outputs", value=value, allowed="at most one poster (.png)")
    return tuple(value)


def _resources(value: Any, source: str | None) -> Resources:
    if value is None:
        return Resources()
    if not isinstance(value, dict):
        raise _err(source, "resources", value=value, allowed="a table ([resources])")
    for k in value:
        if k not in RESOURCE_KEYS:
            close = difflib.get_close_matches(k, RESOURCE_KEYS, n=1, cutoff=0.6)
            hint = f"did you mean 'resources.{close[0]}'?" if close else \
                f"allowed keys: {', '.join(RESOURCE_KEYS)}"
            raise _err(source, f"resources.{k}", f"unknown key; {hint}")
    cpus = value.get("num_cpus", 1.0)
    if isinstance(cpus, bool) or not isinstance(cpus, int | float) or not (
            0 < cpus <= 1024 and math.isfinite(cpus)):
        raise _err(source, "resources.num_cpus", value=cpus, allowed="a number in (0, 1024]")
    gpus = value.get("num_gpus", "auto")
    if gpus != "auto" and (isinstance(gpus, bool) or not isinstance(gpus, int | float)
                           or not (0 <= gpus <= 64)):
        raise _err(source, "resources.num_gpus", value=gpus,
                   allowed="'auto' or a number in [0, 64]")
    retries = value.get("retries", 2)
    if isinstance(retries, bool) or not isinstance(retries, int) or not 0 <= retries <= 100:
        raise _err(source, "resources.retries", value=retries,
                   allowed="an integer in [0, 100]")
    return Resources(float(cpus), gpus if gpus == "auto" else float(gpus), retries)


def _absolute_files(scene: dict[str, Any], base_dir: Path) -> None:
    """A job's scene names its leaf files by absolute path, so that its ``scene.toml``
    (in the job's folder) reads the same files."""
    leaf = scene.get("leaf") or {}
    for k in ("outline", "texture", "photo"):
        if isinstance(leaf.get(k), str):
            leaf[k] = str((base_dir / leaf[k]).resolve())


def load_plan(path: str | os.PathLike[str] | None = None, *, text: str | None = None,
              base_dir: str | os.PathLike[str] | None = None) -> Plan:
    """Read and check a batch plan; return its jobs.

    Parameters
    ----------
    path : path-like, optional
        The plan file (TOML). Its ``scene`` is read relative to the plan's folder.
    text : str, optional
        The plan's text instead of a file (``base_dir``, default the current folder,
        takes the file's place for relative names).

    Returns
    -------
    Plan

    Raises
    ------
    ConfigError
        Naming the plan's key (``sweep."wind.preset"``, ``outputs[1]``, ``size``) and
        the file, for anything wrong with the plan or any of its jobs' scenes; the base
        scene's own errors name that file and its key.

    Notes
    -----
    Keys (docs/cluster.md): ``scene`` (the base scene file; the embedded default scene
    without it), ``outputs`` (file names: the suffix picks what is made), ``duration``,
    ``fps``, ``size = "WxH"``, ``quality``, ``motion``, ``texture_size`` (settings of
    every job), ``[sweep]`` (dotted scene keys → lists of values: the jobs are their
    Cartesian product) and ``[resources]`` (``num_cpus``, ``num_gpus``, ``retries``).
    """
    source = None if path is None else os.fspath(path)
    if text is None:
        if path is None:
            raise ConfigError("give a plan file or its text")
        p = Path(path)
        if not p.is_file():
            raise _err(source, None, "plan file not found" if not p.exists() else
                       "not a file, expected a plan (.toml)")
        try:
            text = p.read_text("utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise _err(source, None, f"cannot read plan file: {exc}") from None
        base = p.parent
    else:
        base = Path(base_dir) if base_dir is not None else Path.cwd()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _err(source, None, f"invalid TOML: {exc}") from None
    for k in data:
        if k not in PLAN_KEYS:
            close = difflib.get_close_matches(k, PLAN_KEYS, n=1, cutoff=0.6)
            hint = (f"did you mean {close[0]!r}?" if close else
                    f"allowed keys: {', '.join(PLAN_KEYS)}"
                    + ("; scene keys go in [sweep] (a one-value list sets it for every "
                       "job)" if k in _scene_fields() else ""))
            raise _err(source, k, f"unknown key; {hint}")
    outputs = _check_outputs(data.get("outputs"), source)
    base_scene, scene_dir, scene_source = _scene_source(data, base, source)
    settings = _settings(data, source)
    mp4 = any(Path(o).suffix.lower() in (".mp4", ".m4v", ".mov") for o in outputs)
    if mp4 and "size" in settings and (settings["size"][0] % 2 or settings["size"][1] % 2):
        raise _err(source, "size", value=data["size"],
                   allowed="an even width and height for an mp4 output (yuv420p)")
    sweep = data.get("sweep", {})
    if not isinstance(sweep, dict):
        raise _err(source, "sweep", value=sweep, allowed="a table ([sweep])")
    for k, values in sweep.items():
        _check_key(k, source)
        if not isinstance(values, list) or not values:
            raise _err(source, _sweep_key(k), value=values,
                       allowed="a non-empty list of values")
        texts = [json.dumps(v, sort_keys=True) for v in values]
        if len(set(texts)) != len(texts):
            raise _err(source, _sweep_key(k), value=values, allowed="each value once")
    resources = _resources(data.get("resources"), source)
    keys = list(sweep)
    combos = [dict(zip(keys, vs, strict=True))
              for vs in itertools.product(*(sweep[k] for k in keys))]
    if len(combos) > MAX_JOBS:
        raise _err(source, "sweep", f"makes {len(combos):,} jobs, more than {MAX_JOBS:,}; "
                                    f"split the plan")
    ids = job_ids(combos)
    jobs = []
    for i, (params, job_id) in enumerate(zip(combos, ids, strict=True)):
        scene = _job_scene(base_scene, params, settings, source, scene_source)
        _absolute_files(scene, scene_dir)
        spec_data = {"scene": scene, "outputs": list(outputs),
                     **{k: settings[k] for k in ("quality", "motion", "texture_size")}}
        spec = hashlib.sha256(json.dumps(spec_data, sort_keys=True).encode()).hexdigest()
        jobs.append(Job(i, job_id, params, scene, outputs, str(scene_dir),
                        settings["quality"], settings["motion"], settings["texture_size"],
                        spec[:16]))
    plan = Plan(tuple(jobs), source, resources, dict(sweep))
    check_plan(plan)
    return plan


#: The most jobs one plan may hold (the manifest is rewritten after each).
MAX_JOBS = 100_000


def _scene_fields() -> tuple[str, ...]:
    from leafwind.scene.config import SceneConfig

    return tuple(SceneConfig.model_fields)


def _settings(data: dict[str, Any], source: str | None) -> dict[str, Any]:
    from leafwind.render.job import QUALITY
    from leafwind.scene.limits import check_duration, check_fps

    out: dict[str, Any] = {}
    for key, check in (("duration", check_duration), ("fps", check_fps)):
        if key in data:
            v = data[key]
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise _err(source, key, value=v, allowed="a number")
            try:
                out[key] = float(check(v, key, error=ConfigError))
            except LeafwindError as exc:
                raise _err(source, key, value=v, allowed=exc.allowed) from None
    if "size" in data:
        from leafwind.render.job import parse_size

        v = data["size"]
        try:
            out["size"] = parse_size(v) if isinstance(v, str) else None
        except LeafwindError as exc:
            raise _err(source, "size", value=v, allowed=exc.allowed) from None
        if out["size"] is None:
            raise _err(source, "size", value=v, allowed="'WIDTHxHEIGHT' (e.g. '640x360')")
    out["quality"] = data.get("quality", "normal")
    if out["quality"] not in QUALITY:
        raise _err(source, "quality", value=out["quality"],
                   allowed="one of " + ", ".join(map(repr, QUALITY)))
    from leafwind.render.renderer import MOTIONS

    out["motion"] = data.get("motion", "gpu")
    if out["motion"] not in MOTIONS:
        raise _err(source, "motion", value=out["motion"],
                   allowed="one of " + ", ".join(map(repr, MOTIONS)))
    ts = data.get("texture_size", 512)
    if isinstance(ts, bool) or not isinstance(ts, int) or not 16 <= ts <= 8192:
        raise _err(source, "texture_size", value=ts, allowed="an integer in [16, 8192]")
    out["texture_size"] = ts
    return out


def _job_scene(base: dict[str, Any], params: dict[str, Any], settings: dict[str, Any],
               source: str | None, scene_source: str | None) -> dict[str, Any]:
    """The job's scene table: the base's keys, the plan's settings, the sweep's values;
    validated, an error naming the plan key it came from."""
    from leafwind.scene.config import SINGLE_LEAF_CAMERA, SceneConfig, parse_scene_config

    data = json.loads(json.dumps(base))
    if any(k.startswith("layout.") for k in params) and "camera" in data and \
            SceneConfig.model_validate(data).camera == SINGLE_LEAF_CAMERA:
        data.pop("camera")  # as Scene.with_: another layout is framed on its bounds
    for k in ("duration", "fps"):
        if k in settings:
            data[k] = settings[k]
    if "size" in settings:
        _set(data, "output.width", settings["size"][0])
        _set(data, "output.height", settings["size"][1])
    for k, v in params.items():
        _set(data, k, v)
    try:
        cfg = parse_scene_config(data)
    except ConfigError as exc:
        key = exc.param or ""
        owner = next((k for k in params if key == k or key.startswith(k + ".")), None)
        if owner is None:
            owner = {"output.width": "size", "output.height": "size"}.get(key, key)
            if owner not in settings:
                owner = None
        fields: dict[str, Any] = ({"allowed": exc.allowed, "value": exc.value}
                                  if exc.has_value else {"allowed": exc.allowed})
        if owner is None:  # a key of the base scene (read already; a combination's fault)
            raise ConfigError(exc.message, param=exc.param, source=scene_source or source,
                              **({} if exc.message else fields)) from None
        shown = _sweep_key(owner) if owner in params else owner
        raise ConfigError(exc.message, param=shown, source=source,
                          **({} if exc.message else fields)) from None
    return cfg.model_dump(mode="json", exclude_unset=True)


def job_scene_text(job: Job) -> str:
    """The job's scene as a scene file (its folder's ``scene.toml``): the keys the job's
    scene sets, and only those, so that a scene left to frame itself (no ``[camera]``)
    still does when the file is rendered alone."""
    from leafwind.scene.toml_writer import _HEADER, _value

    def table(data: dict[str, Any], path: list[str], out: list[str]) -> None:
        scalars = [f"{k} = {_value('.'.join([*path, k]), v)}" for k, v in data.items()
                   if not isinstance(v, dict) and v is not None]
        subs = [(k, v) for k, v in data.items() if isinstance(v, dict)]
        if path and (scalars or not subs):
            out.append(f"\n[{'.'.join(path)}]")
        out.extend(scalars)
        for k, v in subs:
            table(v, [*path, k], out)

    lines: list[str] = [f"# job {job.id} of a leafwind batch plan"]
    table(job.scene, [], lines)
    return _HEADER + "\n".join(lines) + "\n"


def job_scene(job: Job) -> Any:
    """The :class:`~leafwind.scene.Scene` of a job."""
    from leafwind.scene import Scene
    from leafwind.scene.config import SceneConfig

    return Scene(SceneConfig.model_validate(job.scene), base_dir=Path(job.base_dir))


def check_plan(plan: Plan) -> None:
    """Every check a job would make before its work, for every job, now.

    The render settings (an mp4 needs an even size) and the memory and work budgets of
    each job's outputs; the scene's own checks (:meth:`Scene.check`: the rig, the leaf's
    shape, a texture file) once per combination of the sweep's values other than seeds,
    which change no check's outcome.
    """
    from leafwind._budget import MAX_LEAF_FRAMES, BudgetError, check_estimate, memory_budget
    from leafwind.render.job import QUALITY, check_render_settings
    from leafwind.scene.budget import export_estimate, poses_estimate, render_estimate

    budget = memory_budget(None)
    checked: set[str] = set()
    for job in plan.jobs:
        scene = job_scene(job)
        where = (f"job {job.id}" if job.params else "the job")
        try:
            kinds = {output_kind(o): o for o in job.outputs}
            samples, shadow, _ = QUALITY[job.quality]
            for o in job.outputs:
                kind = output_kind(o)
                if kind == "video" or kind == "frames":
                    fmt = "frames" if kind == "frames" else (
                        "gif" if o.lower().endswith(".gif") else "mp4")
                    check_render_settings(scene, fmt, quality=job.quality)
                    check_estimate(render_estimate(scene, samples=samples,
                                                   shadow_size=shadow, fmt=fmt),
                                   budget, max_leaf_frames=MAX_LEAF_FRAMES)
                elif kind == "export":
                    check_estimate(export_estimate(scene), budget,
                                   max_leaf_frames=MAX_LEAF_FRAMES)
                elif kind == "poses":
                    check_estimate(poses_estimate(scene), budget)
            if "poster" in kinds:
                check_render_settings(scene, "frames", quality=job.quality)
            if "export" in kinds and Path(kinds["export"]).suffix.lower().startswith(".usd"):
                from leafwind.export.usd import require_usd

                require_usd()
            key = json.dumps({k: v for k, v in job.params.items()
                              if k not in _NO_CHECK_KEYS}, sort_keys=True)
            if key not in checked:
                scene.check()
                checked.add(key)
        except ConfigError as exc:
            if exc.source is not None:
                raise
            raise ConfigError(f"{where}: {exc}", source=plan.source) from None
        except BudgetError:
            raise  # names the figure and the settings; the plan's keys of the same names
        except LeafwindError as exc:
            raise type(exc)(f"{where}: {exc}") from None
