"""The paper's leaf motion model, branches that sway, layouts and wind.

``leaf local(t) = T(SX, SY, 0) · R_Y(θY) · R_X(θX) · R_Z(θR)`` with eqs. (9)-(13)
(:mod:`.leaf`); ``world(t) = branch(t) · attachment · local(t)`` (:mod:`.hierarchy`);
layouts at rest (:mod:`.layouts`); wind presets and the mapping onto the channels
(:mod:`.wind`). Conventions: ``docs/conventions.md``.
"""

from leafwind.motion.flutter import FlutterParams, FlutterSet, bend_lamina, mat_flutter
from leafwind.motion.hierarchy import BranchSet, Poses, Rig
from leafwind.motion.layouts import (
    LAYOUTS,
    TREE_PRESETS,
    Layout,
    canopy,
    grove,
    mat_frame,
    single_leaf,
    tree,
    twig,
)
from leafwind.motion.leaf import (
    AXES,
    ChannelDrive,
    ChannelSpec,
    LeafMotion,
    LeafMotionParams,
    LeafSet,
    leaf_local_transforms,
    mat_leaf_local,
)
from leafwind.motion.packed import PackedRig, pack_rig
from leafwind.motion.petiole import PETIOLE_MODES, mat_petiole_straight, petiole_end
from leafwind.motion.poser import BranchPoser
from leafwind.motion.transforms import (
    mat_apply,
    mat_compose,
    mat_from_axis_angle,
    mat_from_quat,
    mat_identity,
    mat_inverse_rigid,
    mat_rotation_x,
    mat_rotation_y,
    mat_rotation_z,
    mat_translation,
    quat_from_mat,
)
from leafwind.motion.wind import PRESETS, Wind, build_rig

__all__ = [
    "AXES",
    "LAYOUTS",
    "PETIOLE_MODES",
    "PRESETS",
    "TREE_PRESETS",
    "BranchPoser",
    "BranchSet",
    "ChannelDrive",
    "ChannelSpec",
    "FlutterParams",
    "FlutterSet",
    "Layout",
    "LeafMotion",
    "LeafMotionParams",
    "LeafSet",
    "PackedRig",
    "Poses",
    "Rig",
    "Wind",
    "bend_lamina",
    "build_rig",
    "canopy",
    "grove",
    "leaf_local_transforms",
    "mat_apply",
    "mat_compose",
    "mat_flutter",
    "mat_frame",
    "mat_from_axis_angle",
    "mat_from_quat",
    "mat_identity",
    "mat_inverse_rigid",
    "mat_leaf_local",
    "mat_petiole_straight",
    "mat_rotation_x",
    "mat_rotation_y",
    "mat_rotation_z",
    "mat_translation",
    "pack_rig",
    "petiole_end",
    "quat_from_mat",
    "single_leaf",
    "tree",
    "twig",
]
