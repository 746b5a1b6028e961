"""The one lens model (skin_model.geometry.lens) against OpenCV's, and the camera that projects through it."""

import cv2
import numpy as np
import pytest

from skin_model.geometry.camera import PinholeCamera
from skin_model.geometry.lens import as_dist, corner_displacement_px, distort, undistort

# a barrel lens of the simulated rig's size (k1 -0.125: -0.5 % at the corner), with decentering
LENS = np.array([-0.125, 0.08, 2e-4, -1.5e-4, 0.3])


def _camera(dist=None, width=320, height=254, focal=1018.0):
    R = cv2.Rodrigues(np.array([0.1, -0.2, 0.05]))[0]
    K = np.array([[focal, 0.0, (width - 1) / 2 + 1.7], [0, focal * 1.001, (height - 1) / 2 - 0.9], [0, 0, 1]])
    return PinholeCamera("c", K, R, np.array([5.0, -3.0, 1050.0]), width, height,
                         np.zeros(5) if dist is None else dist)


def _points(cam, n=400, seed=1):
    rng = np.random.default_rng(seed)
    u, v = rng.uniform(-0.1, 1.1, n) * cam.width, rng.uniform(-0.1, 1.1, n) * cam.height
    xy = np.stack([u, v], 1) @ np.linalg.inv(cam.K)[:2, :2].T + np.linalg.inv(cam.K)[:2, 2]
    z = rng.uniform(900, 1200, n)
    return ((np.column_stack([xy * z[:, None], z]) - cam.t_mm) @ cam.R)


def test_projection_through_the_lens_is_opencvs():
    cam = _camera(LENS)
    pts = _points(cam)
    uv, z = cam.project(pts)
    ref, _ = cv2.projectPoints(pts, cv2.Rodrigues(cam.R)[0], cam.t_mm, cam.K, LENS)
    # the same formula in float64: agreement to rounding
    np.testing.assert_allclose(uv, ref.reshape(-1, 2), atol=1e-9)
    assert np.all(z > 0)


def test_undistort_is_opencvs_inverse():
    xy_d = np.random.default_rng(2).uniform(-0.25, 0.25, (300, 2))
    ref = cv2.undistortPoints(xy_d[:, None, :], np.eye(3), LENS, None, None, None,
                                  (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15))
    ref = np.asarray(ref).reshape(-1, 2)
    np.testing.assert_allclose(undistort(xy_d, LENS), ref, atol=1e-12)
    np.testing.assert_allclose(distort(undistort(xy_d, LENS), LENS), xy_d, atol=1e-13)


@pytest.mark.parametrize("dist", [None, LENS])
def test_pixel_rays_land_on_their_pixels(dist):
    cam = _camera(dist)
    rays = cam.pixel_rays()
    rows, cols = np.array([0, 7, 120, 253]), np.array([0, 300, 160, 319])
    uv, _ = cam.project(cam.center_mm + 1000.0 * rays[rows, cols])
    np.testing.assert_allclose(uv, np.column_stack([cols, rows]), atol=1e-8)


def test_no_distortion_is_the_pinhole():
    cam = _camera()
    pts = _points(cam)
    x = pts @ cam.R.T + cam.t_mm
    expected = (x[:, :2] / x[:, 2:]) @ cam.K[:2, :2].T + cam.K[:2, 2]
    np.testing.assert_allclose(cam.project(pts)[0], expected, atol=1e-9)
    assert np.all(cam.corner_displacement_px() == 0)


def test_corner_displacement_of_a_radial_lens():
    # pure k1: the corner pixel at normalised radius r_d sees the point at r with r (1 + k1 r^2) = r_d;
    # its displacement is f (r_d - r) along the radius, inwards (the cubic solved by numpy, independently)
    K = np.array([[1000.0, 0, 159.5], [0, 1000.0, 126.5], [0, 0, 1]])
    k1 = -0.125
    d = corner_displacement_px(K, [k1], 320, 254)
    r_d = np.hypot(159.5, 126.5) / 1000.0
    roots = np.roots([k1, 0.0, 1.0, -r_d])
    r = roots[np.isreal(roots)].real[np.argmin(np.abs(roots[np.isreal(roots)].real - r_d))]
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1000.0 * (r - r_d), rtol=1e-9)
    assert d[0, 0] > 0 and d[3, 0] < 0          # barrel: the corners move inwards


def test_dist_from_json_and_bad_lengths():
    assert np.array_equal(as_dist([-0.1, 0.02]), [-0.1, 0.02, 0, 0, 0])
    assert np.array_equal(as_dist([-0.1, 0.02, 0, 0, 0, 0, 0, 0]), [-0.1, 0.02, 0, 0, 0])
    with pytest.raises(ValueError, match="OpenCV's order"):
        as_dist([-0.1, 0, 0, 0, 0, 0.5])
    doc = {"name": "c", "K": np.eye(3).tolist(), "R": np.eye(3).tolist(), "t_mm": [0, 0, 0], "width": 2,
           "height": 2}
    assert np.all(PinholeCamera.from_json(doc).dist == 0)
    assert PinholeCamera.from_json({**doc, "dist": LENS.tolist()}).dist[0] == LENS[0]
