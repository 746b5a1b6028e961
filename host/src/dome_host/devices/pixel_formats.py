"""Pixel layouts the camera backends accept, and raw payload to uint16 counts.

Declared once for both naming schemes: GenICam PFNC names (Aravis) and V4L2
fourcc codes (linuxpy).  Only unpacked layouts are accepted (each sample in 1
or 2 little-endian bytes): packed 10/12-bit formats would need an unpacking
step per frame that no backend here needs, and a camera that only offers them
is refused at open with the list of what it does offer.

Raw Bayer stays a single-channel (H, W) mosaic; the pattern travels in
``Frame.meta["bayer_pattern"]`` and demosaicing belongs to processing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PixelLayout:
    name: str
    bytes_per_sample: int      # 1 or 2 (little-endian container)
    channels: int              # 1 for mono and raw Bayer, 3 for RGB
    bit_depth: int             # significant bits per sample
    bayer_pattern: str = ""    # "RG", "GR", "GB", "BG" for a raw mosaic
    bgr: bool = False          # channels arrive as B, G, R

    def payload_bytes(self, width: int, height: int) -> int:
        return width * height * self.channels * self.bytes_per_sample

    def shape(self, width: int, height: int) -> tuple[int, ...]:
        return (height, width) if self.channels == 1 else (height, width, self.channels)


def _genicam() -> dict[str, PixelLayout]:
    table = {
        "Mono8": PixelLayout("Mono8", 1, 1, 8),
        "Mono10": PixelLayout("Mono10", 2, 1, 10),
        "Mono12": PixelLayout("Mono12", 2, 1, 12),
        "Mono14": PixelLayout("Mono14", 2, 1, 14),
        "Mono16": PixelLayout("Mono16", 2, 1, 16),
        "RGB8": PixelLayout("RGB8", 1, 3, 8),
        "BGR8": PixelLayout("BGR8", 1, 3, 8, bgr=True),
    }
    for pattern in ("RG", "GR", "GB", "BG"):
        for bits in (8, 10, 12, 16):
            name = f"Bayer{pattern}{bits}"
            table[name] = PixelLayout(name, 1 if bits == 8 else 2, 1, bits, bayer_pattern=pattern)
    return table


def _v4l2() -> dict[str, PixelLayout]:
    table = {
        "GREY": PixelLayout("GREY", 1, 1, 8),
        "Y10 ": PixelLayout("Y10 ", 2, 1, 10),
        "Y12 ": PixelLayout("Y12 ", 2, 1, 12),
        "Y16 ": PixelLayout("Y16 ", 2, 1, 16),
        "RGB3": PixelLayout("RGB3", 1, 3, 8),
        "BGR3": PixelLayout("BGR3", 1, 3, 8, bgr=True),
    }
    # V4L2 Bayer fourccs: 8-bit BA81/GBRG/GRBG/RGGB, unpacked 10/12/16-bit variants.
    codes = {"BG": ("BA81", "BG10", "BG12", "BYR2"), "GB": ("GBRG", "GB10", "GB12", "GB16"),
             "GR": ("GRBG", "BA10", "BA12", "GR16"), "RG": ("RGGB", "RG10", "RG12", "RG16")}
    for pattern, (c8, c10, c12, c16) in codes.items():
        for code, bits in ((c8, 8), (c10, 10), (c12, 12), (c16, 16)):
            table[code] = PixelLayout(code, 1 if bits == 8 else 2, 1, bits, bayer_pattern=pattern)
    return table


GENICAM_LAYOUTS: dict[str, PixelLayout] = _genicam()
V4L2_LAYOUTS: dict[str, PixelLayout] = _v4l2()


def to_counts(payload, layout: PixelLayout, width: int, height: int) -> tuple[np.ndarray, bool]:
    """Raw payload bytes to uint16 counts of shape (H, W) or (H, W, 3).

    Returns
    -------
    data : ndarray of uint16
        The image; zeros where the payload fell short.
    complete : bool
        False when the payload was not exactly the expected size (the caller
        marks the frame CORRUPT); the image is then zero-padded or cut.
    """
    expected = layout.payload_bytes(width, height)
    raw = np.frombuffer(payload, dtype=np.uint8) if not isinstance(payload, np.ndarray) \
        else payload.reshape(-1).view(np.uint8)
    complete = raw.size == expected
    if not complete:
        fixed = np.zeros(expected, dtype=np.uint8)
        n = min(expected, raw.size)
        fixed[:n] = raw[:n]
        raw = fixed
    samples = raw if layout.bytes_per_sample == 1 else raw.view("<u2")
    data = samples.astype(np.uint16).reshape(layout.shape(width, height))
    if layout.bgr:
        data = np.ascontiguousarray(data[..., ::-1])
    return data, complete


def saturation_counts(layout: PixelLayout) -> int:
    return (1 << layout.bit_depth) - 1
