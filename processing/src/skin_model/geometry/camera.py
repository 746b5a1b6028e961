"""The pinhole camera model that calibration writes and processing reads.

``x_cam = R x_world + t``; pixel ``(u, v) = K x_cam / z`` with ``u`` along
image columns and ``v`` along rows (scikit-image's row/column convention is
``(row, col) = (v, u)``).  Lens distortion is applied by calibration before
the frames reach processing (the simulated cameras have none).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PinholeCamera:
    name: str
    K: np.ndarray          # (3, 3) intrinsics in pixels
    R: np.ndarray          # (3, 3) world-to-camera rotation
    t_mm: np.ndarray       # (3,) world-to-camera translation
    width: int
    height: int

    @classmethod
    def from_json(cls, doc: dict) -> "PinholeCamera":
        return cls(name=doc["name"], K=np.asarray(doc["K"], float), R=np.asarray(doc["R"], float),
                   t_mm=np.asarray(doc["t_mm"], float), width=int(doc["width"]),
                   height=int(doc["height"]))

    @property
    def center_mm(self) -> np.ndarray:
        """The camera's centre of projection in world coordinates."""
        return -self.R.T @ self.t_mm

    def project(self, points_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (N, 2) as (u, v), and depth (N,) along the optical axis."""
        cam = points_mm @ self.R.T + self.t_mm
        z = cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = (cam[:, :2] / z[:, None]) * np.diag(self.K)[:2] + self.K[:2, 2]
        return uv, z

    def pixel_rays(self) -> np.ndarray:
        """World-space unit ray directions (H, W, 3) through every pixel centre."""
        u, v = np.meshgrid(np.arange(self.width), np.arange(self.height))
        d = np.stack([(u - self.K[0, 2]) / self.K[0, 0], (v - self.K[1, 2]) / self.K[1, 1],
                      np.ones(u.shape)], axis=-1) @ self.R
        return d / np.linalg.norm(d, axis=-1, keepdims=True)


def bilinear_sample(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Sample ``image`` (H, W[, C]) at sub-pixel ``uv`` (N, 2); NaN outside or next to NaN."""
    h, w = image.shape[:2]
    u, v = uv[:, 0], uv[:, 1]
    inside = (u >= 0) & (v >= 0) & (u <= w - 1) & (v <= h - 1)
    u0 = np.clip(np.floor(np.where(inside, u, 0)).astype(int), 0, max(w - 2, 0))
    v0 = np.clip(np.floor(np.where(inside, v, 0)).astype(int), 0, max(h - 2, 0))
    fu, fv = (np.where(inside, u, 0) - u0), (np.where(inside, v, 0) - v0)
    if image.ndim == 3:
        fu, fv = fu[:, None], fv[:, None]
    out = (image[v0, u0] * (1 - fu) * (1 - fv) + image[v0, u0 + 1] * fu * (1 - fv)
           + image[v0 + 1, u0] * (1 - fu) * fv + image[v0 + 1, u0 + 1] * fu * fv)
    out = out.astype(np.float64)
    out[~inside] = np.nan
    return out
