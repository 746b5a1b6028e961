"""Calibration targets, as the daily routine knows them (pose and reflectance)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PlanarTarget:
    """A flat diffuse reflectance standard (Fluorilon) at a known pose."""

    center_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    radius_mm: float = 150.0
    reflectance: float = 0.99          # the certificate's hemispherical reflectance

    def intersect(self, origin: np.ndarray, dirs: np.ndarray):
        """Points (H, W, 3) where rays hit the plane, and a mask of hits inside the target."""
        n = np.asarray(self.normal, float)
        c = np.asarray(self.center_mm, float)
        denom = dirs @ n
        ok = np.abs(denom) > 1e-9
        t = np.where(ok, ((c - origin) @ n) / np.where(ok, denom, 1.0), -1.0)
        p = origin + t[..., None] * dirs
        inside = ok & (t > 0) & (np.linalg.norm(p - c, axis=-1) < self.radius_mm)
        return p, inside
