"""The head-motion measurement (pipeline/head_motion.py): tile registration and the rigid fit.

Each piece is checked against an independent value: a tile's shift against
an image moved by a known sub-pixel amount (scipy's spline shift), the rigid
fit against the exact projections of points moved by a known rotation and
translation (scipy's Rotation, not the module's own).
"""

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter, shift
from scipy.spatial.transform import Rotation

from skin_model.geometry.camera import PinholeCamera
from skin_model.pipeline.head_motion import HeadMotion, motion_rows, register_tile, solve_motion


def unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def look_at(name, centre, size=320, focal=1000.0):
    fwd = unit(-np.asarray(centre, float))
    right = unit(np.cross(fwd, [0.0, 1.0, 0.0]))
    R = np.stack([right, np.cross(fwd, right), fwd])
    K = np.array([[focal, 0, size / 2], [0, focal, size / 2], [0, 0, 1]])
    return PinholeCamera(name, K, R, -R @ np.asarray(centre, float), size, size)


@pytest.mark.parametrize("dx, dy", [(0.1, -0.05), (0.3, 0.15), (0.7, -0.4), (1.3, 0.65), (2.6, -1.3)])
def test_a_tile_shift_is_found_to_a_few_hundredths_of_a_pixel(dx, dy):
    rng = np.random.default_rng(4)
    big = gaussian_filter(rng.normal(size=(128, 128)), 1.2).astype(np.float32)
    moved = shift(big, (dy, dx), order=3, mode="wrap").astype(np.float32)     # image(x) = ref(x - d)
    d, response = register_tile(np.ascontiguousarray(big[48:80, 48:80]), moved, 48, 48)
    # measured 0.01-0.04 px on this texture (phase correlation alone: 0.1-0.2 px); 0.06 leaves
    # room for another seed's texture
    assert np.hypot(d[0] - dx, d[1] - dy) < 0.06, d
    assert response > 0.3


def test_the_rigid_fit_recovers_a_known_small_motion_from_exact_projections():
    rng = np.random.default_rng(1)
    X = unit(rng.normal(size=(400, 3))) * 80.0
    X = X[X[:, 2] > 0]                                         # the front of a head-sized sphere
    centre = X.mean(axis=0)
    cams = [look_at(f"c{i}", 1000.0 * unit(np.array([np.sin(a), 0.3 * np.cos(3 * a), np.cos(a)])))
            for i, a in enumerate(np.radians([-60, -20, 0, 25, 55]))]
    rv, t = np.radians([0.15, -0.1, 0.2]), np.array([0.3, -0.2, 0.25])     # 0.2 degrees, 0.4 mm
    moved = Rotation.from_rotvec(rv).apply(X - centre) + centre + t
    rows, d = [], []
    for cam in cams:
        rows.append(motion_rows(cam, X, centre))
        d.append(cam.project(moved)[0] - cam.project(X)[0])
    theta, residual, used = solve_motion(np.concatenate(rows), np.concatenate(d), np.ones(5 * len(X)))
    # the model is linear in (omega, tau); what is left is second order: angle^2 x 100 mm ~ 1e-3 mm
    np.testing.assert_allclose(theta[:3], rv, atol=2e-5)
    np.testing.assert_allclose(theta[3:], t, atol=5e-3)
    assert residual < 0.01 and used > 0.9 * 5 * len(X)


def test_a_pose_between_probes_is_interpolated_and_held_outside_them():
    m = HeadMotion(np.array([0.0, 1.0]), np.array([0, 12]), np.array([[0, 0, 0], [0, 0, 0.002]]),
                   np.array([[0, 0, 0], [1.0, 0, 0]]), np.zeros(3), np.zeros(2), np.zeros(2), np.ones(2),
                   {0: 0.0, 6: 0.5, 12: 1.0, 20: 3.0})
    p, _ = m.apply(6, np.array([[10.0, 0, 0]]), np.array([[0, 0, 1.0]]))
    expected = Rotation.from_rotvec([0, 0, 0.001]).apply([10.0, 0, 0]) + [0.5, 0, 0]
    np.testing.assert_allclose(p[0], expected, atol=1e-9)
    np.testing.assert_allclose(m.apply(20, np.zeros((1, 3)), np.zeros((1, 3)))[0][0], [1.0, 0, 0], atol=1e-12)
