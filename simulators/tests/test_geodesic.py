"""The paper's dome layout: 150 LEDs on a geodesic dome, 16 cameras, 12 fps."""

import numpy as np
import pytest

from dome_sim.geodesic import geodesic_vertices, paper_rig, select_led_directions, session_duration_s


@pytest.mark.parametrize("nu", [1, 3, 7])
def test_geodesic_sphere_has_10_nu_squared_plus_2_unit_vertices(nu):
    v = geodesic_vertices(nu)
    assert len(v) == 10 * nu * nu + 2
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-12)


def test_paper_rig_has_150_leds_16_cameras_at_full_size():
    rig = paper_rig(seed=1)
    assert [l.channel for l in rig.leds] == list(range(150))
    assert [c.trigger_line for c in rig.cameras] == list(range(16))
    assert all((c.width, c.height) == (1300, 1030) for c in rig.cameras)
    assert rig.frame_rate_hz == 12.0
    pos = np.array([l.position_mm for l in rig.leds])
    r = np.linalg.norm(pos, axis=1)
    assert np.all(np.abs(r - 1000.0) < 12.0)              # 1 m dome, mm mounting errors
    assert np.all(pos[:, 2] > -0.1 * 1000.0)              # in front of the face
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1) + np.eye(150) * 1e9
    assert d.min() > 80.0                                  # no two LEDs share a mount
    assert session_duration_s(rig) == pytest.approx(25.0)  # paper: about 25 s for both passes


def test_cameras_see_the_head_centre_near_their_image_centre():
    for cam in paper_rig(seed=2, size_px=260).cameras:             # aims err by ~8 mm (1 sigma)
        x = cam.rotation() @ (-np.asarray(cam.position_mm))
        u = cam.focal_px * x[0] / x[2] + (cam.width - 1) / 2
        v = cam.focal_px * x[1] / x[2] + (cam.height - 1) / 2
        assert abs(u - (cam.width - 1) / 2) < 0.08 * cam.width
        assert abs(v - (cam.height - 1) / 2) < 0.08 * cam.height


def test_demo_size_keeps_the_field_of_view_and_the_aspect():
    full, demo = paper_rig(seed=3), paper_rig(seed=3, size_px=325)
    for a, b in zip(full.cameras, demo.cameras):
        assert b.width == 325 and b.height == round(325 * 1030 / 1300)
        assert b.focal_px / b.width == pytest.approx(a.focal_px / a.width)
        assert b.position_mm == a.position_mm


def test_rig_is_seeded():
    a, b, c = paper_rig(seed=4, size_px=64), paper_rig(seed=4, size_px=64), paper_rig(seed=5, size_px=64)
    assert a.truth_json() == b.truth_json()
    assert a.truth_json() != c.truth_json()


def test_too_few_vertices_is_a_clear_error():
    with pytest.raises(ValueError, match="raise nu"):
        select_led_directions(150, nu=4)
