"""The ``leafwind`` command line: parse, call the API, report.

Anything the CLI does, the Python API does too; this module only turns arguments into API
calls, shows progress, and turns a :class:`~leafwind.errors.LeafwindError` (or a usage
error) into one line on stderr and exit status 1, with no traceback and no output file,
and prints each :class:`~leafwind.errors.LeafwindWarning` as one ``leafwind: warning:``
line. The error's ``param`` names the flag the user typed (:data:`FLAGS`); any other
exception is a bug, reported as one ``internal error`` line with exit status 2
(``--debug`` shows its traceback).

Heavy imports (matplotlib, moderngl, ffmpeg) happen inside the commands that need them,
so ``leafwind --help`` stays fast.
"""

from __future__ import annotations

import contextlib
import enum
import sys
import traceback
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

import typer
from typer.core import TyperGroup

from leafwind import __version__
from leafwind.errors import LeafwindError, LeafwindWarning

# Typer ≥ 0.2x vendors its own click; older releases raise click's exceptions. Accept both.
_USAGE_ERRORS: tuple[type[BaseException], ...] = ()
try:
    from typer import TyperException as _TyperException

    _USAGE_ERRORS += (_TyperException,)
except ImportError:  # pragma: no cover - older typer
    pass
try:  # pragma: no cover - only where click is installed
    import click as _click

    _USAGE_ERRORS += (_click.ClickException,)
    _EXITS: tuple[type[BaseException], ...] = (typer.Exit, _click.exceptions.Exit)
    _ABORTS: tuple[type[BaseException], ...] = (typer.Abort, _click.exceptions.Abort)
except ImportError:
    _EXITS = (typer.Exit,)
    _ABORTS = (typer.Abort,)

#: The order ``leafwind --help`` lists the commands in: the main job first.
COMMAND_ORDER = ("render", "view", "export", "poses", "wind", "batch", "mesh", "noise",
                 "scene")


class _OrderedGroup(TyperGroup):
    def list_commands(self, ctx: Any) -> list[str]:
        names = list(super().list_commands(ctx))
        rank = {n: i for i, n in enumerate(COMMAND_ORDER)}
        return sorted(names, key=lambda n: rank.get(n, len(rank)))


app = typer.Typer(
    name="leafwind",
    cls=_OrderedGroup,
    help="Leaves that move naturally in wind: noise, meshes, poses, renders and exports.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


class _Run:
    """What this run of :func:`main` knows: the command and ``--debug``."""

    command: str | None = None
    debug: bool = False


def _version(value: bool) -> None:
    if value:
        typer.echo(f"leafwind {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    ctx: typer.Context,
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="Show the version."),
    ] = False,
    debug: Annotated[bool, typer.Option(
        "--debug", help="On an error, show the traceback (and numpy's warnings).")] = False,
) -> None:
    """Leaves that move naturally in wind."""
    _Run.command = ctx.invoked_subcommand
    _Run.debug = debug


def fail(message: str | None = None, **fields: Any) -> None:
    """Raise the error the CLI reports as one line with exit status 1 (``fields``:
    ``param``, ``value``, ``allowed``, as :class:`LeafwindError` takes them)."""
    raise LeafwindError(message, **fields)


# ------------------------------------------------------------ flags, choices
_SCENE_FLAGS = {"duration": "--duration", "fps": "--fps", "seed": "--seed", "rng": "--seed"}

#: The flag each command's errors name, by the API parameter a
#: :class:`~leafwind.errors.LeafwindError` carries as ``param`` (the Python API keeps its
#: own names). An error about a scene file names its key path instead, and is left as it is.
#: The budget flags of every command that takes them (a refusal names them).
_BUDGET_FLAGS = {"max_memory": "--max-memory", "max_leaf_frames": "--max-leaf-frames"}

FLAGS: dict[str, dict[str, str]] = {
    "scene": dict(_BUDGET_FLAGS),
    "noise": {**_BUDGET_FLAGS, "n_levels": "--levels", "beta": "--beta", "hurst": "--hurst",
              "sigma": "--sigma", "size": "--count", "size[0]": "--count",
              "count": "--count", "method": "--method", "rng": "--seed", "seed": "--seed",
              "dtype": "--dtype", "periodic": "--periodic", "output": "--output",
              "plot": "--plot"},
    "poses": {**_SCENE_FLAGS, **_BUDGET_FLAGS, "output": "--output", "plot": "--plot",
              "dtype": "--dtype"},
    "wind": {**_SCENE_FLAGS, **_BUDGET_FLAGS, "at": "--at", "points": "--at",
             "output": "--output", "plot": "--plot"},
    "export": {**_SCENE_FLAGS, **_BUDGET_FLAGS, "texture_resolution": "--texture-size",
               "texture_size": "--texture-size", "tolerance": "--tolerance", "loop": "--loop",
               "output": "--output", "format": "--format", "fmt": "--format",
               "branches": "--usd-branches", "bend": "--bend"},
    "mesh": {**_BUDGET_FLAGS, "texture_resolution": "--texture-size", "detail": "--detail",
             "max_triangles": "--max-triangles",
             "resolution": "--texture-size", "texture_size": "--texture-size",
             "rng": "--seed", "seed": "--seed", "fold_deg": "--fold", "curl_deg": "--curl",
             "length": "--length", "petiole_end": "--petiole-end", "output": "--output",
             "preview": "--preview", "outline": "--outline", "image": "--image",
             "texture": "--texture"},
    "render": {**_SCENE_FLAGS, **_BUDGET_FLAGS, "size": "--size", "quality": "--quality",
               "motion": "--motion",
               "poster": "--poster", "output": "--output", "segments": "--segments",
               "executor": "--executor", "address": "--address", "workers": "--workers"},
    "batch": {"executor": "--executor", "address": "--address", "workers": "--workers",
              "outdir": "--output"},
    "view": {**_BUDGET_FLAGS, "size": "--size", "quality": "--quality", "motion": "--motion",
             "save_to": "--save-to", "action": "--at", "actions": "--at"},
}


def error_line(exc: LeafwindError, command: str | None) -> str:
    """The one line ``leafwind COMMAND`` prints for ``exc`` (without ``leafwind:
    error:``): its message, naming the flag of :data:`FLAGS` for its ``param`` (a budget
    refusal, which names several settings, for each of them)."""
    from leafwind._budget import BudgetError

    if isinstance(exc, BudgetError):
        return _one_line(str(exc.renamed(FLAGS.get(command or "", {}))))
    flag = None
    if exc.param is not None and not getattr(exc, "source", None):
        flag = FLAGS.get(command or "", {}).get(exc.param)
    return _one_line(exc.describe(flag) if flag is not None else str(exc))
class Quality(enum.StrEnum):
    draft = "draft"
    normal = "normal"
    high = "high"


class Motion(enum.StrEnum):
    gpu = "gpu"
    cpu = "cpu"


class UsdBranches(enum.StrEnum):   # leafwind.export.usd.BRANCH_LAYOUTS
    instanced = "instanced"
    xforms = "xforms"


class Method(enum.StrEnum):
    mpd = "mpd"
    sra = "sra"
    spectral = "spectral"
    exact = "exact"


class Executor(enum.StrEnum):
    local = "local"
    ray = "ray"


class Dtype(enum.StrEnum):
    float64 = "float64"
    float32 = "float32"


# ----------------------------------------------------------------- budgets (limits)
MAX_MEMORY_HELP = ("Memory budget, e.g. 4G or 512M (default: half of the memory this process "
                   "may use; see docs/limits.md).")
MAX_LEAF_FRAMES_HELP = ("Work budget in leaf-frames (leaves × frames), e.g. 2e10 (default "
                        "1e10).")


# --------------------------------------------------------------------------- noise
@app.command("noise")
def noise_cmd(
    output: Annotated[
        Path, typer.Option("--output", "-o", help="Output file: .npy or .csv.")
    ],
    method: Annotated[Method, typer.Option(help="Generator.")] = Method.mpd,
    beta: Annotated[float | None, typer.Option(
        help="Spectral exponent β (1 < β < 3). Default: 2.0 (Brownian motion) unless "
             "--hurst is given.")] = None,
    hurst: Annotated[float | None, typer.Option(
        help="Hurst exponent H (β = 2H + 1), instead of --beta.")] = None,
    levels: Annotated[
        int, typer.Option(help="Levels: each series has 2**levels + 1 samples.")
    ] = 12,
    count: Annotated[int, typer.Option(help="Number of independent series.")] = 1,
    sigma: Annotated[float, typer.Option(help="Standard deviation of X(1).")] = 1.0,
    seed: Annotated[int | None, typer.Option(help="Random seed (default: fresh entropy).")] = None,
    periodic: Annotated[bool, typer.Option("--periodic", help="Make each series loop.")] = False,
    dtype: Annotated[Dtype, typer.Option(help="Sample type.")] = Dtype.float64,
    plot: Annotated[
        Path | None, typer.Option(help="Also write a PNG: series and log-log PSD.")
    ] = None,
    max_memory: Annotated[str | None, typer.Option(help=MAX_MEMORY_HELP)] = None,
) -> None:
    """Generate 1/f^β noise (fractional Brownian motion) and report its fitted β and H.

    β and H are fitted on at most the first 1,048,576 samples of each series (fBm's
    increments are stationary, so a prefix is a sample of the same process).
    """
    import numpy as np
    from rich.console import Console

    from leafwind._budget import (
        FIT_BYTES_PER_SAMPLE,
        FIT_MAX_SAMPLES,
        PLOT_BYTES,
        Estimate,
        Part,
        check_estimate,
        memory_budget,
    )
    from leafwind.noise import fbm, hurst_exponent, spectral_exponent
    from leafwind.noise._params import check_dtype, check_levels, fbm_bytes

    out_path = _check_noise_outputs(output, plot)
    if count < 1:
        fail(param="count", value=count, allowed="≥ 1")
    if beta is not None and hurst is not None:
        fail(f"give --beta or --hurst, not both (β = 2H + 1), got --beta {beta:g} "
             f"and --hurst {hurst:g}")
    if beta is None and hurst is None:
        beta = 2.0
    method_name = method.value
    n_levels = check_levels(levels)
    dt = check_dtype(dtype.value)
    n = (1 << n_levels) + 1
    series_len = n - 1 if periodic else n
    fit_len = min(series_len, FIT_MAX_SAMPLES)
    fit_rows = count if fit_len >= 64 else 0
    plot_rows = min(count, max(1, FIT_MAX_SAMPLES // fit_len))
    est = Estimate("noise", (
        Part("samples", fbm_bytes(n_levels, (count,), method_name, dt), ("n_levels", "size")),
        Part("β and H fit", min(fit_rows * fit_len, max(fit_len, FIT_MAX_SAMPLES))
             * FIT_BYTES_PER_SAMPLE, ()),
        Part("plot", 0 if plot is None else 2 * plot_rows * fit_len * FIT_BYTES_PER_SAMPLE
             + PLOT_BYTES, ("plot",)),
    ))
    budget = memory_budget(max_memory, name="--max-memory")
    check_estimate(est, budget)
    x = fbm(levels, beta=beta, hurst=hurst, sigma=sigma, size=count, method=method_name,
            periodic=periodic, rng=seed, dtype=dt, max_memory=budget)
    series = x[:, :-1] if periodic else x
    fit = series[:, :fit_len]  # a view: the fit's memory is bounded, not the series'
    b = np.atleast_1d(spectral_exponent(fit)) if fit_rows else None
    h = np.atleast_1d(hurst_exponent(fit)) if fit_rows else None
    png = None
    if plot is not None:
        from leafwind.plot import noise_figure

        target = beta if beta is not None else 2 * float(hurst) + 1  # type: ignore[arg-type]
        png = noise_figure(fit[:plot_rows], beta_target=target, method=method_name)
    _write_noise_outputs(out_path, x, plot, png)
    console = Console(stderr=False, highlight=False, soft_wrap=True)  # never split a shape
    console.print(f"wrote {out_path} {x.shape} {x.dtype}")
    prefix = f", first {fit_len:,} samples" if fit_len < series_len else ""
    if b is not None and h is not None and len(b) == 1:
        console.print(f"fitted beta = {b[0]:.3f}   H = {h[0]:.3f}   (1 series{prefix})")
    elif b is not None and h is not None:
        console.print(f"fitted beta = {b.mean():.3f} ± {b.std():.3f}   "
                      f"H = {h.mean():.3f} ± {h.std():.3f}   over {len(b)} series{prefix}")
    else:
        console.print("series too short (< 64 samples) to fit β and H")
    if plot is not None:
        console.print(f"wrote {plot}")


def _check_noise_outputs(output: Path, plot: Path | None) -> Path:
    """Suffixes and writability of ``--output`` and ``--plot``, before the work."""
    from leafwind._io import check_outputs
    from leafwind.export.arrays import check_array_path

    out_path = check_array_path(output, "output")
    if plot is not None:
        from leafwind.plot import check_png_path

        check_png_path(plot, "plot")
    check_outputs(out_path, plot)
    return out_path


def _write_noise_outputs(output: Path, x: Any, plot: Path | None, png: bytes | None) -> None:
    """The array and its plot as one set: both, or neither (the older files kept). The
    array is streamed into its temporary file, never held serialised in memory."""
    from leafwind._io import write_files_atomic
    from leafwind.export.arrays import write_array

    files: dict[Path, Any] = {output: lambda tmp: write_array(tmp, x, output.suffix)}
    if plot is not None and png is not None:
        files[plot] = png
    write_files_atomic(files)


# ------------------------------------------------------------------ poses, scene
scene_app = typer.Typer(help="Scene files: print the default, check one.", no_args_is_help=True)
app.add_typer(scene_app, name="scene")


@scene_app.command("default")
def scene_default_cmd() -> None:
    """Print the embedded default scene as a commented TOML file to start from."""
    from leafwind.scene import default_scene_text

    typer.echo(default_scene_text(), nl=False)


@scene_app.command("check")
def scene_check_cmd(
    file: Annotated[Path, typer.Argument(help="Scene file (.toml).")],
    max_memory: Annotated[str | None, typer.Option(help=MAX_MEMORY_HELP)] = None,
    max_leaf_frames: Annotated[str | None, typer.Option(help=MAX_LEAF_FRAMES_HELP)] = None,
    allow_outside_output: Annotated[bool, typer.Option(
        "--allow-outside-output",
        help="Accept an [output] path outside the scene file's folder, as render "
             "--allow-outside-output does.")] = False,
) -> None:
    """Validate a scene file as render, export and poses would: one line saying what is
    wrong, or a summary and what render, export and poses of it will need (memory,
    leaf-frames) against the budgets."""
    from leafwind.render.job import QUALITY
    from leafwind.scene import load_scene
    from leafwind.scene.cli_support import check_scene, check_scene_budgets

    scene = load_scene(file)
    # Before anything is built: a scene too big for the budgets is refused in an instant.
    estimate = check_scene_budgets(scene, render_quality=QUALITY["normal"][:2],
                                   max_memory=max_memory, max_leaf_frames=max_leaf_frames)
    # every check render, export and poses make of it
    notes = check_scene(scene, file, allow_outside_output=allow_outside_output)
    rig = scene.rig
    c = scene.config
    from leafwind._text import plural

    ell = scene.wind.correlation_length
    gusts = "one gust across the wind" if ell == float("inf") else f"gusts {ell:.3g} m across"
    typer.echo(f"{file}: ok: {plural(scene.n_leaves, 'leaf', 'leaves')} on "
               f"{plural(len(rig.branches), 'branch', 'branches')}, "
               f"{c.layout.kind} layout, wind {c.wind.preset} {scene.wind.speed:g} m/s "
               f"({gusts}), "
               f"{c.duration:g} s at {c.fps:g} fps")
    typer.echo(estimate)
    for line in notes:
        typer.echo(line)


@app.command("poses")
def poses_cmd(
    scene_file: Annotated[
        Path | None, typer.Argument(metavar="SCENE", help="Scene file (default: embedded).")
    ] = None,
    output: Annotated[Path, typer.Option("--output", "-o", help="Output .npz.")] = Path(
        "poses.npz"),
    duration: Annotated[float | None, typer.Option(help="Seconds (default: the scene's).")] = None,
    fps: Annotated[float | None, typer.Option(help="Frames per second (default: the scene's).")
                   ] = None,
    seed: Annotated[int | None, typer.Option(help="Seed (default: the scene's).")] = None,
    plot: Annotated[Path | None, typer.Option(help="Also write leaf-tip trajectories (PNG).")
                    ] = None,
    compare_helix: Annotated[
        bool, typer.Option("--compare-helix", help="Add the with/without coupling panel.")
    ] = False,
    dtype: Annotated[Dtype, typer.Option(
        help="Type of world, local, noise, angles, displacement, flutter, bend (float32: "
             "half the file, "
             "each value the float64 one rounded, relative error ≤ 6e-8).")
    ] = Dtype.float64,
    max_memory: Annotated[str | None, typer.Option(help=MAX_MEMORY_HELP)] = None,
) -> None:
    """Compute every leaf's poses (equations 9-13, on the branch hierarchy); write an .npz.

    The .npz holds, for L leaves, T frames and B branches (float64; metres, seconds,
    radians; +Y up):

    
      times         (T,)           frame times, s
      world         (L, T, 4, 4)   lamina world transform = branch · attachment · local · F
      local         (L, T, 4, 4)   T(SX, SY, 0) · R_Y(θY) · R_X(θX) · R_Z(θR)
      noise         (L, 3, T)      NX, NY, NR, each in [-1, 1]
      angles        (L, T, 3)      θX, θY, θR, rad (eqs. 9, 10, 13; θX > 0: tip down)
      displacement  (L, T, 2)      SX, SY, m (eqs. 11, 12)
      flutter       (L, T, 2)      pitch, twist of the flutter F about the lamina base, rad
      bend          (L, T, 2)      bend, curl of the blade, rad (0 with flutter/bend off)
      WX WY WR DX DY a  (L,)       the motion parameters of each leaf
      attachment    (L, 4, 4)      leaf frame on its twig; branch_index (L,) int
      branch_parent (B,) int       parent branch (-1: the world); leaf_scale (L,)
      seed, fps, scene             scene seed, frame rate, the scene as JSON text
      bank_* ...                   every noise channel per axis (see docs/poses.md)

    Every array, with bank_*: docs/poses.md. --dtype float32 stores the seven motion arrays
    in float32 (times and parameters unchanged). The arrays are streamed into the file a
    tile of leaves × frames at a time: the memory does not grow with the frames, but the
    output's disk needs their uncompressed size (352 bytes per leaf-frame, 176 in float32)
    free while it writes (docs/limits.md).
    """
    from leafwind.scene import load_scene
    from leafwind.scene.cli_support import check_time_options, run_poses

    check_time_options(duration, fps)
    scene = load_scene(scene_file)
    changes = {k: v for k, v in (("duration", duration), ("fps", fps), ("seed", seed))
               if v is not None}
    run_poses(scene.with_(**changes) if changes else scene, output=output, plot=plot,
              compare_helix=compare_helix, max_memory=max_memory, dtype=dtype.value)


@app.command("wind")
def wind_cmd(
    scene_file: Annotated[
        Path | None, typer.Argument(metavar="SCENE", help="Scene file (default: embedded).")
    ] = None,
    at: Annotated[list[str] | None, typer.Option(
        "--at", metavar="X,Z",
        help="A ground point (metres) to sample, repeatable (default: the leaves' centre "
             "and one gust length across the wind each side).")] = None,
    output: Annotated[Path, typer.Option("--output", "-o", help="Output .npz.")] = Path(
        "wind.npz"),
    duration: Annotated[float | None, typer.Option(help="Seconds (default: the scene's).")] = None,
    fps: Annotated[float | None, typer.Option(help="Samples per second (default: the "
                                                   "scene's frame rate).")] = None,
    seed: Annotated[int | None, typer.Option(help="Seed (default: the scene's).")] = None,
    plot: Annotated[Path | None, typer.Option(
        help="Also write a map of the field at mid-clip and the traces at the points (PNG).")
    ] = None,
    max_memory: Annotated[str | None, typer.Option(help=MAX_MEMORY_HELP)] = None,
) -> None:
    """Sample the scene's gust field (the wind's input to every leaf's X, Y, R noise);
    write an .npz.

    The .npz holds, for P points and T times: times (T,) s; points (P, 2) x, z in metres;
    gust (P, T, 3), what the field adds to the NX, NY, NR of a leaf at each point
    (gustiness × the field, which is in [-1, 1]). The field is the one the scene's leaves
    read (same seed, lattice and loop; docs/method.md, "The gust field").
    """
    from leafwind.scene import load_scene
    from leafwind.scene.cli_support import (
        check_time_options,
        default_wind_points,
        parse_points,
        run_wind,
    )

    check_time_options(duration, fps)
    points = parse_points(at) if at else None
    scene = load_scene(scene_file)
    changes = {k: v for k, v in (("duration", duration), ("fps", fps), ("seed", seed))
               if v is not None}
    scene = scene.with_(**changes) if changes else scene
    run_wind(scene, points=default_wind_points(scene) if points is None else points,
             output=output, plot=plot, max_memory=max_memory)


# ------------------------------------------------------------------ export (glTF, USD)
@app.command("export")
def export_cmd(
    scene_file: Annotated[
        Path | None, typer.Argument(metavar="SCENE", help="Scene file (default: embedded).")
    ] = None,
    output: Annotated[
        Path, typer.Option("--output", "-o",
                           help="scene.glb (one file), scene.gltf (+ .bin, .png), scene.usda "
                                "or .usdc / .usd (+ .png), scene.usdz (one package), or "
                                "scene.html (the live web page, one file).")
    ] = Path("scene.glb"),
    fmt: Annotated[str | None, typer.Option(
        "--format", help="'web': the live web page as a folder (-o DIR/: index.html, "
                         "leafwind-wind.js, the scene's data, three.js); 'html': one file.")
    ] = None,
    duration: Annotated[float | None, typer.Option(help="Seconds (default: the scene's).")] = None,
    fps: Annotated[float | None, typer.Option(help="Keys per second (default: the scene's).")
                   ] = None,
    seed: Annotated[int | None, typer.Option(help="Seed (default: the scene's).")] = None,
    tolerance: Annotated[float | None, typer.Option(
        help="Drop keys that linear interpolation reproduces within this many metres "
             "(rotations: radians per metre of reach). Default: keep every key.")] = None,
    loop: Annotated[bool | None, typer.Option(
        "--loop/--no-loop", help="Last key = first key (default: when the motion loops).")
    ] = None,
    texture_size: Annotated[int, typer.Option(help="Leaf texture pixels (longer side).")] = 512,
    bend: Annotated[bool, typer.Option(
        "--bend", help="glTF only: carry the blades' bend and curl as morph targets with "
                       "animated weights (5 to 14 per leaf and key; within 1 % of the "
                       "blade's length).")] = False,
    usd_branches: Annotated[UsdBranches | None, typer.Option(
        help="USD only: branches as one point instancer (instanced, the default) or as "
             "nested animated Xforms to edit one by one (xforms, slower).")] = None,
    max_memory: Annotated[str | None, typer.Option(help=MAX_MEMORY_HELP)] = None,
    max_leaf_frames: Annotated[str | None, typer.Option(help=MAX_LEAF_FRAMES_HELP)] = None,
) -> None:
    """Export the scene with its wind motion baked (a glTF 2.0 animation or a USD stage),
    or live: a web page that plays the wind for ever (.html, or --format web).

    Memory grows with leaves × keys (the file, held about twice while it is joined): past
    the memory or work budget, or a .glb over 4 GiB, it refuses before any work with the
    figure (docs/limits.md).
    """
    from leafwind.export.cli_support import run_export

    for line in run_export(scene_file=scene_file, output=output, duration=duration, fps=fps,
                           seed=seed, tolerance=tolerance, loop=loop,
                           texture_size=texture_size, max_memory=max_memory,
                           max_leaf_frames=max_leaf_frames, fmt=fmt, bend=bend,
                           branches=None if usd_branches is None else str(usd_branches)):
        typer.echo(line)


# ---------------------------------------------------------------------- mesh
@app.command("mesh")
def mesh_cmd(
    output: Annotated[
        Path, typer.Option("--output", "-o", help="Output: .obj (+ .mtl, .png) or .glb.")
    ],
    outline: Annotated[
        Path | None, typer.Option(help="Outline file (.csv, .json, .svg); default Cornus walteri.")
    ] = None,
    image: Annotated[
        Path | None, typer.Option(help="Photo or scan of a leaf on a plain background.")
    ] = None,
    texture: Annotated[
        Path | None, typer.Option(help="Your own texture image (covers the outline's box).")
    ] = None,
    petiole_end: Annotated[
        str | None, typer.Option(help="With --image: top, bottom, left or right.")
    ] = None,
    length: Annotated[
        float | None, typer.Option(help="With --image: lamina length in metres.")
    ] = None,
    fold: Annotated[float, typer.Option(help="Midrib fold per half, degrees.")] = 0.0,
    curl: Annotated[float, typer.Option(help="Curl along the midrib, degrees.")] = 0.0,
    detail: Annotated[int, typer.Option(help="Grid divisions along the lamina (0: outline only).")
                      ] = 0,
    max_triangles: Annotated[
        int | None, typer.Option(help="Level of detail: at most this many triangles per side "
                                      "(at least 4).")
    ] = None,
    texture_size: Annotated[int, typer.Option(help="Procedural texture size, pixels.")] = 512,
    seed: Annotated[int, typer.Option(help="Seed of the procedural texture.")] = 0,
    preview: Annotated[
        Path | None, typer.Option(help="Also write a PNG: outline, triangles, texture + uvs.")
    ] = None,
    max_memory: Annotated[str | None, typer.Option(help=MAX_MEMORY_HELP)] = None,
) -> None:
    """Build a leaf (lamina + petiole, textured) and write it as OBJ or glb."""
    from leafwind.geometry.cli_support import run_mesh

    for line in run_mesh(
        output=output, outline=outline, image=image, texture=texture, petiole_end=petiole_end,
        length=length, fold_deg=fold, curl_deg=curl, detail=detail,
        max_triangles=max_triangles, texture_size=texture_size, seed=seed, preview=preview,
        max_memory=max_memory,
    ):
        typer.echo(line)


# -------------------------------------------------------------------- render
@app.command("render")
def render_cmd(
    scene: Annotated[
        Path | None, typer.Argument(metavar="SCENE",
                                    help="Scene TOML file (default: the embedded scene).")
    ] = None,
    output: Annotated[
        str | None, typer.Option(
            "--output", "-o",
            help="out.mp4 or out.gif, or a folder for PNG frames: a path ending in / "
                 "(frames/) or an existing folder. Default: the scene's [output] path, "
                 "relative to the scene file's folder.")
    ] = None,
    duration: Annotated[float | None, typer.Option(help="Seconds (default: scene's).")] = None,
    fps: Annotated[float | None, typer.Option(help="Frames per second (default: scene's).")] = None,
    size: Annotated[str | None, typer.Option(help="WIDTHxHEIGHT, e.g. 1280x720.")] = None,
    seed: Annotated[int | None, typer.Option(help="Override the scene's seed.")] = None,
    quality: Annotated[Quality, typer.Option(help="Render quality.")] = Quality.normal,
    motion: Annotated[Motion, typer.Option(
        help="gpu (evaluated on the GPU) or cpu (reference).")] = Motion.gpu,
    poster: Annotated[
        Path | None, typer.Option(help="Also write the middle frame as a PNG.")
    ] = None,
    allow_outside_output: Annotated[bool, typer.Option(
        "--allow-outside-output",
        help="Let the scene's [output] path lie outside the scene file's folder.")] = False,
    segments: Annotated[int | None, typer.Option(
        help="Split the frames into this many ranges rendered in parallel (an mp4 or a "
             "frames folder; docs/cluster.md).")] = None,
    executor: Annotated[Executor, typer.Option(
        help="With --segments: local (processes here) or ray (a Ray cluster).")
    ] = Executor.local,
    address: Annotated[str | None, typer.Option(
        help="With --executor ray: auto or ray://HOST:PORT (default: RAY_ADDRESS, else a "
             "local Ray instance).")] = None,
    workers: Annotated[int | None, typer.Option(
        help="With --segments: ranges at once (default: the cores).")] = None,
    max_memory: Annotated[str | None, typer.Option(help=MAX_MEMORY_HELP)] = None,
    max_leaf_frames: Annotated[str | None, typer.Option(help=MAX_LEAF_FRAMES_HELP)] = None,
) -> None:
    """Render a scene's leaves in the wind to a video (OpenGL, headless).

    Frames stream to the encoder, so memory stays flat however long the video (a GIF's
    frames excepted); past the memory or work budget (leaves × frames) it refuses before
    any work with the figure (docs/limits.md).
    """
    from leafwind.render.cli_support import run_render

    split = {}
    if segments is not None or executor is not Executor.local or address or workers:
        split = {"segments": segments, "executor": executor.value, "address": address,
                 "workers": workers}
    for line in run_render(scene=scene, output=output, duration=duration, fps=fps, size=size,
                           seed=seed, quality=quality.value, motion=motion.value,
                           poster=poster, allow_outside_output=allow_outside_output,
                           max_memory=max_memory, max_leaf_frames=max_leaf_frames, **split):
        typer.echo(line)


# --------------------------------------------------------------------- batch
@app.command("batch")
def batch_cmd(
    plan: Annotated[Path, typer.Argument(metavar="PLAN", help="Batch plan (.toml).")],
    output: Annotated[Path | None, typer.Option(
        "--output", "-o", help="Output folder (default: the plan's name beside it, "
                               "e.g. sweep/ for sweep.toml).")] = None,
    executor: Annotated[Executor, typer.Option(
        help="local (a pool of processes here) or ray (a Ray cluster).")] = Executor.local,
    address: Annotated[str | None, typer.Option(
        help="With --executor ray: auto or ray://HOST:PORT (default: RAY_ADDRESS, else a "
             "local Ray instance).")] = None,
    workers: Annotated[int | None, typer.Option(
        help="Jobs at once (default: the cores, or what the cluster fits, over "
             "resources.num_cpus).")] = None,
    force: Annotated[bool, typer.Option(
        "--force", help="Redo the jobs the manifest records as done.")] = False,
) -> None:
    """Run a plan: a base scene, a sweep of scene keys, the outputs of each job.

    Each job's outputs go to OUTDIR/<job id>/, and OUTDIR/manifest.jsonl records every
    job (parameters, status, files with size and SHA-256, time, worker). A rerun skips
    the jobs whose files match the manifest. Exit status 3 when some job failed (after
    its retries); docs/cluster.md.
    """
    from leafwind.batch.cli_support import run_batch

    code = run_batch(plan, output=output, executor=executor.value, address=address,
                     workers=workers, force=force)
    if code:
        raise typer.Exit(code)


# ---------------------------------------------------------------------- view
@app.command("view")
def view_cmd(
    scene: Annotated[
        Path | None, typer.Argument(metavar="SCENE",
                                    help="Scene TOML file (default: the embedded scene).")
    ] = None,
    size: Annotated[str, typer.Option(help="Window WIDTHxHEIGHT.")] = "960x540",
    quality: Annotated[Quality, typer.Option(help="As render.")] = Quality.normal,
    motion: Annotated[Motion, typer.Option(
        help="gpu (evaluated on the GPU) or cpu (reference).")] = Motion.gpu,
    save_to: Annotated[
        Path, typer.Option(help="Where Ctrl+S saves the settings; screenshots, videos beside.")
    ] = Path("leafwind-view.toml"),
    at: Annotated[
        list[str] | None, typer.Option(
            help="Script: TIME:ACTION[=ARG] at scene time TIME (s); ACTION is screenshot, "
                 "window, save, set (=key.path=value), video, pause, play or quit. Repeat.")
    ] = None,
    help_: Annotated[bool, typer.Option("--help-overlay/--no-help-overlay",
                                        help="Show the keys on screen at start.")] = True,
    layout_json: Annotated[Path | None, typer.Option(hidden=True)] = None,
    max_memory: Annotated[str | None, typer.Option(help=MAX_MEMORY_HELP)] = None,
) -> None:
    """Play a scene in a window and tune the wind while it plays (extra: viewer)."""
    from leafwind.render.job import parse_size
    from leafwind.viewer import run_viewer
    from leafwind.viewer.app import parse_action

    dims = parse_size(size)
    actions = [parse_action(a) for a in at or ()]
    from leafwind._budget import memory_budget

    budget = memory_budget(max_memory, name="--max-memory")
    run_viewer(scene, size=dims, quality=quality.value, motion=motion.value,
               save_to=save_to, actions=actions, help=help_, layout_json=layout_json,
               max_memory=budget)


# ---------------------------------------------------------------- entry point
def main(argv: list[str] | None = None) -> int:
    """Run the CLI; return the exit status (used by the console script).

    0: done; 1: bad input (a :class:`LeafwindError`, a usage error, a file the system
    refused), one line on stderr; 2: an internal error (a bug), one line, the traceback
    with ``--debug``; 3: ``batch`` ran, and some of its jobs failed; 130 (or 128 + the
    signal): interrupted. numpy's RuntimeWarnings are shown only with ``--debug``.
    """
    _Run.command, _Run.debug = None, False
    with _warnings_as_lines():
        return _main(argv)


@contextlib.contextmanager
def _warnings_as_lines() -> Iterator[None]:
    """Show each :class:`~leafwind.errors.LeafwindWarning` as one ``leafwind: warning:``
    line on stderr, once per text (a scene's leaves share one outline); drop
    RuntimeWarnings (numpy's floating-point warnings) unless ``--debug``; other warnings
    are shown as Python shows them."""
    shown: set[str] = set()
    with warnings.catch_warnings():
        warnings.simplefilter("always", LeafwindWarning)
        previous = warnings.showwarning

        def show(message: Any, category: type[Warning], *args: Any, **kwargs: Any) -> None:
            if issubclass(category, RuntimeWarning) and not _Run.debug:
                return
            if not issubclass(category, LeafwindWarning):
                previous(message, category, *args, **kwargs)
                return
            text = _one_line(str(message))
            if text not in shown:
                shown.add(text)
                typer.echo(f"leafwind: warning: {text}", err=True)

        warnings.showwarning = show
        yield


def _main(argv: list[str] | None) -> int:
    from leafwind import _signals

    try:
        with _signals.terminate_as_interrupt():
            result = app(args=argv, standalone_mode=False, prog_name="leafwind")
    except LeafwindError as exc:
        _traceback(exc)
        typer.echo(f"leafwind: error: {error_line(exc, _Run.command)}", err=True)
        return 1
    except (KeyboardInterrupt, *_ABORTS):
        return _interrupted(130)
    except _EXITS as exc:
        return int(getattr(exc, "exit_code", 0) or 0)
    except _USAGE_ERRORS as exc:
        if type(exc).__name__ == "NoArgsIsHelpError":
            return main(["--help"])
        message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        # This typer words a bad choice "Invalid value for '--quality': Value error, 'x' is
        # not one of ...": drop the inner label.
        message = message.replace(": Value error, ", ": ")
        typer.echo(f"leafwind: error: {_one_line(message)}", err=True)
        return 1
    except OSError as exc:
        # The net for file-system failures no command anticipated: still one line.
        _traceback(exc)
        where = f"{exc.filename!r}: " if getattr(exc, "filename", None) else ""
        typer.echo(f"leafwind: error: {where}{exc.strerror or exc}", err=True)
        return 1
    except Exception as exc:
        # The last guard: anything else is a bug in leafwind, not the user's input.
        _traceback(exc)
        try:
            text = _one_line(str(exc)) or "(no message)"
        except Exception:  # an exception whose str() fails too
            text = "(no message)"
        if len(text) > 300:
            text = text[:297] + "..."
        hint = "" if _Run.debug else ("; rerun with --debug for the traceback "
                                      "(leafwind --debug COMMAND ...)")
        typer.echo(f"leafwind: internal error: {type(exc).__name__}: {text}{hint}", err=True)
        return 2
    code = int(result) if isinstance(result, int) else 0
    if code == 130:  # typer turns Ctrl-C inside a command into exit status 130
        return _interrupted(code)
    return code


def _interrupted(code: int) -> int:
    """Say that Ctrl-C, SIGTERM or SIGHUP stopped the command (each runs the same clean-up,
    :mod:`leafwind._signals`); return the shell's status for it, 128 + the signal."""
    import signal

    from leafwind import _signals

    signum = _signals.received()
    what = "interrupted" if signum is None else f"terminated ({signal.Signals(signum).name})"
    typer.echo(f"leafwind: {what}; outputs are written whole or not at all", err=True)
    return code if signum is None else 128 + signum


def _traceback(exc: BaseException) -> None:
    if _Run.debug:
        traceback.print_exception(exc, file=sys.stderr)


def _one_line(message: str) -> str:
    return " ".join(message.split())


def _console() -> None:  # pragma: no cover - thin wrapper
    sys.exit(main())


if __name__ == "__main__":  # pragma: no cover
    _console()
