"""The head-motion measurement (pipeline/head_motion.py): the motion model and the interpolation.

Each piece is checked against an independent value: the linear motion model
against the exact projections of points moved by a known rotation and
translation (scipy's Rotation, not the module's own), the interpolation
against the pose written out by hand.  The registration itself is tested on
a rendered session (test_head_motion_session.py).
"""

import numpy as np
from scipy.spatial.transform import Rotation

from skin_model.geometry.camera import PinholeCamera
from skin_model.pipeline.head_motion import HeadMotion, motion_rows


def unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def look_at(name, centre, size=320, focal=1000.0):
    fwd = unit(-np.asarray(centre, float))
    right = unit(np.cross(fwd, [0.0, 1.0, 0.0]))
    R = np.stack([right, np.cross(fwd, right), fwd])
    K = np.array([[focal, 0, size / 2], [0, focal, size / 2], [0, 0, 1]])
    return PinholeCamera(name, K, R, -R @ np.asarray(centre, float), size, size)


def test_the_motion_model_predicts_the_exact_image_shifts_of_a_small_rigid_motion():
    rng = np.random.default_rng(1)
    X = unit(rng.normal(size=(400, 3))) * 80.0
    X = X[X[:, 2] > 0]                                         # the front of a head-sized sphere
    centre = X.mean(axis=0) + [0.0, -60.0, 0.0]                # any centre: the model holds about it
    rv, t = np.radians([0.15, -0.1, 0.2]), np.array([0.3, -0.2, 0.25])     # 0.2 degrees, 0.4 mm
    moved = Rotation.from_rotvec(rv).apply(X - centre) + centre + t
    for a in np.radians([-60, -20, 0, 25, 55]):
        cam = look_at("c", 1000.0 * unit(np.array([np.sin(a), 0.3 * np.cos(3 * a), np.cos(a)])))
        exact = cam.project(moved)[0] - cam.project(X)[0]
        predicted = np.einsum("nij,j->ni", motion_rows(cam, X, centre), np.concatenate([rv, t]))
        # linear in (omega, tau); what is left is second order (angle^2 x 100 mm, and the
        # projection's curvature over 0.5 mm): under 1 % of the shift
        assert np.max(np.abs(predicted - exact)) < 0.01 * np.max(np.abs(exact))


def test_a_pose_between_probes_is_interpolated_and_held_outside_them():
    m = HeadMotion(np.array([0.0, 1.0]), np.array([0, 12]), np.array([[0, 0, 0], [0, 0, 0.002]]),
                   np.array([[0, 0, 0], [1.0, 0, 0]]), np.zeros(3), np.zeros(2), np.zeros(2), np.ones(2),
                   {0: 0.0, 6: 0.5, 12: 1.0, 20: 3.0})
    p, _ = m.apply(6, np.array([[10.0, 0, 0]]), np.array([[0, 0, 1.0]]))
    expected = Rotation.from_rotvec([0, 0, 0.001]).apply([10.0, 0, 0]) + [0.5, 0, 0]
    np.testing.assert_allclose(p[0], expected, atol=1e-9)
    np.testing.assert_allclose(m.apply(20, np.zeros((1, 3)), np.zeros((1, 3)))[0][0], [1.0, 0, 0], atol=1e-12)
