"""The camera model that calibration writes and processing reads: a pinhole behind a lens.

``x_cam = R x_world + t``; normalised ``(x, y) = x_cam[:2] / z``, moved by the
lens's Brown-Conrady distortion ``dist`` (:mod:`skin_model.geometry.lens`,
OpenCV's convention and order), then pixel ``(u, v) = K (x_d, y_d, 1)`` with
``u`` along image columns and ``v`` along rows (scikit-image's row/column
convention is ``(row, col) = (v, u)``).  Every mapping of the mesh to pixels
goes through :meth:`PinholeCamera.project` (or :meth:`PinholeCamera.pixel_rays`
the other way); a camera without distortion has ``dist`` all zero, the same code.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skin_model.geometry.lens import NO_DISTORTION, as_dist, corner_displacement_px, distort, undistort


@dataclass(frozen=True)
class PinholeCamera:
    name: str
    K: np.ndarray          # (3, 3) intrinsics in pixels
    R: np.ndarray          # (3, 3) world-to-camera rotation
    t_mm: np.ndarray       # (3,) world-to-camera translation
    width: int
    height: int
    dist: np.ndarray = field(default_factory=lambda: NO_DISTORTION.copy())   # (5,) k1, k2, p1, p2, k3

    def __post_init__(self):
        object.__setattr__(self, "dist", as_dist(self.dist))

    @classmethod
    def from_json(cls, doc: dict) -> "PinholeCamera":
        """From a cameras.json entry; a missing ``dist`` is a lens without distortion."""
        return cls(name=doc["name"], K=np.asarray(doc["K"], float), R=np.asarray(doc["R"], float),
                   t_mm=np.asarray(doc["t_mm"], float), width=int(doc["width"]),
                   height=int(doc["height"]), dist=as_dist(doc.get("dist")))

    @property
    def center_mm(self) -> np.ndarray:
        """The camera's centre of projection in world coordinates."""
        return -self.R.T @ self.t_mm

    def project(self, points_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (N, 2) as (u, v) through the lens, and depth (N,) along the optical axis."""
        cam = points_mm @ self.R.T + self.t_mm
        z = cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            xy = distort(cam[:, :2] / z[:, None], self.dist)
        return xy @ self.K[:2, :2].T + self.K[:2, 2], z

    def pixel_rays(self) -> np.ndarray:
        """World-space unit ray directions (H, W, 3) through every pixel centre (the lens undone)."""
        u, v = np.meshgrid(np.arange(self.width, dtype=float), np.arange(self.height, dtype=float))
        Kinv = np.linalg.inv(self.K)
        xy = undistort(np.stack([u, v], -1) @ Kinv[:2, :2].T + Kinv[:2, 2], self.dist)
        d = np.concatenate([xy, np.ones(u.shape + (1,))], axis=-1) @ self.R
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def corner_displacement_px(self) -> np.ndarray:
        """Displacement (4, 2) in pixels by the lens at the four frame corners (zero without distortion)."""
        return corner_displacement_px(self.K, self.dist, self.width, self.height)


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
