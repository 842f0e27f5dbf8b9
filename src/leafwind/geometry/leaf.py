"""A whole leaf: its outline and petiole sizes (:class:`LeafSpec`) and its meshes.

The default is *Cornus walteri* (docs/method.md §1), shipped as
``leafwind/data/cornus_walteri.json``: 64 key points of a broad-ovate lamina with an
acuminate tip and entire margin, 9.5 cm long and 5.8 cm wide, on a 3.5 cm petiole, within
the paper's ranges (lamina 6-13 cm x 3-9 cm, petiole 2-6.5 cm).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources

import numpy as np
from numpy.typing import ArrayLike, NDArray

from leafwind._validate import check_real
from leafwind.errors import GeometryError
from leafwind.geometry.lamina import lamina_mesh
from leafwind.geometry.mesh import Mesh
from leafwind.geometry.outline import UNITS, normalize_outline
from leafwind.geometry.petiole import petiole_mesh
from leafwind.geometry.uv import TextureFrame

__all__ = ["LeafSpec", "default_leaf", "default_outline", "leaf_meshes"]


@dataclass(frozen=True, eq=False)
class LeafSpec:
    """A leaf's shape: lamina outline and petiole.

    Parameters
    ----------
    outline : ndarray of shape (K, 2)
        Lamina outline in metres (normalised on construction).
    petiole_length : float
        Metres, > 0.
    petiole_base_radius, petiole_top_radius : float
        Radius at the twig and at the lamina, metres, > 0.
    name : str
    """

    outline: NDArray[np.float64]
    petiole_length: float = 0.035
    petiole_base_radius: float = 0.0011
    petiole_top_radius: float = 0.0008
    name: str = field(default="leaf")

    def __post_init__(self) -> None:
        outline = normalize_outline(self.outline)
        outline.setflags(write=False)
        object.__setattr__(self, "outline", outline)
        for key in ("petiole_length", "petiole_base_radius", "petiole_top_radius"):
            val = check_real(key, getattr(self, key), lo=0.0, lo_open=True, error=GeometryError)
            object.__setattr__(self, key, val)

    @property
    def lamina_length(self) -> float:
        """Extent of the lamina along the midrib, metres."""
        return float(np.ptp(self.outline[:, 1]))

    @property
    def lamina_width(self) -> float:
        """Extent of the lamina across, metres."""
        return float(np.ptp(self.outline[:, 0]))

    @property
    def lamina_frame(self) -> tuple[float, float, float]:
        """The lamina's base along Z (the petiole length), its length and its half width
        (the largest ``|x|`` of the outline), metres: the frame the blade bends in
        (:func:`leafwind.motion.bend_lamina`'s ``base``, ``length``, ``width``)."""
        return (float(self.petiole_length), self.lamina_length,
                float(np.max(np.abs(self.outline[:, 0]))))

    def with_outline(self, outline: ArrayLike) -> LeafSpec:
        """The same petiole with another outline."""
        return LeafSpec(np.asarray(outline), self.petiole_length, self.petiole_base_radius,
                        self.petiole_top_radius, self.name)


@lru_cache(maxsize=1)
def _default_data() -> dict:
    text = resources.files("leafwind").joinpath("data/cornus_walteri.json").read_text("utf-8")
    return json.loads(text)


def default_outline() -> NDArray[np.float64]:
    """The *Cornus walteri* lamina outline, shape (64, 2), metres, counter-clockwise."""
    data = _default_data()
    return normalize_outline(np.asarray(data["points"], dtype=np.float64) * UNITS[data["units"]])


def default_leaf() -> LeafSpec:
    """The default *Cornus walteri* leaf: 9.5 x 5.8 cm lamina on a 3.5 cm petiole."""
    data = _default_data()
    unit = UNITS[data["units"]]
    pet = data["petiole"]
    return LeafSpec(
        default_outline(), pet["length"] * unit, pet["base_radius"] * unit,
        pet["top_radius"] * unit, name="Cornus walteri",
    )


def leaf_meshes(
    spec: LeafSpec,
    *,
    detail: int = 0,
    max_triangles: int | None = None,
    fold: float = 0.0,
    curl: float = 0.0,
    sides: str = "both",
    frame: TextureFrame | None = None,
    slices: int = 12,
    stacks: int = 1,
) -> dict[str, Mesh]:
    """The leaf's meshes in its local frame: ``{"lamina": ..., "petiole": ...}``.

    The petiole is :func:`~leafwind.geometry.petiole.petiole_mesh` from the origin to
    ``(0, 0, petiole_length)``, where the lamina (:func:`~leafwind.geometry.lamina.lamina_mesh`)
    is attached.
    """
    if not isinstance(spec, LeafSpec):
        raise GeometryError(param="spec", value=type(spec).__name__, allowed="a LeafSpec")
    lamina = lamina_mesh(
        spec.outline, petiole_length=spec.petiole_length, detail=detail,
        max_triangles=max_triangles, fold=fold, curl=curl, sides=sides, frame=frame,
    )
    petiole = petiole_mesh(spec.petiole_base_radius, spec.petiole_top_radius,
                           spec.petiole_length, slices, stacks)
    return {"lamina": lamina, "petiole": petiole}
