"""Per-LED radiance from images of a Fluorilon target (Weyrich 2006, Section 5).

For a Lambertian target of reflectance rho lit by a point source of radiant
intensity I at distance d, a camera of gain g sees

    counts/s = g * rho / pi * I * cos(theta_i) / d^2 ,

so every target pixel gives an estimate of q = g I = pi (counts/s) d^2 / (rho cos theta_i).
The median over the target's central pixels is robust to noise and edge
pixels.  With one reference camera (gain 1), I follows, and every other
camera's relative gain is the median over LEDs of q_cam / q_ref: processing
then works in the reference camera's units throughout, which cancel in
f_r = L / E.

This module estimates the radiance at the target from one pose, with no beam
model (the quick check the demo day uses); the daily calibration's
:mod:`dome_calibration.fluorilon` adds the beam-spread polynomial, several
poses and the camera radiometry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from dome_calibration.targets import PlanarTarget
from skin_model.geometry.camera import PinholeCamera
from skin_model.io.calibration import LightCalibration

MIN_COS = 0.2          # leave out grazing target pixels: their cos(theta_i) is least certain
MIN_PIXELS = 50        # fewer target pixels than this and the camera did not see the target


class LightFitError(ValueError):
    pass


@dataclass
class LightFitReport:
    residual_rms: dict = field(default_factory=dict)     # per LED: relative rms across cameras
    n_pixels: dict = field(default_factory=dict)
    flagged: list = field(default_factory=list)           # (led, why)


def led_estimate(hdr: np.ndarray, cam: PinholeCamera, led_pos: np.ndarray, target: PlanarTarget):
    """q = g I per colour channel from one HDR image (H, W, C) in counts/s, and the pixel count."""
    rays = cam.pixel_rays()
    p, inside = target.intersect(cam.center_mm, rays)
    to = led_pos - p
    d2 = np.sum(to * to, axis=-1)
    cos_i = (to @ np.asarray(target.normal, float)) / np.sqrt(d2)
    core = np.linalg.norm(p - np.asarray(target.center_mm), axis=-1) < 0.8 * target.radius_mm
    use = inside & core & (cos_i > MIN_COS) & np.all(np.isfinite(hdr), axis=-1)
    n = int(use.sum())
    if n < MIN_PIXELS:
        return None, n
    q = math.pi * hdr[use] * d2[use, None] / (target.reflectance * cos_i[use, None])
    return np.median(q, axis=0), n


def fit_lights(hdr: dict, cameras: dict[str, PinholeCamera], led_positions: dict[int, np.ndarray],
               target: PlanarTarget, reference_camera: str) -> tuple[LightCalibration, LightFitReport]:
    """Fit each LED's intensity and each camera's relative gain.

    ``hdr[(camera, led)]`` are HDR images (H, W, C) in counts per second.
    """
    report = LightFitReport()
    q: dict = {}
    for (cam, led), image in hdr.items():
        est, n = led_estimate(image, cameras[cam], led_positions[led], target)
        report.n_pixels[(cam, led)] = n
        if est is not None and np.all(est > 0):
            q[(cam, led)] = est
    leds = sorted({led for _, led in hdr})
    for led in leds:
        if not any((c, led) in q for c in cameras):
            report.flagged.append((led, "dead or misaimed: no camera saw the target lit by it"))
    if not any(c == reference_camera for c, _ in q):
        raise LightFitError(f"the reference camera {reference_camera} did not see the target")
    gains = {reference_camera: 1.0}
    for cam in cameras:
        if cam == reference_camera:
            continue
        ratios = [np.mean(q[(cam, l)] / q[(reference_camera, l)]) for l in leds
                  if (cam, l) in q and (reference_camera, l) in q]
        if not ratios:
            raise LightFitError(f"camera {cam} saw the target under no LED the reference camera saw")
        gains[cam] = float(np.median(ratios))
    intensity = {}
    for led in leds:
        per_cam = [q[(c, led)] / gains[c] for c in cameras if (c, led) in q]
        if not per_cam:
            continue
        stack = np.stack(per_cam)
        intensity[led] = np.median(stack, axis=0)
        report.residual_rms[led] = float(np.sqrt(np.mean((stack / intensity[led] - 1.0) ** 2)))
    med = np.median([np.mean(v) for v in intensity.values()])
    for led, v in intensity.items():
        if np.mean(v) < 0.5 * med:
            report.flagged.append((led, f"dim: {np.mean(v) / med:.0%} of the median LED"))
    calib = LightCalibration(positions_mm={l: np.asarray(led_positions[l], float) for l in intensity},
                             intensity=intensity, camera_gain=gains,
                             meta={"target": "fluorilon", "reflectance": target.reflectance,
                                   "reference_camera": reference_camera})
    return calib, report
