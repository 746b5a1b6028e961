"""The optional region map of a face model: ``regions.exr``, one integer label per texel.

Weyrich 2006 marks 10 face regions by hand (Fig. 15); a face model package
may carry them as ``regions.exr`` with one channel ``label`` (float32 holding
small integers, -1 where a texel belongs to no region).  Editing by region
and the per-region statistics read it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenEXR

__all__ = ["REGION_MAP_FILE", "read_region_map", "write_region_map"]

REGION_MAP_FILE = "regions.exr"


def write_region_map(folder, labels: np.ndarray) -> Path:
    """Write ``labels`` (shape (H, W), integers in [-1, 2^24)) into ``folder``; never overwrites."""
    path = Path(folder) / REGION_MAP_FILE
    labels = np.asarray(labels)
    if labels.ndim != 2 or not np.issubdtype(labels.dtype, np.integer):
        raise ValueError(f"a region map is (H, W) integers, got {labels.dtype} {labels.shape}")
    if labels.min() < -1 or labels.max() >= 2 ** 24:
        raise ValueError("region labels must lie in [-1, 2^24) to survive float32")
    if path.exists():
        raise FileExistsError(f"{path} exists: a region map is never overwritten")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
              "facedome_map": "regions"}
    OpenEXR.File(header, {"label": labels.astype(np.float32)}).write(str(path))
    return path


def read_region_map(folder, shape: tuple[int, int] | None = None) -> np.ndarray:
    """The labels of ``folder/regions.exr`` as int32 (H, W).

    Raises
    ------
    FileNotFoundError
        The face model has no region map.
    ValueError
        The file is not a region map, or its shape is not ``shape``.
    """
    path = Path(folder) / REGION_MAP_FILE
    if not path.exists():
        raise FileNotFoundError(f"{path} does not exist: this face model has no region map")
    with OpenEXR.File(str(path), separate_channels=True) as f:
        channels = {k: np.array(v.pixels) for k, v in f.channels().items()}
    if set(channels) != {"label"}:
        raise ValueError(f"{path}: channels {sorted(channels)}, expected ['label']")
    labels = channels["label"]
    if not np.all(labels == np.round(labels)):
        raise ValueError(f"{path}: labels are not integers")
    if shape is not None and labels.shape != tuple(shape):
        raise ValueError(f"{path}: a region map of {labels.shape} for maps of {tuple(shape)}")
    return labels.astype(np.int32)
