"""A minimal PNG writer (8-bit RGB), so reports need no imaging library."""

from __future__ import annotations

import base64
import struct
import zlib

import numpy as np


def png_bytes(rgb: np.ndarray) -> bytes:
    """Encode an (H, W, 3) uint8 array as PNG."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    h, w = rgb.shape[:2]
    raw = b"".join(b"\x00" + rgb[y].tobytes() for y in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def data_uri(rgb: np.ndarray) -> str:
    return "data:image/png;base64," + base64.b64encode(png_bytes(rgb)).decode()


def tonemap(image: np.ndarray, percentile: float = 99.5) -> np.ndarray:
    """Linear HDR (H, W, 3) to sRGB-ish uint8; NaN (no usable exposure) shown magenta."""
    bad = ~np.all(np.isfinite(image), axis=-1)
    x = np.nan_to_num(image, nan=0.0)
    scale = np.percentile(x[~bad], percentile) if (~bad).any() else 1.0
    y = np.clip(x / max(scale, 1e-12), 0.0, 1.0) ** (1 / 2.2)
    out = (255 * y).astype(np.uint8)
    out[bad] = (255, 0, 255)
    return out
