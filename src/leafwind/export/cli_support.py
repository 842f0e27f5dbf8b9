"""What ``leafwind export`` does, as a function the CLI calls (and tests can call).

Everything that can fail on the user's input fails before the progress bar starts; the
files are written atomically, so Ctrl-C leaves either whole files or none.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from leafwind._progress import progress_bar
from leafwind.errors import ExportError

__all__ = ["export_progress", "exporter", "run_export"]


def exporter(output: Path, name: str = "output") -> Callable[..., list[Path]]:
    """The writer for ``output``, by its suffix: glTF (.glb, .gltf) or USD (.usda, .usdc,
    .usd, .usdz); the path is checked here, before any work."""
    from leafwind.export.gltf import GLTF_SUFFIXES, check_gltf_path, save_gltf
    from leafwind.export.usd import USD_SUFFIXES, check_usd_path, require_usd, save_usd

    suffix = Path(output).suffix.lower()
    if suffix in GLTF_SUFFIXES:
        check_gltf_path(output, name)
        return save_gltf
    if suffix in USD_SUFFIXES:
        check_usd_path(output, name)
        require_usd()
        return save_usd
    shown = ", ".join((*GLTF_SUFFIXES, *USD_SUFFIXES)[:-1]) + " or " + USD_SUFFIXES[-1]
    raise ExportError(param=name, value=str(output), allowed=f"a {shown} file",
                      hint="or a .html file, or a folder with --format web, for the live "
                           "web page")


def run_export(*, scene_file: Path | None, output: Path, duration: float | None,
               fps: float | None, seed: int | None, tolerance: float | None,
               loop: bool | None, texture_size: int, max_memory: str | None = None,
               max_leaf_frames: str | int | None = None, fmt: str | None = None,
               branches: str | None = None, bend: bool = False) -> list[str]:
    """Export and return the lines to print; raises LeafwindError on bad input.

    Past the memory or work budget (``--max-memory``, ``--max-leaf-frames``), or a .glb
    over 4 GiB, the refusal comes before the scene is built and names the flags. A
    ``.html`` output or ``fmt`` ``"web"`` / ``"html"`` writes the live web page
    (:mod:`leafwind.export.web`).
    """
    from leafwind._budget import MAX_LEAF_FRAMES, memory_budget, parse_count
    from leafwind._io import check_writable
    from leafwind.export.usd import USD_SUFFIXES
    from leafwind.scene import load_scene

    usd = Path(output).suffix.lower() in USD_SUFFIXES
    web = fmt is not None or Path(output).suffix.lower() in (".html", ".htm")
    extra: dict[str, Any] = {}
    if bend:
        if usd or web:
            raise ExportError(param="bend", value=True,
                              allowed="left out for a USD or web output (a USD point "
                                      "instancer cannot deform its instances; the web page "
                                      "bends the blades itself)")
        extra["bend"] = True
    if branches is not None:
        if not usd:
            raise ExportError(param="branches", value=branches,
                              allowed="left out for a glTF or web output (it applies to "
                                      ".usda, .usdc, .usd and .usdz)")
        from leafwind.export.usd import check_branch_layout

        extra["branches"] = check_branch_layout(branches)
    if web:
        if tolerance is not None:
            raise ExportError(param="tolerance", value=tolerance,
                              allowed="unset for a web page (it bakes no keys: the wind is "
                                      "evaluated live)")
        return _run_web(scene_file=scene_file, output=output, duration=duration, fps=fps,
                        seed=seed, loop=loop, texture_size=texture_size, fmt=fmt)
    save = exporter(output)
    check_writable(output)  # before the scene's work
    budget = memory_budget(max_memory, name="--max-memory")
    work = (MAX_LEAF_FRAMES if max_leaf_frames is None
            else parse_count(max_leaf_frames, "--max-leaf-frames"))
    scene = load_scene(scene_file)
    if seed is not None:
        scene = scene.with_(seed=seed)
    # glTF bakes a chunk of leaves at a time, USD a window of time samples.
    label = "baking samples" if usd else "baking leaves"
    with export_progress(label=label) as progress:
        paths = save(output, scene, duration=duration, fps=fps, tolerance=tolerance,
                     loop=loop, texture_resolution=texture_size, progress=progress,
                     max_memory=budget, max_leaf_frames=work, **extra)
    return [f"wrote {p}" for p in paths]


def _run_web(*, scene_file: Path | None, output: Path, duration: float | None,
             fps: float | None, seed: int | None, loop: bool | None, texture_size: int,
             fmt: str | None) -> list[str]:
    from leafwind.export.web import check_web_path, save_web
    from leafwind.scene import load_scene

    fmt = check_web_path(output, fmt)
    scene = load_scene(scene_file)
    changes = {k: v for k, v in (("seed", seed), ("duration", duration), ("fps", fps),
                                 ("loop", loop)) if v is not None}
    if changes:
        scene = scene.with_(**changes)
    paths = save_web(output, scene, fmt=fmt, texture_resolution=texture_size)
    return [f"wrote {paths[0] if fmt == 'html' else output}"]


def export_progress(console: Any = None, *, label: str = "baking leaves"):
    """The export's progress bar over the leaves (glTF) or time samples (USD) baked (see
    :mod:`leafwind._progress`)."""
    return progress_bar(label, console=console)
