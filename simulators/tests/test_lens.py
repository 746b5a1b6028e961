"""The simulated lens (dome_sim.lens) and the renderers that look through it, against OpenCV."""

import cv2
import numpy as np

from dome_calibration.geometry import CHARUCO_POSES, detect
from dome_sim.geodesic import paper_rig
from dome_sim.leds import LedModel
from dome_sim.lens import LENS_25MM
from dome_sim.render.mesh_renderer import MeshRenderer
from dome_sim.render.radiance import camera_rays
from dome_sim.rig import CameraSpec, LedSpec, Rig
from dome_sim.targets.planar import CharucoScene, render_flat
from skin_model.geometry.lens import corner_displacement_px

STRONG = (-2.0, 0.3, 4e-4, -3e-4, 0.0)     # a lens that moves the 64 px frame's corners by ~3 px


def _opencv_project(cam: CameraSpec, points: np.ndarray) -> np.ndarray:
    R = cam.rotation()
    t = -R @ np.asarray(cam.position_mm, float)
    uv, _ = cv2.projectPoints(points, cv2.Rodrigues(R)[0], t, cam.intrinsics(), np.asarray(cam.dist))
    return uv.reshape(-1, 2)


def test_the_nominal_lens_is_half_a_percent_barrel_and_scales_with_the_frame():
    nominal = (LENS_25MM.k1, LENS_25MM.k2, 0.0, 0.0, 0.0)
    corner = {}
    for size in (1300, 320):
        cam = paper_rig(size_px=size, n_leds=4).cameras[0]
        d = corner_displacement_px(cam.intrinsics(), nominal, cam.width, cam.height)
        half_diagonal = np.hypot(cam.width - 1, cam.height - 1) / 2
        corner[size] = np.linalg.norm(d, axis=1).max()
        # -0.5 % of the corner's radius (TV-style figure of the lens class), to the rounding of k1
        assert abs(corner[size] / half_diagonal - 0.005) < 0.0002
    assert abs(corner[1300] - 4.2) < 0.1                             # 4.2 px at 1300 x 1030
    assert abs(corner[320] / corner[1300] - 319 / 1299) < 0.01       # the same lens at any frame size


def test_each_camera_its_own_seeded_lens_and_the_rest_of_the_rig_unchanged():
    plain, a, b = paper_rig(seed=3, n_leds=4), paper_rig(seed=3, n_leds=4, lens=True), paper_rig(seed=3, n_leds=4, lens=True)
    k1 = np.array([c.dist[0] for c in a.cameras])
    assert np.array_equal(k1, [c.dist[0] for c in b.cameras])          # seeded
    assert len(set(k1)) == 16 and np.all(k1 < 0)                       # each its own, all barrel
    assert abs(np.std(k1) / abs(np.mean(k1)) - LENS_25MM.k1_spread) < 0.05
    for p, q in zip(plain.cameras, a.cameras):
        assert p.dist == (0.0,) * 5 and (p.gain, p.position_mm, p.focal_px) == (q.gain, q.position_mm, q.focal_px)


def test_analytic_scene_rays_land_on_their_pixels_through_the_lens():
    cam = CameraSpec("c", 0, (30.0, -20.0, 1000.0), (0.0, 0.0, 0.0), 450.0, 64, 48, gain=1.0, dist=STRONG)
    origin, dirs = camera_rays(cam)
    rows, cols = np.array([0, 5, 24, 47]), np.array([0, 63, 31, 10])
    uv = _opencv_project(cam, origin + 900.0 * dirs[rows, cols])
    np.testing.assert_allclose(uv, np.column_stack([cols, rows]), atol=1e-8)


def test_mesh_renderer_gbuffer_points_project_back_to_their_pixels():
    from dome_sim.subjects import plane_patch
    cam = CameraSpec("c", 0, (40.0, 30.0, 1000.0), (0.0, 0.0, 0.0), 450.0, 64, 48, gain=1.0, dist=STRONG)
    rig = Rig(leds=[LedSpec(0, (300.0, 0.0, 400.0), (1.0, 1.0, 1.0))], cameras=[cam], seed=1)
    g = MeshRenderer(plane_patch(n=81), rig, LedModel.from_rig(rig), ()).gbuffer(0)
    rows, cols = np.divmod(g.pixels, cam.width)
    err = np.linalg.norm(_opencv_project(cam, g.p) - np.column_stack([cols, rows]), axis=1)
    # triangles (2.5 mm, ~1 px) are rasterised straight between their distorted corners: the
    # lens's curvature over one triangle is ~1e-3 px here (measured max below 0.01 px)
    assert len(err) > 0.9 * cam.width * cam.height and err.max() < 0.02


def test_charuco_corners_seen_through_the_lens_are_where_opencv_puts_them():
    cam = paper_rig(size_px=320, n_leds=4, seed=3).cameras[5]
    cam = type(cam)(**{**vars(cam), "dist": STRONG})
    where = CHARUCO_POSES[0]
    img = render_flat(CharucoScene(where), cam, ("work", (0.7, 0.7, 0.7)))
    found = detect(img, where)
    expected = _opencv_project(cam, where.to_world(found.target_mm))
    shift = np.linalg.norm(corner_displacement_px(cam.intrinsics(), STRONG, cam.width, cam.height), axis=1)
    assert shift.max() > 3.0                                            # the lens is not negligible here
    # noise-free render: corner localisation of OpenCV's sub-pixel refinement, ~0.05 px
    assert np.abs(found.image_px - expected).max() < 0.15
