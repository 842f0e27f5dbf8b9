"""What ``leafwind mesh`` does, as a function the CLI calls (and tests can call)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from leafwind._io import write_bytes_atomic
from leafwind._validate import check_real
from leafwind.errors import GeometryError
from leafwind.geometry.export import glb_bytes, leaf_parts, obj_files
from leafwind.geometry.leaf import LeafSpec, default_leaf
from leafwind.geometry.outline import load_outline
from leafwind.geometry.uv import TextureFrame

__all__ = ["run_mesh"]


def _read_texture(path: Path) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            return np.asarray(im.convert("RGBA"), dtype=np.uint8).copy()
    except FileNotFoundError:
        raise GeometryError(f"texture file not found: {str(path)!r}") from None
    except (UnidentifiedImageError, OSError) as exc:
        raise GeometryError(f"cannot read texture {str(path)!r}: {exc}") from None


def run_mesh(
    *,
    output: Path,
    outline: Path | None = None,
    image: Path | None = None,
    texture: Path | None = None,
    petiole_end: str | None = None,
    length: float | None = None,
    fold_deg: float = 0.0,
    curl_deg: float = 0.0,
    detail: int = 0,
    max_triangles: int | None = None,
    texture_size: int = 512,
    seed: int = 0,
    preview: Path | None = None,
) -> list[str]:
    """Build a leaf and write it; returns lines to report. Writes nothing on error."""
    suffix = output.suffix.lower()
    if suffix not in (".obj", ".glb"):
        raise GeometryError(f"--output must end in .obj or .glb, got {str(output)!r}")
    if preview is not None and preview.suffix.lower() != ".png":
        raise GeometryError(f"--preview must end in .png, got {str(preview)!r}")
    if outline is not None and image is not None:
        raise GeometryError("give --outline or --image, not both")
    check_real("--fold", fold_deg, lo=-90.0, hi=90.0, error=GeometryError)
    check_real("--curl", curl_deg, lo=-360.0, hi=360.0, error=GeometryError)
    spec = default_leaf()
    frame = None
    tex = None
    if outline is not None:
        spec = spec.with_outline(load_outline(outline))
    elif image is not None:
        from leafwind.geometry.image import outline_from_image

        found = outline_from_image(image, petiole_end=petiole_end, length=length)
        spec = LeafSpec(found.outline, found.petiole_length or spec.petiole_length,
                        spec.petiole_base_radius, spec.petiole_top_radius, name=image.stem)
        frame, tex = found.frame, found.texture
    if texture is not None:
        tex = _read_texture(texture)
        frame = TextureFrame.around(spec.outline)
    parts = leaf_parts(
        spec, detail=detail, max_triangles=max_triangles, fold=math.radians(fold_deg),
        curl=math.radians(curl_deg), texture=tex, frame=frame, texture_size=texture_size,
        rng=seed,
    )
    files = glb_bytes(parts) if suffix == ".glb" else obj_files(parts, output.stem)
    preview_bytes = None
    if preview is not None:
        from leafwind.geometry.preview import preview_png

        preview_bytes = preview_png(spec.outline, parts[0].texture, detail=detail,
                                    fold=math.radians(fold_deg), frame=frame)
    # Everything is built: now write, main file last.
    written = []
    if isinstance(files, bytes):
        written.append(write_bytes_atomic(output, files))
    else:
        for name in sorted(files, key=lambda n: n == output.name):
            written.append(write_bytes_atomic(output.with_name(name), files[name]))
    if preview_bytes is not None:
        written.append(write_bytes_atomic(preview, preview_bytes))
    lam = parts[0].mesh
    return [
        f"{spec.name}: lamina {spec.lamina_length * 100:.1f} x {spec.lamina_width * 100:.1f} cm,"
        f" {len(spec.outline)} key points, {lam.triangle_count} triangles per side;"
        f" petiole {spec.petiole_length * 100:.1f} cm",
        *(f"wrote {p}" for p in written),
    ]
