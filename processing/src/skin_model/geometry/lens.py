"""Brown-Conrady lens distortion in OpenCV's convention: the one lens model of the project.

A point's normalised pinhole coordinates ``(x, y) = (X/Z, Y/Z)`` are moved by
the lens to (Brown 1966; Conrady 1919; OpenCV ``projectPoints``):

    r^2 = x^2 + y^2
    x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)
    y_d = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y

and then by ``K`` to pixels.  ``dist`` holds the coefficients in OpenCV's order
``(k1, k2, p1, p2, k3)``; all zero is the ideal pinhole, the same code path.
Because the model acts on normalised coordinates, the same lens gives a pixel
displacement that scales with the focal length in pixels (with the frame).

References
----------
Brown, "Decentering distortion of lenses", Photogrammetric Engineering 32(3), 1966;
OpenCV, "Camera calibration and 3D reconstruction" (calib3d), the distortion model.
"""

from __future__ import annotations

import numpy as np

DIST_TERMS = ("k1", "k2", "p1", "p2", "k3")      # OpenCV's order of ``dist``
NO_DISTORTION = np.zeros(len(DIST_TERMS))
UNDISTORT_ITERATIONS = 20      # fixed-point steps: at |dist| of a lens (corner shift < 2 %) 1e-12 by step 8


def as_dist(dist) -> np.ndarray:
    """``dist`` as a float array (5,) in OpenCV's order; shorter inputs (k1, k2[, p1, p2]) are zero-padded."""
    d = np.zeros(len(DIST_TERMS))
    if dist is None:
        return d
    given = np.asarray(dist, float).ravel()
    if given.size > len(DIST_TERMS) and np.any(given[len(DIST_TERMS):] != 0):
        raise ValueError(f"dist has {given.size} terms; this model takes {len(DIST_TERMS)} "
                         f"({', '.join(DIST_TERMS)}, OpenCV's order) and the rest must be zero")
    d[:min(given.size, d.size)] = given[:d.size]
    return d


def distort(xy: np.ndarray, dist) -> np.ndarray:
    """Distorted normalised coordinates (N, 2) of ideal ones ``xy`` (N, 2)."""
    k1, k2, p1, p2, k3 = as_dist(dist)
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    return np.stack([xd, yd], axis=-1)


def undistort(xy_d: np.ndarray, dist) -> np.ndarray:
    """Ideal normalised coordinates (N, 2) whose distortion is ``xy_d`` (N, 2) (fixed-point iteration,
    as OpenCV's ``undistortPoints``)."""
    d = as_dist(dist)
    if not np.any(d):
        return np.array(xy_d, float)
    xy = np.array(xy_d, float)
    for _ in range(UNDISTORT_ITERATIONS):
        xy = xy - (distort(xy, d) - xy_d)
    return xy


def corner_displacement_px(K: np.ndarray, dist, width: int, height: int) -> np.ndarray:
    """Displacement (4, 2) in pixels that the lens gives the four frame corners (pixel centres
    ``(0, 0), (W-1, 0), (0, H-1), (W-1, H-1)``): distorted minus ideal position of the point
    imaged there."""
    corners = np.array([[0.0, 0.0], [width - 1.0, 0.0], [0.0, height - 1.0], [width - 1.0, height - 1.0]])
    Kinv = np.linalg.inv(K)
    xy_d = corners @ Kinv[:2, :2].T + Kinv[:2, 2]
    xy = undistort(xy_d, dist)
    ideal_px = xy @ K[:2, :2].T + K[:2, 2]
    return corners - ideal_px
