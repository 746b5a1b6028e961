"""Per-LED radiance and beam spread from Fluorilon images at several poses (Weyrich 2006, Sec. 5).

For a Lambertian target of reflectance rho lit by a point source of radiant
intensity I(w) at distance d, a camera of relative gain g sees

    L = g rho / pi * I(w) cos(theta_i) / d^2      (counts/s, linear and flat-fielded),

so every target pixel estimates g I(w) = pi L d^2 / (rho cos theta_i) in one
emission direction w.  Pixels are averaged in blocks (``BLOCK_PX``) of the
target's core; the estimates of all poses and cameras are fitted per LED by
the bi-variate 2nd-degree polynomial of :mod:`dome_calibration.beam`,
alternating with each camera's relative gain (the median over all samples
of observed over predicted).  LED positions can be refined by the same
inverse-square model (variable projection: the polynomial is solved
linearly inside a 3-parameter search, with the mounting tolerance as a prior).

References
----------
Weyrich et al. 2006, Section 5; Golub & Pereyra, "Separable nonlinear least
squares: the variable projection method", Inverse Problems 19(2), 2003.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from dome_calibration.beam import (BeamFit, MISAIM_DEG, coverage, face_region_points, fit_beam,
                                   tangent_coords)
from dome_calibration.targets import PlanarTarget
from skin_model.geometry.camera import PinholeCamera
from skin_model.io.calibration import LightCalibration, beam_basis, led_frame

BLOCK_PX = 6               # pixels per side of a block mean: noise down, the beam is smooth over it
CORE_FRACTION = 0.85       # leave the target's rim out (edge pixels and demosaic fringes)
MIN_COS = 0.2              # grazing light or view: cos(theta) least certain
DIM_FRACTION = 0.6         # on-axis intensity below this fraction of the median LED: dim
DEAD_FRACTION = 0.02       # below this: dead
MIN_COVERAGE = 0.95        # fraction of face directions inside the sampled directions
MOUNT_SIGMA_MM = 5.0       # prior on an LED's position when it is refined
GAIN_ITERATIONS = 3
FACE_MARGIN = 0.15         # fit samples out to this fraction of the face's angular span beyond it


@dataclass
class Blocks:
    """Block means of one (pose, camera): ``points_mm`` (B, 3), ``index`` (B, BLOCK_PX**2) pixel ids."""

    points_mm: np.ndarray
    index: np.ndarray
    target: PlanarTarget


def target_blocks(cam: PinholeCamera, target: PlanarTarget) -> Blocks | None:
    """Blocks of pixels of ``cam`` that all see the target's core from its front."""
    rays = cam.pixel_rays()
    p, inside = target.intersect(cam.center_mm, rays)
    core = inside & (np.linalg.norm(p - np.asarray(target.center_mm), axis=-1) < CORE_FRACTION * target.radius_mm)
    to_cam = cam.center_mm - p
    cos_o = (to_cam @ np.asarray(target.normal)) / np.linalg.norm(to_cam, axis=-1)
    core &= cos_o > MIN_COS
    h, w = core.shape
    hb, wb = h // BLOCK_PX, w // BLOCK_PX
    ids = np.arange(h * w).reshape(h, w)[:hb * BLOCK_PX, :wb * BLOCK_PX]
    ids = ids.reshape(hb, BLOCK_PX, wb, BLOCK_PX).transpose(0, 2, 1, 3).reshape(hb * wb, -1)
    full = core.ravel()[ids].all(axis=1)
    if not full.any():
        return None
    ids = ids[full]
    return Blocks(p.reshape(-1, 3)[ids].mean(axis=1), ids, target)


def led_samples(block_hdr: np.ndarray, blocks: Blocks, led_mm: np.ndarray):
    """Usable blocks under one LED: points (B', 3), normals (B', 3) and y = pi L / rho (B', C).

    ``block_hdr`` is the radiance (counts/s) of the pixels ``blocks.index`` (B, K) in that
    order, (B * K, C): what ``CameraRadiometry.hdr_pixels(frames, exposures, blocks.index)`` gives.
    """
    n_blocks, per_block = blocks.index.shape
    vals = np.asarray(block_hdr).reshape(n_blocks, per_block, -1).mean(axis=1)   # NaN if a pixel is unusable
    to = led_mm - blocks.points_mm
    n = np.asarray(blocks.target.normal, float)
    cos_i = (to @ n) / np.linalg.norm(to, axis=1)
    use = (cos_i > MIN_COS) & np.all(np.isfinite(vals), axis=1)
    y = np.pi * vals[use] / blocks.target.reflectance
    return blocks.points_mm[use], np.broadcast_to(n, (int(use.sum()), 3)), y


def intensity_estimates(led_mm: np.ndarray, points: np.ndarray, normals: np.ndarray, y: np.ndarray):
    """Emission directions (N, 3) and g I = y d^2 / cos(theta_i) (N, C) for an LED at ``led_mm``."""
    to = led_mm - points
    d2 = np.sum(to * to, axis=1)
    d = np.sqrt(d2)
    cos_i = np.clip(np.sum(to * normals, axis=1) / d, 1e-3, None)
    return -to / d[:, None], y * (d2 / cos_i)[:, None]


@dataclass
class LedSamples:
    """All samples of one LED: ``points_mm``, ``normals`` (N, 3), ``y`` (N, C), ``camera`` (N,) names."""

    points_mm: list = field(default_factory=list)
    normals: list = field(default_factory=list)
    y: list = field(default_factory=list)
    camera: list = field(default_factory=list)

    def add(self, points, normals, y, cam):
        self.points_mm.append(points)
        self.normals.append(normals)
        self.y.append(y)
        self.camera.append(np.full(len(y), cam, dtype=object))

    def arrays(self):
        if not self.y:
            return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=object)
        return (np.concatenate(self.points_mm), np.concatenate(self.normals), np.concatenate(self.y),
                np.concatenate(self.camera))


@dataclass
class BeamReport:
    fits: dict = field(default_factory=dict)            # led -> BeamFit
    coverage: dict = field(default_factory=dict)        # led -> fraction of face directions sampled
    position_shift_mm: dict = field(default_factory=dict)
    flagged: list = field(default_factory=list)         # (led, why)

    def to_json(self) -> dict:
        return {"leds": {str(l): {"residual_rms": f.residual_rms, "residual_p95": f.residual_p95,
                                  "vertex_offset_deg": f.vertex_offset_deg, "samples": f.n_samples,
                                  "coverage": self.coverage.get(l),
                                  "position_shift_mm": self.position_shift_mm.get(l)}
                         for l, f in self.fits.items()},
                "flagged": [[l, why] for l, why in self.flagged]}


def within_face_directions(led_mm: np.ndarray, points: np.ndarray, face: np.ndarray) -> np.ndarray:
    """Mask (N,) of sample ``points`` (N, 3) whose direction from the LED lies within the face's
    directions (their bounding box in tangent coordinates, widened by ``FACE_MARGIN`` of its span).

    The polynomial is asked to hold over the face only; samples far outside it would trade
    accuracy there for a fit of the beam's far flanks (a 2nd-degree polynomial cannot follow
    a cos^p lobe over +-10 deg to better than ~0.5%).
    """
    if len(points) == 0:
        return np.zeros(0, bool)
    fa, fb = tangent_coords(led_mm, face)
    sa, sb = tangent_coords(led_mm, points)
    ma, mb = FACE_MARGIN * np.ptp(fa), FACE_MARGIN * np.ptp(fb)
    return (sa > fa.min() - ma) & (sa < fa.max() + ma) & (sb > fb.min() - mb) & (sb < fb.max() + mb)


def refine_position(led_mm: np.ndarray, points: np.ndarray, normals: np.ndarray, y: np.ndarray,
                    gain: np.ndarray) -> np.ndarray:
    """LED position (3,) that best explains the samples by inverse square and the beam polynomial.

    ``gain`` (N,) is each sample's camera gain.  The nominal position is a
    prior with the mounting tolerance ``MOUNT_SIGMA_MM``.
    """
    aim = -led_mm / np.linalg.norm(led_mm)
    u, v = led_frame(aim)
    level = y.mean(axis=1) / gain
    prior_weight = 1.0 / (MOUNT_SIGMA_MM * np.sqrt(len(y)))

    def resid(x):
        w, q = intensity_estimates(led_mm + x, points, normals, level[:, None])
        z = w @ aim
        M = beam_basis(w @ u / z, w @ v / z)
        p, *_ = np.linalg.lstsq(M / q, np.ones(len(q)), rcond=None)       # relative residuals
        return np.concatenate([M @ p / q[:, 0] - 1.0, x * prior_weight])

    return led_mm + least_squares(resid, np.zeros(3), diff_step=1e-4).x


def fit_light_beams(samples: dict[int, LedSamples], led_mm: dict[int, np.ndarray], cameras: list[str],
                    reference_camera: str, meta: dict | None = None,
                    refine_positions: bool = False) -> tuple[LightCalibration, BeamReport]:
    """Fit every LED's on-axis intensity and beam polynomial, and every camera's relative gain.

    Parameters
    ----------
    samples : dict of LED channel -> LedSamples, from :func:`led_samples` over poses and cameras
    led_mm : dict of LED channel -> ndarray of shape (3,), positions
    cameras : list of camera names to give a gain (the reference camera's is 1)
    refine_positions : bool, fit each LED's position by the inverse-square model before the last pass
    """
    report = BeamReport()
    led_mm = {l: np.asarray(p, float) for l, p in led_mm.items()}
    face = face_region_points()
    arrays = {}
    for l, smp in samples.items():
        pts, nrm, y, cam = smp.arrays()
        keep = within_face_directions(led_mm[l], pts, face)
        arrays[l] = (pts[keep], nrm[keep], y[keep], cam[keep])
    gains = {c: 1.0 for c in cameras}
    fits: dict[int, BeamFit] = {}
    for it in range(GAIN_ITERATIONS):
        if refine_positions and it == GAIN_ITERATIONS - 1:
            for led, (pts, nrm, y, cam) in arrays.items():
                g = np.array([gains.get(c, np.nan) for c in cam])
                if len(y) >= 50 and np.all(np.isfinite(g)):
                    new = refine_position(led_mm[led], pts, nrm, y, g)
                    report.position_shift_mm[led] = float(np.linalg.norm(new - led_mm[led]))
                    led_mm[led] = new
        data = {l: (*intensity_estimates(led_mm[l], pts, nrm, y), cam)
                for l, (pts, nrm, y, cam) in arrays.items()}
        fits = {}
        for led, (dirs, q, cam) in data.items():
            if len(q) == 0:
                continue
            g = np.array([gains.get(c, np.nan) for c in cam])
            ok = np.isfinite(g)
            f = fit_beam(led_mm[led], dirs[ok], q[ok] / g[ok, None])
            if f is not None:
                fits[led] = f
        ratios: dict[str, list] = {c: [] for c in cameras}
        for led, f in fits.items():
            dirs, q, cam = data[led]
            r = np.mean(q / f.relative(dirs), axis=1)
            for c in cameras:
                sel = cam == c
                if sel.any():
                    ratios[c].append(np.median(r[sel]))
        ref = np.median(ratios[reference_camera]) if ratios.get(reference_camera) else 1.0
        gains = {c: float(np.median(v) / ref) if v else float("nan") for c, v in ratios.items()}
    med = np.median([np.mean(f.intensity) for f in fits.values()]) if fits else 0.0
    for led in sorted(data):
        pts, q = arrays[led][0], data[led][1]
        f = fits.get(led)
        if f is None or med <= 0 or np.mean(f.intensity) < DEAD_FRACTION * med:
            report.flagged.append((led, "dead or unseen: the target showed no light from it "
                                        f"({len(q)} samples); check the LED and its cable"))
            fits.pop(led, None)
            continue
        rel = np.mean(f.intensity) / med
        if rel < DIM_FRACTION:
            report.flagged.append((led, f"dim: {rel:.0%} of the median LED; replace it or check its driver"))
        if not (f.vertex_offset_deg <= MISAIM_DEG):
            report.flagged.append((led, f"misaimed: the beam peaks {f.vertex_offset_deg:.1f} deg from the "
                                        "head centre (or has no peak); re-aim it"))
        sa = np.column_stack(tangent_coords(led_mm[led], pts))
        report.coverage[led] = coverage(sa, np.column_stack(tangent_coords(led_mm[led], face)))
        if report.coverage[led] < MIN_COVERAGE:
            report.flagged.append((led, f"coverage: only {report.coverage[led]:.0%} of the face's directions "
                                        "were sampled; the target poses missed part of its beam"))
    report.fits = fits
    calib = LightCalibration(positions_mm={l: np.asarray(led_mm[l], float) for l in fits},
                             intensity={l: f.intensity for l, f in fits.items()},
                             camera_gain={c: g for c, g in gains.items() if np.isfinite(g)},
                             meta={"target": "fluorilon", "reference_camera": reference_camera,
                                   "beam_model": "bivariate 2nd-degree polynomial in LED tangent-plane coordinates",
                                   **(meta or {})},
                             beam={l: f.beam for l, f in fits.items()})
    return calib, report
