"""The beam polynomial: fit, misaim flag, coverage, and the lights.json round trip."""

import json

import numpy as np

from dome_calibration.beam import (MISAIM_DEG, coverage, face_region_points, fit_beam, nominal_aim,
                                   tangent_coords)
from skin_model.io.calibration import BeamSpread, LightCalibration, led_frame

LED_MM = np.array([300.0, 200.0, 900.0])


def _lobe(led_mm, points, tilt_deg=(1.0, -0.5), p=6.0, tint=(1.0, 0.95, 0.9)):
    """A cos^p lobe aimed a little off the head centre: not a polynomial."""
    aim = nominal_aim(led_mm)
    u, v = led_frame(aim)
    t = np.radians(tilt_deg)
    axis = aim + t[0] * u + t[1] * v
    axis /= np.linalg.norm(axis)
    d = points - led_mm
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d, (np.clip(d @ axis, 0, None) ** p)[:, None] * np.asarray(tint)


def test_polynomial_predicts_a_cos_p_lobe_within_a_tenth_of_a_percent_over_the_face():
    face = face_region_points(600)
    rng = np.random.default_rng(1)
    pts = face * 1.1 + rng.normal(0, 5, face.shape)          # samples spread a little beyond the face
    d, q = _lobe(LED_MM, pts)
    fit = fit_beam(LED_MM, d, q)
    df, qf = _lobe(LED_MM, face)
    err = fit.relative(df) / qf - 1
    # over +-7 deg the 4th-order term of cos^6 is p(3p-2)/24 theta^4 ~ 0.05%
    assert np.abs(err).max() < 1e-3
    assert fit.vertex_offset_deg < 2.0


def test_an_led_aimed_far_off_the_head_is_reported_misaimed():
    pts = face_region_points(600) * 1.3
    d, q = _lobe(LED_MM, pts, tilt_deg=(9.0, 0.0), p=40.0)   # a narrow beam 9 deg off
    fit = fit_beam(LED_MM, d, q)
    assert fit.vertex_offset_deg > MISAIM_DEG


def test_coverage_says_when_the_samples_miss_part_of_the_face():
    face = face_region_points(300)
    fa = np.column_stack(tangent_coords(LED_MM, face))
    assert coverage(fa * 1.2, fa) == 1.0
    half = fa[fa[:, 0] < np.median(fa[:, 0])]
    assert coverage(half, fa) < 0.6


def test_lights_json_round_trip_keeps_the_beam_and_old_files_still_read(tmp_path):
    aim = nominal_aim(LED_MM)
    u, _ = led_frame(aim)
    k = np.tile([1.0, 0.02, -0.01, -3.0, 0.1, -2.5], (3, 1))
    calib = LightCalibration({0: LED_MM}, {0: np.array([2.0, 2.0, 2.0])}, {"cam00": 1.0}, {},
                             {0: BeamSpread(aim, u, k)})
    path = tmp_path / "lights.json"
    path.write_text(json.dumps(calib.to_json()))
    back = LightCalibration.read(path)
    pts = np.array([[10.0, 20.0, 50.0], [-40.0, 0.0, 80.0]])
    n = np.tile([0.0, 0.0, 1.0], (2, 1))
    E, wi, cos_i = back.irradiance(0, pts, n)
    a, b = tangent_coords(LED_MM, pts)
    beam = k[0] @ np.array([np.ones(2), a, b, a * a, a * b, b * b])
    d2 = np.sum((LED_MM - pts) ** 2, axis=1)
    np.testing.assert_allclose(E[:, 0], 2.0 * beam * cos_i / d2, rtol=1e-12)
    doc = calib.to_json()
    del doc["leds"][0]["beam"]                      # a file from before the beam polynomial
    path.write_text(json.dumps(doc))
    E_old, _, _ = LightCalibration.read(path).irradiance(0, pts, n)
    np.testing.assert_allclose(E_old[:, 0], 2.0 * cos_i / d2, rtol=1e-12)


def test_coverage_is_the_delaunay_inside_test_of_the_same_hull():
    """The facet test against an independent method (Delaunay's find_simplex) on random clouds."""
    from scipy.spatial import Delaunay
    rng = np.random.default_rng(11)
    for n in (3, 10, 2000):
        samples = rng.normal(size=(n, 2)) * [1.0, 0.3]
        probe = rng.uniform(-2.5, 2.5, (3000, 2))
        expect = np.mean(Delaunay(samples).find_simplex(probe) >= 0)
        assert coverage(samples, probe) == expect
    line = np.stack([np.linspace(0, 1, 20), np.linspace(0, 1, 20)], axis=1)
    assert coverage(line, probe) == 0.0              # no area: covers nothing
