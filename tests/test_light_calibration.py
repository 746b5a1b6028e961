"""Simulate-fit-recover: LED radiance and camera gains from a rendered Fluorilon target."""

import numpy as np
import pytest

from dome_calibration.lights import LightFitError, fit_lights
from dome_calibration.targets import PlanarTarget
from dome_sim.leds import LedModel
from dome_sim.render.radiance import render_led
from dome_sim.render.scenes import FluorilonTarget
from dome_sim.rig import demo_rig
from skin_model.geometry.camera import PinholeCamera


def _setup(n_leds=8):
    rig = demo_rig(n_leds=n_leds, n_cameras=3, size_px=64)
    cams = {c.name: PinholeCamera.from_json(c.geometry_json()) for c in rig.cameras}
    hdr = {}
    leds = LedModel.from_rig(rig).isotropic()          # isotropic LEDs: the beam polynomial is 1
    for spec in rig.cameras:
        for led in rig.leds:
            hdr[(spec.name, led.channel)] = spec.gain * render_led(FluorilonTarget(), spec, leds, led.channel)
    positions = {l.channel: np.asarray(l.position_mm) for l in rig.leds}
    return rig, cams, hdr, positions


def test_led_intensity_and_relative_gains_are_recovered_exactly_without_noise():
    rig, cams, hdr, positions = _setup()
    calib, report = fit_lights(hdr, cams, positions, PlanarTarget(), reference_camera="cam00")
    g0 = rig.cameras[0].gain
    for led in rig.leds:
        # noiseless, and the target model is the renderer's: only float rounding remains
        np.testing.assert_allclose(calib.intensity[led.channel], g0 * np.asarray(led.intensity), rtol=1e-9)
    for spec in rig.cameras:
        assert calib.camera_gain[spec.name] == pytest.approx(spec.gain / g0, rel=1e-9)
    assert not report.flagged


def test_a_dead_led_is_flagged_not_fitted():
    # a dark LED must not poison the camera gains or get an intensity of zero
    rig, cams, hdr, positions = _setup()
    for spec in rig.cameras:
        hdr[(spec.name, 3)] = np.zeros_like(hdr[(spec.name, 3)])
    calib, report = fit_lights(hdr, cams, positions, PlanarTarget(), reference_camera="cam00")
    assert any(led == 3 and "dead" in why for led, why in report.flagged)
    assert 3 not in calib.intensity
    assert all(np.isfinite(g) for g in calib.camera_gain.values())


def test_a_target_out_of_view_stops_the_fit_with_a_reason():
    rig, cams, hdr, positions = _setup()
    far = PlanarTarget(center_mm=(5000.0, 0.0, 0.0))
    with pytest.raises(LightFitError, match="did not see the target"):
        fit_lights(hdr, cams, positions, far, reference_camera="cam00")
