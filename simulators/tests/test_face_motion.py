"""The capture scene's head motion: on by default, scaled or switched off by the rig option.

The default amplitude is the one docs/simulators.md justifies ("Head motion"):
a few tenths of a millimetre over a 25 s sequence.
"""

import numpy as np
import pytest

from dome_host.errors import UsageError
from dome_sim.render.face_scene import FaceScene
from dome_sim.rigs import OPTIONS, _scene


def small(**kw):
    return FaceScene(seed=3, texture_px=64, grid=(40, 50), **kw)


def peak_displacement_mm(scene, seconds=25.0):
    v = scene.face.mesh.vertices_mm
    return max(float(np.max(np.linalg.norm(scene.face.mesh.posed(t)[0] - v, axis=1)))
               for t in np.arange(0.0, seconds, 0.25))


def test_the_head_moves_by_tenths_of_a_millimetre_at_the_default_amplitude():
    scene = small(motion_scale=1.0)
    assert scene.moves and "motion" in scene.effects
    # docs/simulators.md: 0.6 mm peak (0.28 mm RMS) for this seed; 0.3-1.0 mm is the head-rest range cited
    assert 0.3 < peak_displacement_mm(scene) < 1.0
    np.testing.assert_allclose(scene.face.mesh.posed(0.0)[0], scene.face.mesh.vertices_mm, atol=1e-9)


def test_the_motion_option_scales_the_amplitude_and_zero_keeps_the_head_still():
    assert not small(motion_scale=0.0).moves
    one, three = peak_displacement_mm(small(motion_scale=1.0)), peak_displacement_mm(small(motion_scale=3.0))
    # rotation and translation both scale; at 0.3 degrees the motion is still linear to 1e-3
    assert three == pytest.approx(3.0 * one, rel=1e-2)
    assert "motion" in OPTIONS
    with pytest.raises(ValueError, match="motion_scale"):
        small(motion_scale=-1.0)


def test_the_rig_option_reaches_the_face_scene():
    scene = _scene("face", {"motion": 0})
    assert not scene.moves
    with pytest.raises(UsageError):
        from dome_sim.rigs import provide
        with provide({"motoin": 1}):
            pass


def test_the_report_compares_the_measured_poses_with_the_true_ones(tmp_path):
    import json

    from scipy.spatial.transform import Rotation

    from dome_sim.demo.motion_report import motion_html, motion_rows, motion_summary
    scene = small(motion_scale=2.0)
    scene.step_times_s = {0: 0.0, 12: 1.0, 24: 2.0}
    (tmp_path / "truth").mkdir()
    (tmp_path / "truth" / "ground_truth.json").write_text(json.dumps({"subject": scene.truth()}, default=float))
    scene.write_truth_files(tmp_path / "truth")
    mo, c = scene.face.mesh.motion, np.array([1.0, -5.0, 30.0])
    probes = []
    for step, t in scene.step_times_s.items():       # the true pose, re-expressed about c
        R, tr = mo.pose(t)
        pivot = np.asarray(mo.pivot_mm)
        probes.append({"step": step, "time_s": t, "rotvec_rad": Rotation.from_matrix(R).as_rotvec().tolist(),
                       "t_mm": (R @ (c - pivot) + pivot + tr - c).tolist(), "displacement_mm": 0.0,
                       "residual": 0.01, "points": 100})
    run = tmp_path / "run"
    run.mkdir()
    (run / "motion.json").write_text(json.dumps({"status": "compensated", "text": "moved", "centre_mm": c.tolist(),
                                                 "probes": probes}))
    _, rows = motion_rows(tmp_path, run)
    s = motion_summary(rows)
    # the true pose written as a measurement: the comparison must find no error (float rounding)
    assert s["pose_error_mm"] < 1e-9 and s["true_peak_mm"] > 0.1
    assert "Head motion" in motion_html(tmp_path, run)
