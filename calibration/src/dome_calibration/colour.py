"""A colour matrix per camera, to one common space, from a colour chart.

The chart (24 patches, 6 columns x 4 rows) sits at the head position under
the dome's work light.  Each camera's linear, flat-fielded patch means
``rgb_k`` are mapped by a 3x3 matrix M to the chart's certified linear
reflectances ``rho_k``: M minimises sum_k |M rgb_k - s rho_k|^2 with the scale
s fixed by the white patch, so M carries the camera's gain, its colour
crosstalk and the work light's tint.  The common space is therefore "linear
reflectance under the work light", the same for every camera: processing
multiplies a camera's linear RGB by its M to compare colours across cameras.

References
----------
Finlayson, Mackiewicz & Hurlbert, "Color correction using root-polynomial
regression", IEEE TIP 24(5), 2015 (the linear 3x3 case); McCamy et al.,
"A color-rendition chart", J. Appl. Photogr. Eng. 2(3), 1976.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dome_calibration.targets import TargetPose, pose
from skin_model.geometry.camera import PinholeCamera

# linear reflectances (r, g, b) of the 24 patches, row by row from the top left as seen from the front
CHART_REFLECTANCE = np.array([
    [0.173, 0.085, 0.058], [0.552, 0.303, 0.220], [0.116, 0.193, 0.339], [0.103, 0.150, 0.054],
    [0.243, 0.219, 0.436], [0.132, 0.515, 0.411], [0.676, 0.205, 0.025], [0.073, 0.106, 0.389],
    [0.543, 0.086, 0.121], [0.110, 0.044, 0.141], [0.335, 0.504, 0.046], [0.741, 0.365, 0.023],
    [0.025, 0.052, 0.286], [0.064, 0.295, 0.068], [0.443, 0.030, 0.039], [0.819, 0.578, 0.008],
    [0.509, 0.087, 0.290], [0.000, 0.236, 0.376], [0.877, 0.881, 0.858], [0.586, 0.592, 0.587],
    [0.362, 0.366, 0.365], [0.192, 0.193, 0.193], [0.089, 0.090, 0.091], [0.031, 0.032, 0.033],
])
WHITE_PATCH = 18
EDGE_MARGIN_PX = 2.0      # samples of a patch stay this far inside its edge (demosaic and optics blur)
MAX_RESIDUAL = 0.03        # rms |M rgb - rho| over the patches, in reflectance units: fail above


@dataclass(frozen=True)
class ChartSpec:
    """Patch layout: ``grid`` (columns, rows), ``patch_mm`` side, ``pitch_mm`` centre to centre."""

    grid: tuple[int, int] = (6, 4)
    patch_mm: float = 36.0
    pitch_mm: float = 42.0
    background: float = 0.05

    def patch_centres_target_mm(self) -> np.ndarray:
        """Patch centres (24, 2) in the chart frame (centre origin, x right, y up)."""
        cols, rows = self.grid
        c, r = np.meshgrid(np.arange(cols), np.arange(rows))
        x = (c.ravel() - (cols - 1) / 2) * self.pitch_mm
        y = ((rows - 1) / 2 - r.ravel()) * self.pitch_mm
        return np.column_stack([x, y])

    @property
    def size_mm(self) -> tuple[float, float]:
        return self.grid[0] * self.pitch_mm, self.grid[1] * self.pitch_mm


CHART = ChartSpec()
CHART_POSE: TargetPose = pose("chart", (0.0, 0.0, 20.0))


def patch_means(linear: np.ndarray, cam: PinholeCamera, where: TargetPose = CHART_POSE,
                spec: ChartSpec = CHART) -> tuple[np.ndarray, np.ndarray]:
    """Mean linear RGB (24, 3) of each patch's interior, and whether each patch was seen (24,).

    ``linear`` (H, W, 3) is a linear, flat-fielded image; patches are found by
    projecting their known corners with the calibrated camera.  The samples
    cover the patch's inner half, shrunk where the patch is small in the image
    so that every sample is :data:`EDGE_MARGIN_PX` from the patch's edge: the
    bilinear demosaic and the optics blend a patch's border pixels with its
    neighbours' colours, and a camera that sees the chart obliquely has
    patches only a few pixels across.  A patch whose interior cannot keep
    that margin is not used.
    """
    centres = spec.patch_centres_target_mm()
    unit = np.array([[dx, dy] for dx in np.linspace(-1, 1, 5) for dy in np.linspace(-1, 1, 5)])
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * (spec.patch_mm / 2)
    means = np.full((len(centres), linear.shape[-1]), np.nan)
    seen = np.zeros(len(centres), bool)
    normal = where.normal
    if normal @ (cam.center_mm - np.asarray(where.centre_mm)) <= 0:
        return means, seen
    for k, c in enumerate(centres):
        box, zb = cam.project(where.to_world(c + corners))
        if np.any(zb <= 0):
            continue
        side_px = min(np.linalg.norm(box[1] - box[0]), np.linalg.norm(box[2] - box[1]),
                      np.linalg.norm(box[3] - box[2]), np.linalg.norm(box[0] - box[3]))
        half = min(spec.patch_mm / 4, spec.patch_mm / 2 * (1 - 2 * EDGE_MARGIN_PX / max(side_px, 1e-9)))
        if half < spec.patch_mm / 16:
            continue                                 # too few pixels for an interior free of the edges
        uv, z = cam.project(where.to_world(c + unit * half))
        px = np.rint(uv).astype(int)
        inside = (z > 0) & (px[:, 0] >= 0) & (px[:, 1] >= 0) & (px[:, 0] < cam.width) & (px[:, 1] < cam.height)
        if inside.all():
            vals = linear[px[:, 1], px[:, 0]]
            if np.all(np.isfinite(vals)):
                means[k], seen[k] = vals.mean(axis=0), True
    return means, seen


def fit_colour_matrix(rgb: np.ndarray, seen: np.ndarray, reflectance: np.ndarray = CHART_REFLECTANCE):
    """3x3 matrix M with M rgb_k ~ rho_k, and the rms residual in reflectance units.

    Parameters
    ----------
    rgb : ndarray of shape (K, 3), camera patch means (linear)
    seen : ndarray of shape (K,), patches that can be used
    reflectance : ndarray of shape (K, 3), certified linear reflectances

    Returns
    -------
    M : ndarray of shape (3, 3), or None with fewer than 8 patches or no white patch
    residual : float
    """
    use = seen & np.all(np.isfinite(rgb), axis=1)
    if use.sum() < 8 or not use[WHITE_PATCH]:
        return None, float("nan")
    X, Y = rgb[use], reflectance[use]
    Mt, *_ = np.linalg.lstsq(X, Y, rcond=None)
    M = Mt.T
    white = M @ rgb[WHITE_PATCH]
    M = M * (reflectance[WHITE_PATCH].mean() / white.mean())   # pin the scale to the white patch
    res = X @ M.T - Y
    return M, float(np.sqrt(np.mean(res**2)))
