"""The simulated dome's design: where its LEDs and cameras are, and how they behave.

Coordinates are millimetres with the head at the origin, the face looking
along +z and y up.  The rig's geometry doubles as the dome's factory
description (``cameras.json``) that processing reads; its radiometry (LED
intensities, camera gains) is the ground truth that calibration must find.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field

import numpy as np

from skin_model.geometry.lens import distort, undistort


@dataclass
class LedSpec:
    channel: int
    position_mm: tuple[float, float, float]
    intensity: tuple[float, float, float]       # radiant intensity per colour channel (W/sr, relative)


@dataclass
class CameraSpec:
    name: str
    trigger_line: int
    position_mm: tuple[float, float, float]
    look_at_mm: tuple[float, float, float]
    focal_px: float
    width: int
    height: int
    gain: float                  # counts per (radiance unit x second), the truth
    black_level: int = 64
    read_noise_counts: float = 1.5
    electrons_per_count: float = 4.0   # sets shot noise: var(counts) = signal / electrons_per_count
    bit_depth: int = 12
    device_tick_offset: int = 0  # the camera's clock against the controller's
    # the lens's Brown-Conrady terms (k1, k2, p1, p2, k3), OpenCV's order (dome_sim.lens); zero: a pinhole
    dist: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)

    @property
    def saturation(self) -> int:
        return (1 << self.bit_depth) - 1

    def rotation(self) -> np.ndarray:
        """World-to-camera rotation: rows are the camera's x (right), y (down), z (forward)."""
        c = np.asarray(self.position_mm, float)
        forward = np.asarray(self.look_at_mm, float) - c
        forward /= np.linalg.norm(forward)
        up = np.array([0.0, 1.0, 0.0])
        right = np.cross(forward, up)
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        return np.stack([right, down, forward])

    def intrinsics(self) -> np.ndarray:
        return np.array([[self.focal_px, 0.0, (self.width - 1) / 2],
                         [0.0, self.focal_px, (self.height - 1) / 2],
                         [0.0, 0.0, 1.0]])

    def ideal_pixels(self, uv: np.ndarray) -> np.ndarray:
        """Where the pinhole without the lens would image what pixel positions ``uv`` (..., 2) see."""
        K = self.intrinsics()
        xy = undistort((uv - K[:2, 2]) / self.focal_px, self.dist)
        return xy * self.focal_px + K[:2, 2]

    def lens_pixels(self, uv_ideal: np.ndarray) -> np.ndarray:
        """Pixel positions (..., 2) through the lens of the pinhole's positions ``uv_ideal`` (..., 2)."""
        K = self.intrinsics()
        return distort((uv_ideal - K[:2, 2]) / self.focal_px, self.dist) * self.focal_px + K[:2, 2]

    def geometry_json(self) -> dict:
        """The camera's geometric calibration, in the format processing reads."""
        R = self.rotation()
        t = -R @ np.asarray(self.position_mm, float)
        return {"name": self.name, "width": self.width, "height": self.height,
                "K": self.intrinsics().tolist(), "R": R.tolist(), "t_mm": t.tolist(), "dist": list(self.dist),
                "black_level": self.black_level, "saturation": self.saturation,
                "trigger_line": self.trigger_line}


@dataclass
class Rig:
    leds: list[LedSpec]
    cameras: list[CameraSpec]
    frame_rate_hz: float = 12.0
    seed: int = 0
    meta: dict = field(default_factory=dict)

    def led(self, channel: int) -> LedSpec:
        for led in self.leds:
            if led.channel == channel:
                return led
        raise KeyError(channel)

    def cameras_json(self) -> dict:
        return {"source": "dome design (simulated rig)", "cameras": [c.geometry_json() for c in self.cameras]}

    def truth_json(self) -> dict:
        return {"leds": [asdict(l) for l in self.leds], "cameras": [asdict(c) for c in self.cameras]}

    def dump(self, path) -> None:
        with open(path, "w") as fh:
            json.dump(self.truth_json(), fh, indent=2)


def _fibonacci_cap(n: int, max_polar_deg: float, radius_mm: float) -> np.ndarray:
    """``n`` nearly evenly spread points on a spherical cap around +z (the face's side)."""
    golden = math.pi * (3.0 - math.sqrt(5.0))
    cos_max = math.cos(math.radians(max_polar_deg))
    i = np.arange(n) + 0.5
    cos_t = 1.0 - i / n * (1.0 - cos_max)
    sin_t = np.sqrt(1.0 - cos_t**2)
    phi = i * golden
    return radius_mm * np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], axis=-1)


def demo_rig(n_leds: int = 24, n_cameras: int = 3, size_px: int = 160, seed: int = 7) -> Rig:
    """A small dome: ``n_leds`` LEDs and ``n_cameras`` cameras in front of the head."""
    rng = np.random.default_rng(seed)
    leds = []
    for ch, p in enumerate(_fibonacci_cap(n_leds, 75.0, 900.0)):
        tint = np.array([1.0, 0.97, 0.92]) * rng.uniform(0.85, 1.15)   # each LED its own radiance
        leds.append(LedSpec(ch, tuple(float(x) for x in p), tuple(float(x) for x in 1.0e6 * tint)))
    cams = []
    for i in range(n_cameras):
        az = math.radians(-30.0 + 60.0 * i / max(1, n_cameras - 1))
        pos = (1000.0 * math.sin(az), 80.0 * (i % 2), 1000.0 * math.cos(az))
        cams.append(CameraSpec(name=f"cam{i:02d}", trigger_line=i, position_mm=pos,
                               look_at_mm=(0.0, 0.0, 0.0), focal_px=size_px * 7.0,
                               width=size_px, height=size_px,
                               gain=6.5e5 * rng.uniform(0.9, 1.1),   # long exposure saturates highlights, not the whole face
                               device_tick_offset=int(rng.integers(1000, 9000))))
    return Rig(leds=leds, cameras=cams, seed=seed)
