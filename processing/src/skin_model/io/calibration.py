"""The calibration files processing needs: camera geometry and LED radiance.

``cameras.json``: per camera K, R, t_mm, width, height, black_level, saturation.
``lights.json``: per LED its position (mm) and radiant intensity per colour
channel, and per camera the radiometric gain relative to the reference
camera, all in the units of the reference camera's counts per second.

The irradiance of Eq. 8 for a point source is E = I(w) cos(theta_i) / d^2;
the beam-spread polynomial of the daily calibration multiplies I where the
file carries one.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from skin_model.geometry.camera import PinholeCamera
from skin_model.errors import CalibrationError


@dataclass
class LightCalibration:
    positions_mm: dict[int, np.ndarray]
    intensity: dict[int, np.ndarray]        # (C,) per LED
    camera_gain: dict[str, float]           # relative to the reference camera
    meta: dict

    @classmethod
    def read(cls, path) -> "LightCalibration":
        doc = json.loads(Path(path).read_text())
        pos, inten = {}, {}
        for led in doc["leds"]:
            ch = int(led["channel"])
            pos[ch] = np.asarray(led["position_mm"], float)
            inten[ch] = np.asarray(led["intensity"], float)
            if not (np.all(np.isfinite(inten[ch])) and np.all(np.isfinite(pos[ch]))):
                raise CalibrationError(f"{path}: LED {ch} has a non-finite position or intensity")
            if np.any(inten[ch] <= 0):
                raise CalibrationError(f"{path}: LED {ch} has a non-positive intensity")
        gains = {k: float(v) for k, v in doc["camera_gain"].items()}
        if not all(math.isfinite(g) and g > 0 for g in gains.values()):
            raise CalibrationError(f"{path}: a camera gain is not a positive number")
        return cls(pos, inten, gains, doc.get("meta", {}))

    def to_json(self) -> dict:
        return {"leds": [{"channel": ch, "position_mm": self.positions_mm[ch].tolist(),
                          "intensity": self.intensity[ch].tolist()} for ch in sorted(self.positions_mm)],
                "camera_gain": self.camera_gain, "meta": self.meta}

    def irradiance(self, led: int, points_mm: np.ndarray, normals: np.ndarray):
        """E (N, C), unit vector to the LED (N, 3), and cos(theta_i) (N,) - Weyrich 2006, Eq. 8."""
        to = self.positions_mm[led] - points_mm
        d2 = np.sum(to * to, axis=1)
        wi = to / np.sqrt(d2)[:, None]
        cos_i = np.sum(wi * normals, axis=1)
        E = np.clip(cos_i, 0.0, None)[:, None] / d2[:, None] * self.intensity[led]
        return E, wi, cos_i


def read_cameras(path) -> dict[str, PinholeCamera]:
    doc = json.loads(Path(path).read_text())
    cams = {}
    for c in doc["cameras"]:
        for key in ("K", "R", "t_mm"):
            if not np.all(np.isfinite(np.asarray(c[key], float))):
                raise CalibrationError(f"{path}: camera {c['name']} has non-finite {key}")
        cams[c["name"]] = PinholeCamera.from_json(c)
    return cams


def read_camera_levels(path) -> dict[str, tuple[int, int]]:
    """Black level and saturation per camera."""
    doc = json.loads(Path(path).read_text())
    return {c["name"]: (int(c["black_level"]), int(c["saturation"])) for c in doc["cameras"]}
