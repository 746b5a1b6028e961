"""Beam spread of one LED as a bi-variate 2nd-degree polynomial (Weyrich 2006, Section 5).

The paper calibrates "the radiance L(wi) of each light source using a white
ideal diffuse reflector (Fluorilon)" and models "the beam spread by a
bi-variate 2nd degree polynomial".  Here the polynomial lives in the LED's own
frame (u, v, aim), with the nominal aim pointing from the LED to the head
centre: an emission direction w has tangent-plane coordinates
a = (w.u)/(w.aim), b = (w.v)/(w.aim), and per colour channel c

    I_c(w) = sum_k p_ck m_k(a, b),   m = (1, a, b, a^2, a b, b^2),

a linear least-squares fit to the Fluorilon estimates of I.  The stored form
is the on-axis intensity I_c(0) = p_c0 and the normalised coefficients
p_ck / p_c0 (``skin_model.io.calibration.BeamSpread`` evaluates them).

The polynomial's vertex (where its gradient vanishes) is the beam's
effective axis; an LED whose vertex lies far from the nominal aim is flagged
as misaimed.  Coverage says which fraction of the directions towards the
face region fall inside the sampled directions' convex hull: outside it the
polynomial extrapolates.

References
----------
Weyrich et al., "Analysis of Human Faces using a Measurement-Based Skin
Reflectance Model", ACM TOG 25(3), 2006, Section 5.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from skin_model.io.calibration import BeamSpread, beam_basis, led_frame

MISAIM_DEG = 6.0          # vertex further than this from the nominal aim: misaimed (design spread ~1.5 deg)
MIN_SAMPLES = 30          # fewer direction samples than this cannot constrain 6 coefficients per channel


@dataclass
class BeamFit:
    """One LED's fitted beam.

    Attributes
    ----------
    intensity : ndarray of shape (C,), on-axis radiant intensity (reference camera counts/s x mm^2)
    beam : BeamSpread, the normalised polynomial
    residual_rms : float, relative rms of samples against the fit (all channels)
    residual_p95 : float, 95th percentile of the absolute relative residual
    vertex_offset_deg : float, angle of the polynomial's peak from the nominal aim (NaN: no peak)
    n_samples : int
    """

    intensity: np.ndarray
    beam: BeamSpread
    residual_rms: float
    residual_p95: float
    vertex_offset_deg: float
    n_samples: int

    def relative(self, directions: np.ndarray) -> np.ndarray:
        """Predicted I (N, C) towards unit emission ``directions`` (N, 3)."""
        return self.beam(directions) * self.intensity[None, :]


def nominal_aim(position_mm: np.ndarray, head_centre_mm=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Unit vector (3,) from an LED at ``position_mm`` (3,) to the head centre."""
    d = np.asarray(head_centre_mm, float) - np.asarray(position_mm, float)
    return d / np.linalg.norm(d)


def tangent_coords(position_mm: np.ndarray, points_mm: np.ndarray,
                   aim: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Tangent-plane coordinates (a, b), each (N,), of ``points_mm`` (N, 3) seen from an LED."""
    aim = nominal_aim(position_mm) if aim is None else aim
    u, _ = led_frame(aim)
    frame = BeamSpread(aim, u, np.zeros((1, 6)))
    d = np.asarray(points_mm, float) - np.asarray(position_mm, float)
    a, b, _ = frame.tangent_coords(d / np.linalg.norm(d, axis=1, keepdims=True))
    return a, b


def fit_beam(position_mm: np.ndarray, directions: np.ndarray, intensity: np.ndarray,
             weights: np.ndarray | None = None) -> BeamFit | None:
    """Least-squares beam polynomial of one LED.

    Parameters
    ----------
    position_mm : ndarray of shape (3,), the LED's position
    directions : ndarray of shape (N, 3), unit emission directions of the samples
    intensity : ndarray of shape (N, C), radiant intensity estimates towards them
    weights : ndarray of shape (N,), optional relative weights (e.g. pixel counts)

    Returns
    -------
    BeamFit, or None when there are too few samples or the fit is not positive on axis.
    """
    directions = np.asarray(directions, float)
    q = np.asarray(intensity, float)
    if len(q) < MIN_SAMPLES:
        return None
    aim = nominal_aim(position_mm)
    u, v = led_frame(aim)
    z = directions @ aim
    a, b = directions @ u / z, directions @ v / z
    M = beam_basis(a, b)
    w = np.ones(len(q)) if weights is None else np.asarray(weights, float)
    # relative errors are what matter: weight each sample by 1 / its level (scale of the mean channel)
    scale = np.maximum(q.mean(axis=1), 1e-30)
    sw = np.sqrt(w) / scale
    p, *_ = np.linalg.lstsq(M * sw[:, None], q * sw[:, None], rcond=None)     # (6, C)
    p = p.T
    if np.any(p[:, 0] <= 0):
        return None
    rel = q / (M @ p.T) - 1.0
    beam = BeamSpread(aim, u, p / p[:, :1])
    return BeamFit(intensity=p[:, 0].copy(), beam=beam,
                   residual_rms=float(np.sqrt(np.average(rel**2, axis=0, weights=w).mean())),
                   residual_p95=float(np.percentile(np.abs(rel), 95)),
                   vertex_offset_deg=vertex_offset_deg(p.mean(axis=0)), n_samples=len(q))


def vertex_offset_deg(p: np.ndarray) -> float:
    """Angle (deg) from the axis to the peak of one polynomial ``p`` (6,); NaN if it has no peak."""
    H = np.array([[2 * p[3], p[4]], [p[4], 2 * p[5]]])
    if not np.all(np.linalg.eigvalsh(H) < 0):
        return float("nan")
    a, b = np.linalg.solve(H, -p[1:3])
    return float(np.degrees(np.arctan(np.hypot(a, b))))


def coverage(sample_ab: np.ndarray, face_ab: np.ndarray) -> float:
    """Fraction of ``face_ab`` (M, 2) inside the convex hull of ``sample_ab`` (N, 2).

    The hull's facets (``a . x + b <= 0`` inside, unit normals) are tested directly: a
    Delaunay triangulation of every sample (tens of thousands under one LED) costs seconds
    an LED and is not needed to ask which side of the hull a point is on.
    """
    sample_ab = np.asarray(sample_ab, float)
    if len(sample_ab) < 3:
        return 0.0
    try:
        hull = ConvexHull(sample_ab)
    except QhullError:          # fewer than three points off one line: no area covered
        return 0.0
    eq = hull.equations                                        # (F, 3): normal (2,), offset
    scale = max(float(np.ptp(sample_ab, axis=0).max()), 1e-300)
    side = np.asarray(face_ab, float) @ eq[:, :2].T + eq[:, 2]
    return float(np.mean(np.all(side <= 1e-12 * scale, axis=1)))


def face_region_points(n: int = 400, semi_axes_mm=(75.0, 110.0, 95.0),
                       centre_mm=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Points (n, 3) on the front half of the ellipsoid that a face occupies (the face looks along +z)."""
    golden = np.pi * (3.0 - np.sqrt(5.0))
    i = np.arange(n) + 0.5
    cos_t = 1.0 - i / n                       # polar angle from +z in [0, 90) degrees: the front half
    sin_t = np.sqrt(1.0 - cos_t**2)
    phi = i * golden
    unit = np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], axis=-1)
    return unit * np.asarray(semi_axes_mm, float) + np.asarray(centre_mm, float)
