"""Per-camera thumbnails for the live view: a small PNG with saturated pixels in red.

A raw frame (H, W[, C]) of 12-bit counts is shrunk by block-maximum (so one
saturated pixel still shows), mapped to 8 bits above the black level with a
display gamma, and every pixel at the sensor's saturation level is painted
red: the technician sees at a glance which camera clips and where.
"""

from __future__ import annotations

import base64
import struct
import zlib

import numpy as np

MAX_SIDE_PX = 96
SATURATED_RGB = (255, 0, 0)


def png_bytes(rgb: np.ndarray) -> bytes:
    """PNG of an (H, W, 3) uint8 image (filter type 0 on every row)."""
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[row].tobytes() for row in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    header = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw, 6))
            + chunk(b"IEND", b""))


def _block_reduce(img: np.ndarray, factor: int, how) -> np.ndarray:
    h, w = img.shape[0] // factor * factor, img.shape[1] // factor * factor
    img = img[:h, :w]
    shape = (h // factor, factor, w // factor, factor) + img.shape[2:]
    return how(how(img.reshape(shape), axis=3), axis=1)


def thumbnail(frame: np.ndarray, black_level: int, saturation: int) -> dict:
    """``{"png": data URL, "saturated_fraction", "width", "height", "max_count"}`` of one frame."""
    data = np.asarray(frame)
    if data.ndim == 2:
        data = data[..., None]
    factor = max(1, int(np.ceil(max(data.shape[:2]) / MAX_SIDE_PX)))
    saturated = np.any(data >= saturation, axis=-1)
    sat_small = _block_reduce(saturated, factor, np.max) if factor > 1 else saturated
    small = _block_reduce(data, factor, np.mean) if factor > 1 else data.astype(float)
    level = np.clip((small - black_level) / max(saturation - black_level, 1), 0.0, 1.0) ** (1 / 2.2)
    rgb = np.rint(255 * level).astype(np.uint8)
    if rgb.shape[-1] == 1:
        rgb = np.repeat(rgb, 3, axis=-1)
    rgb = rgb[..., :3].copy()
    rgb[sat_small] = SATURATED_RGB
    return {"png": "data:image/png;base64," + base64.b64encode(png_bytes(rgb)).decode(),
            "saturated_fraction": float(saturated.mean()),
            "width": int(rgb.shape[1]), "height": int(rgb.shape[0]),
            "max_count": int(data.max()) if data.size else 0}
