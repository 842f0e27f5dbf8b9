"""Leaf geometry: outlines, the lamina and petiole meshes, textures (pure numpy + earcut).

Outlines are ``(K, 2)`` float64 arrays in metres in the lamina plane of the leaf's local
frame (``docs/conventions.md``); meshes are :class:`Mesh` (float32/uint32 arrays, glTF
conventions). Image extraction (:mod:`leafwind.geometry.image`, needs scikit-image), file
export (:mod:`leafwind.geometry.export`) and previews (:mod:`leafwind.geometry.preview`,
matplotlib) are separate modules, imported on use.
"""

from leafwind.geometry.lamina import (
    bend_points,
    lamina_mesh,
    lamina_triangulation,
    triangulate_outline,
)
from leafwind.geometry.leaf import LeafSpec, default_leaf, default_outline, leaf_meshes
from leafwind.geometry.mesh import Mesh, concatenate, vertex_normals
from leafwind.geometry.outline import (
    load_outline,
    normalize_outline,
    outline_dimensions,
    polygon_area,
    resample_outline,
    simplify_outline,
)
from leafwind.geometry.petiole import bent_petiole_mesh, petiole_curve, petiole_mesh
from leafwind.geometry.uv import TextureFrame

__all__ = [
    "LeafSpec",
    "Mesh",
    "TextureFrame",
    "bend_points",
    "bent_petiole_mesh",
    "concatenate",
    "default_leaf",
    "default_outline",
    "lamina_mesh",
    "lamina_triangulation",
    "leaf_meshes",
    "load_outline",
    "normalize_outline",
    "outline_dimensions",
    "petiole_curve",
    "petiole_mesh",
    "polygon_area",
    "resample_outline",
    "simplify_outline",
    "triangulate_outline",
    "vertex_normals",
]
