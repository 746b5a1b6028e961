"""The ChArUco board's pixel integral (summed-area table) against brute-force supersampling."""

import numpy as np

from dome_calibration.geometry import CHARUCO_POSES
from dome_sim.sim_rig import paper_sim_rig
from dome_sim.targets import planar
from dome_sim.targets.planar import CharucoScene, render_flat

WORK = (0.7, 0.7, 0.7)


def test_box_integral_matches_dense_supersampling():
    cam = paper_sim_rig(size_px=96).cameras[5]
    for where in CHARUCO_POSES[:3]:
        scene = CharucoScene(where)
        box = render_flat(scene, cam, ("work", WORK))
        xy = planar.subpixel_target_coords(cam, where, 12).reshape(-1, 2)
        dense = (np.nan_to_num(scene.albedo(xy)) / np.pi * WORK[0]).reshape(144, cam.height, cam.width, 3).mean(0)
        white = planar.BOARD_WHITE / np.pi * WORK[0]
        assert (dense > 0.5 * white).mean() > 0.02        # the board is in view (white squares)
        # the footprint is the pixel's bounding box on the board, slightly larger than the pixel
        # when the board is oblique: edge pixels differ (the board's outline is blurred by up to
        # a pixel, 0.9 % of the light measured at this 96 px size), the image as a whole does not
        assert np.abs(box - dense).mean() < 0.005 * white
        assert np.abs(box.sum() - dense.sum()) < 0.015 * dense.sum()
