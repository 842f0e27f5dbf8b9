"""Scenes: leaves + branches + wind + camera + output, from a TOML file.

``load_scene(path)`` reads and validates a file (None: the embedded default, printed by
``leafwind scene default``); :class:`Scene` builds the rig and computes poses;
:func:`poses_arrays` is the ``poses.npz`` contract (``docs/poses.md``);
:func:`write_poses_streamed` writes it a tile at a time (what ``leafwind poses`` does).
"""

from leafwind.scene.config import SceneConfig, default_scene_text, load_scene_config
from leafwind.scene.poses_file import (
    POSES_ARRAYS,
    poses_arrays,
    stream_poses,
    write_poses,
    write_poses_streamed,
)
from leafwind.scene.scene import Scene, load_scene
from leafwind.scene.toml_writer import scene_toml

__all__ = [
    "POSES_ARRAYS",
    "Scene",
    "SceneConfig",
    "default_scene_text",
    "load_scene",
    "load_scene_config",
    "poses_arrays",
    "scene_toml",
    "stream_poses",
    "write_poses",
    "write_poses_streamed",
]
