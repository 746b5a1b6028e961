"""A render on disk: the linear EXR and a tone-mapped PNG beside it.

``<name>.exr`` holds channels ``R``, ``G``, ``B`` (float32, linear, the
camera's HDR units, 0 off the face) and a channel ``A`` (1 where the face
covers the pixel); the header says what was rendered.  ``<name>.png`` is the
same image exposed so that the 99.5th percentile of the face's brightest
channel is white, sRGB-encoded (IEC 61966-2-1), 8 bit.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from skin_model.edit.preview import srgb8
from skin_model.maps.exr import write_exr

__all__ = ["write_render", "tone_map_white"]


def tone_map_white(image: np.ndarray, covered: np.ndarray) -> float:
    """The exposure's white: 99.5th percentile of the per-pixel maximum over the face."""
    v = np.max(image[covered], axis=-1) if covered.any() else np.zeros(1)
    v = v[np.isfinite(v)]
    white = float(np.percentile(v, 99.5)) if v.size else 0.0
    return white if white > 0 else 1.0


def write_render(path, image: np.ndarray, covered: np.ndarray, attributes: dict | None = None) -> tuple[Path, Path]:
    """Write ``image`` (H, W, 3), linear, with ``covered`` (H, W) as ``path`` (``.exr``) and its ``.png``."""
    path = Path(path)
    if path.suffix.lower() != ".exr":
        raise ValueError(f"a render is written as .exr (and a .png beside it), got {path.name}")
    img = np.asarray(image, np.float32)
    write_exr(path, {"R": img[..., 0], "G": img[..., 1], "B": img[..., 2],
                     "A": np.asarray(covered, np.float32)},
              {"facedome_render": "radiance, camera HDR units", **(attributes or {})})
    png = path.with_suffix(".png")
    if not cv2.imwrite(str(png), srgb8(img, tone_map_white(img, np.asarray(covered, bool)))[..., ::-1]):
        raise OSError(f"cannot write {png}")
    return path, png
