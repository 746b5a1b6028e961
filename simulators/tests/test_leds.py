"""LED beam spread, colour and drift: the truth the daily calibration must find."""

import json

import numpy as np
import pytest

from dome_sim.geodesic import paper_rig
from dome_sim.leds import LedModel


@pytest.fixture(scope="module")
def leds():
    return LedModel.from_rig(paper_rig(seed=7, size_px=64))


def _cone(aim, half_angle_deg, n=25):
    """Unit directions (n*n, 3) within a cone around ``aim``, and their tangent coordinates (x, y)."""
    ref = np.array([0.0, 1.0, 0.0])
    u = np.cross(ref, aim)
    u /= np.linalg.norm(u)
    v = np.cross(aim, u)
    t = np.tan(np.radians(half_angle_deg))
    x, y = np.meshgrid(np.linspace(-t, t, n), np.linspace(-t, t, n))
    d = aim + x.reshape(-1, 1) * u + y.reshape(-1, 1) * v
    return d / np.linalg.norm(d, axis=1, keepdims=True), x.ravel(), y.ravel()


def test_on_axis_intensity_is_the_rig_radiance(leds):
    rig = paper_rig(seed=7, size_px=64)
    for c in (0, 75, 149):
        got = leds.intensity(c, leds.aim[c][None])[0]
        np.testing.assert_allclose(got, rig.led(c).intensity, rtol=1e-12)


def test_beam_falls_off_away_from_the_axis_and_is_zero_behind(leds):
    d, x, y = _cone(leds.aim[10], 30.0)
    f = leds.falloff(10, d)
    r = np.hypot(x, y)
    assert f[np.argmin(r)] == pytest.approx(1.0, abs=1e-3)
    assert f[np.argmax(r)] < 0.9
    assert leds.falloff(10, -leds.aim[10][None])[0] == 0.0


def test_beam_is_smooth_but_not_a_second_degree_polynomial(leds):
    # the calibration models the beam by a bi-variate 2nd-degree polynomial (Weyrich 2006, Sec. 5):
    # over the +-10 degree cone that the head (+-150 mm at 1 m) subtends it must fit well, not exactly.
    for c in (3, 77, 140):
        d, x, y = _cone(leds.aim[c], 10.0)
        f = leds.falloff(c, d)
        A = np.stack([np.ones_like(x), x, y, x * x, x * y, y * y], axis=1)
        coef, *_ = np.linalg.lstsq(A, f, rcond=None)
        rel = np.max(np.abs(A @ coef - f)) / f.max()
        assert 1e-5 < rel < 0.02


def test_drift_is_one_on_day_zero_and_slow(leds):
    days = np.arange(0, 60)
    for c in (0, 42):
        drift = np.array([leds.drift(c, d) for d in days])
        assert drift[0] == 1.0
        assert np.max(np.abs(np.diff(drift))) < 0.002
        assert np.all(np.abs(drift - 1) < 0.03)


def test_one_led_can_be_dimmed_by_five_percent_from_a_given_day(leds):
    dim = leds.with_dimmed(37, 0.95, from_day=10)
    assert dim.drift(37, 9) == pytest.approx(leds.drift(37, 9))
    assert dim.drift(37, 10) == pytest.approx(0.95 * leds.drift(37, 10))
    assert dim.drift(36, 10) == leds.drift(36, 10)
    with pytest.raises(ValueError, match="not in 0..149"):
        leds.with_dimmed(150)


def test_towards_points_matches_inverse_square_geometry(leds):
    pts = np.array([[0.0, 0.0, 0.0], [30.0, -20.0, 60.0]])
    intensity, wi, d2 = leds.towards(5, pts)
    to = leds.position_mm[5] - pts
    np.testing.assert_allclose(d2, np.sum(to * to, axis=1))
    np.testing.assert_allclose(intensity, leds.intensity(5, -wi))


def test_isotropic_copy_and_truth_export(leds, tmp_path):
    d, _, _ = _cone(leds.aim[2], 20.0, 5)
    np.testing.assert_allclose(leds.isotropic().falloff(2, d), 1.0)
    leds.with_dimmed(37).save_truth(tmp_path / "leds.json", day=3)
    truth = json.loads((tmp_path / "leds.json").read_text())
    assert len(truth["leds"]) == 150 and truth["dimmed"]["37"]["factor"] == 0.95
    assert truth["leds"][37]["drift"] == pytest.approx(0.95 * leds.drift(37, 3))


def test_plane_irradiance_is_towards_times_lamberts_cosine(leds):
    """The compiled pass against the NumPy path it replaces, on a plane seen from both sides."""
    rng = np.random.default_rng(2)
    normal = np.array([0.2, -0.1, 1.0]) / np.linalg.norm([0.2, -0.1, 1.0])
    pts = rng.uniform(-150, 150, (5000, 3)) * [1, 1, 0.1]
    for channel in (0, 5, leds.n_leds - 1):
        intensity, wi, d2 = leds.towards(channel, pts, day=3.0)
        expect = intensity * (np.clip(wi @ normal, 0.0, None) / d2)[:, None]
        np.testing.assert_allclose(leds.plane_irradiance(channel, pts, normal, day=3.0), expect,
                                   rtol=1e-12, atol=1e-300)
        assert np.any(expect > 0)                     # the LED lights part of the plane


def test_falloff_is_the_documented_formula_in_the_exported_frame(leds, tmp_path):
    """cos(theta)^p (1 + a_u sin(theta) cos(phi) + a_v sin(theta) sin(phi)) from the truth file's
    own parameters and frame, written here in angles: the compiled beam every scene uses."""
    leds.save_truth(tmp_path / "leds.json")
    truth = json.loads((tmp_path / "leds.json").read_text())["leds"]
    for c in (0, 64, 149):
        t = truth[c]
        aim, u, v = (np.asarray(t[k]) for k in ("aim", "u", "v"))
        assert abs(u @ aim) < 1e-12 and abs(v @ aim) < 1e-12 and np.allclose(np.cross(u, v), aim)
        theta, phi = np.meshgrid(np.radians(np.linspace(0.0, 80.0, 9)), np.linspace(0.0, 2 * np.pi, 13))
        d = (np.sin(theta) * np.cos(phi))[..., None] * u + (np.sin(theta) * np.sin(phi))[..., None] * v \
            + np.cos(theta)[..., None] * aim
        a_u, a_v = t["asymmetry"]
        expect = np.cos(theta) ** t["exponent"] * (1 + a_u * np.sin(theta) * np.cos(phi)
                                                   + a_v * np.sin(theta) * np.sin(phi))
        np.testing.assert_allclose(leds.falloff(c, d.reshape(-1, 3)), expect.ravel(), rtol=1e-12, atol=1e-15)
