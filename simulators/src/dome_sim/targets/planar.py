"""Flat calibration targets the simulated cameras can see: Fluorilon, ChArUco board, colour chart.

A target is a Lambertian plane at a known pose (``dome_calibration.targets.TargetPose``)
with an albedo that may vary over its face (a texture).  Radiance seen by a
pixel is the albedo over pi times the irradiance, averaged over an s x s grid
of sub-pixel rays (the pixel's area, so edges are anti-aliased as a real lens
and sensor would).  Under the uniform work light the printed ChArUco board
is instead integrated exactly over each pixel's footprint on the board (its
bounding box in board coordinates) with a summed-area table of the print
(:meth:`CharucoScene.box_albedo`): four table look-ups a pixel instead of
s x s samples, and no aliasing of the marker edges:

    L = rho(x) / pi * E(x),  E = I_led(w) cos(theta_i) / d^2   (LED light)
                             E = E_work                        (the work light, uniform)

The LED's radiant intensity ``I_led(w)`` comes from :class:`dome_sim.leds.LedModel`
(a cos^p lobe with a tilted die, not the calibration's polynomial).  Effects
modelled: texture, anti-aliasing, beam spread, inverse square, back faces
(black).  Not modelled: inter-reflection, specular sheen of the print.

References
----------
Weyrich et al. 2006, Section 5 (Fluorilon target, per-LED radiance).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.ndimage import map_coordinates

from dome_calibration.colour import CHART, CHART_REFLECTANCE, ChartSpec
from dome_calibration.geometry import CHARUCO, CharucoSpec
from dome_calibration.targets import TargetPose
from dome_sim.rig import CameraSpec

BOARD_WHITE, BOARD_BLACK = 0.85, 0.04
TEXTURE_PX_PER_MM = 8.0
_SUMMED_AREA: dict = {}


def plane_homography(cam: CameraSpec, where: TargetPose) -> np.ndarray:
    """H (3, 3) with lambda (u, v, 1) = H (x, y, 1) for target-frame points (x, y) of the plane, (u, v)
    the pinhole's pixel positions before the lens (:meth:`CameraSpec.ideal_pixels` maps the frame's to them)."""
    K, R = cam.intrinsics(), cam.rotation()
    C = np.asarray(cam.position_mm, float)
    ex, ey = where.R[:, 0], where.R[:, 1]
    return K @ R @ np.column_stack([ex, ey, np.asarray(where.centre_mm, float) - C])


def _homogeneous(uv: np.ndarray) -> np.ndarray:
    return np.concatenate([uv, np.ones(uv.shape[:-1] + (1,))], -1)


def pixel_corner_coords(cam: CameraSpec, where: TargetPose) -> np.ndarray:
    """Target-frame points (H+1, W+1, 2) of the pixel corners (pixel centres are integers)."""
    Hinv = np.linalg.inv(plane_homography(cam, where))
    u, v = np.meshgrid(np.arange(cam.width + 1, dtype=float) - 0.5, np.arange(cam.height + 1, dtype=float) - 0.5)
    q = _homogeneous(cam.ideal_pixels(np.stack([u, v], -1))) @ Hinv.T
    return q[..., :2] / q[..., 2:3]


def subpixel_target_coords(cam: CameraSpec, where: TargetPose, s: int) -> np.ndarray:
    """Target-frame points (s*s, H, W, 2) seen through an s x s grid over each pixel's area."""
    Hinv = np.linalg.inv(plane_homography(cam, where))
    offs = (np.arange(s) + 0.5) / s - 0.5
    u, v = np.meshgrid(np.arange(cam.width, dtype=float), np.arange(cam.height, dtype=float))
    out = []
    for dv in offs:
        for du in offs:
            q = _homogeneous(cam.ideal_pixels(np.stack([u + du, v + dv], -1))) @ Hinv.T
            out.append(q[..., :2] / q[..., 2:3])
    return np.stack(out)


@dataclass
class FlatScene:
    """A flat target at ``where``; ``half_size_mm`` (x, y) for a rectangle or ``radius_mm`` for a disc."""

    where: TargetPose
    kind: str = "fluorilon"
    reflectance: float = 0.99
    radius_mm: float = 150.0
    half_size_mm: tuple[float, float] | None = None

    def albedo(self, xy: np.ndarray) -> np.ndarray:
        """Albedo (N, 3) at target-frame points ``xy`` (N, 2); NaN off the target."""
        if self.half_size_mm is None:
            inside = np.hypot(xy[:, 0], xy[:, 1]) < self.radius_mm
        else:
            inside = (np.abs(xy[:, 0]) < self.half_size_mm[0]) & (np.abs(xy[:, 1]) < self.half_size_mm[1])
        out = np.full((len(xy), 3), np.nan)
        out[inside] = self._albedo_inside(xy[inside])
        return out

    def _albedo_inside(self, xy: np.ndarray) -> np.ndarray:
        return np.full((len(xy), 3), self.reflectance)


@dataclass
class CharucoScene(FlatScene):
    spec: CharucoSpec = CHARUCO

    def __post_init__(self):
        w, h = self.spec.size_mm
        self.half_size_mm = (w / 2, h / 2)
        self.kind = "charuco"

    @cached_property
    def texture(self) -> np.ndarray:
        """Albedo texture (rows, cols) of the printed board, OpenCV's orientation (row 0 at the top)."""
        w, h = self.spec.size_mm
        size = (int(round(w * TEXTURE_PX_PER_MM)), int(round(h * TEXTURE_PX_PER_MM)))
        img = self.spec.board().generateImage(size, marginSize=0, borderBits=1).astype(float) / 255.0
        return BOARD_BLACK + (BOARD_WHITE - BOARD_BLACK) * img

    @property
    def _summed_area(self) -> np.ndarray:
        """Summed-area table (rows + 3, cols + 3) of the print padded by one texel of nothing (albedo 0);
        one per board design, shared by every placement."""
        key = repr(self.spec)
        if key not in _SUMMED_AREA:
            padded = np.pad(self.texture, 1)
            _SUMMED_AREA[key] = np.pad(np.cumsum(np.cumsum(padded, axis=0), axis=1), ((1, 0), (1, 0)))
        return _SUMMED_AREA[key]

    def box_albedo(self, corners_xy: np.ndarray) -> np.ndarray:
        """Mean albedo (H, W, 3) over each pixel's footprint; ``corners_xy`` (H+1, W+1, 2) are the
        board-frame points of the pixel corners.  Off the board counts as albedo 0 (nothing)."""
        w, h = self.spec.size_mm
        col = (corners_xy[..., 0] + w / 2) * TEXTURE_PX_PER_MM + 1.0        # texel k spans [k, k+1)
        row = (h / 2 - corners_xy[..., 1]) * TEXTURE_PX_PER_MM + 1.0
        quad = lambda a: np.stack([a[:-1, :-1], a[:-1, 1:], a[1:, :-1], a[1:, 1:]])   # noqa: E731
        sat = self._summed_area
        rmax_all, cmax_all = sat.shape[0] - 1, sat.shape[1] - 1
        r0, r1 = np.clip(quad(row).min(0), 0, rmax_all), np.clip(quad(row).max(0), 0, rmax_all)
        c0, c1 = np.clip(quad(col).min(0), 0, cmax_all), np.clip(quad(col).max(0), 0, cmax_all)
        area = (quad(row).max(0) - quad(row).min(0)) * (quad(col).max(0) - quad(col).min(0))

        def F(r, c):      # the table is exact at texel corners and bilinear between them
            return map_coordinates(sat, [r.ravel(), c.ravel()], order=1, mode="nearest").reshape(r.shape)

        total = F(r1, c1) - F(r0, c1) - F(r1, c0) + F(r0, c0)
        rho = total / np.maximum(area, 1e-12)
        return np.repeat(rho[..., None], 3, axis=-1)

    def _albedo_inside(self, xy: np.ndarray) -> np.ndarray:
        w, h = self.spec.size_mm
        col = (xy[:, 0] + w / 2) * TEXTURE_PX_PER_MM - 0.5
        row = (h / 2 - xy[:, 1]) * TEXTURE_PX_PER_MM - 0.5
        vals = map_coordinates(self.texture, [row, col], order=1, mode="nearest")
        return np.repeat(vals[:, None], 3, axis=1)


@dataclass
class ChartScene(FlatScene):
    spec: ChartSpec = CHART

    def __post_init__(self):
        w, h = self.spec.size_mm
        self.half_size_mm = (w / 2, h / 2)
        self.kind = "chart"

    def _albedo_inside(self, xy: np.ndarray) -> np.ndarray:
        out = np.full((len(xy), 3), self.spec.background)
        for k, c in enumerate(self.spec.patch_centres_target_mm()):
            inside = np.all(np.abs(xy - c) < self.spec.patch_mm / 2, axis=1)
            out[inside] = CHART_REFLECTANCE[k]
        return out


def render_flat(scene: FlatScene, cam: CameraSpec, light, supersample: int = 1, cache: dict | None = None) -> np.ndarray:
    """Radiance image (H, W, 3) of ``scene`` seen by ``cam``.

    ``light`` is ``("work", E (3,))`` for a uniform irradiance or
    ``("led", LedModel, channel, day)`` for one LED.  The plane is mapped to
    the image by its homography; a camera behind the plane sees its black back.
    ``cache`` (a dict the caller keeps per scene) holds each camera's
    target points between lights.
    """
    where = scene.where
    C = np.asarray(cam.position_mm, float)
    n_sub = supersample * supersample
    if where.normal @ (C - np.asarray(where.centre_mm, float)) <= 0:
        return np.zeros((cam.height, cam.width, 3))
    if light[0] == "work" and hasattr(scene, "box_albedo"):
        return scene.box_albedo(pixel_corner_coords(cam, where)) / np.pi * np.asarray(light[1], float)
    key = (cam.name, supersample)
    if cache is not None and key in cache:
        rho, ok, p = cache[key]
    else:
        xy = subpixel_target_coords(cam, where, supersample).reshape(-1, 2)
        rho = scene.albedo(xy)
        ok = np.all(np.isfinite(rho), axis=1)
        p = xy[ok] @ where.R[:, :2].T + np.asarray(where.centre_mm, float)
        if cache is not None:
            cache[key] = (rho, ok, p)
    L = np.zeros((len(rho), 3))
    if light[0] == "work":
        E = np.asarray(light[1], float)[None, :]
    else:
        _, model, channel, day = light
        E = model.plane_irradiance(channel, p, where.normal, day)
    L[ok] = rho[ok] / np.pi * E
    return L.reshape(n_sub, cam.height, cam.width, 3).mean(axis=0)
