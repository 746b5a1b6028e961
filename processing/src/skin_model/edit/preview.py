"""Before and after pictures of an edit: the albedo maps as sRGB PNG files.

The maps are shown on one shared exposure (the 99.5th percentile of both), so
that a lighter or darker result looks lighter or darker.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

__all__ = ["srgb8", "write_previews"]


def srgb8(linear: np.ndarray, white: float) -> np.ndarray:
    """Linear RGB (H, W, 3) -> 8-bit sRGB (IEC 61966-2-1), NaN as black."""
    x = np.clip(np.nan_to_num(np.asarray(linear, np.float64) / white), 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)
    return np.round(s * 255).astype(np.uint8)


def write_previews(folder, before: np.ndarray, after: np.ndarray) -> tuple[Path, Path]:
    """``preview_before.png`` and ``preview_after.png`` in ``folder``."""
    both = np.concatenate([before[np.isfinite(before)], after[np.isfinite(after)]])
    white = float(np.percentile(both, 99.5)) if both.size else 1.0
    paths = []
    for name, img in (("preview_before.png", before), ("preview_after.png", after)):
        path = Path(folder) / name
        if not cv2.imwrite(str(path), srgb8(img, white)[..., ::-1]):
            raise OSError(f"cannot write {path}")
        paths.append(path)
    return tuple(paths)
