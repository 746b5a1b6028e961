"""The radiometric model processing applies before Eq. 8, against independent values."""

import json

import numpy as np
import pytest

from skin_model.errors import CalibrationError
from skin_model.io.calibration import LightCalibration
from skin_model.radiometry import (RADIOMETRY_FILE, RADIOMETRY_SCHEMA, CameraRadiometry, RadianceModel,
                                   RadiometrySet, read_radiometry)
from skin_model.radiometry.response import inverse_response_lut
from skin_model.radiometry.vignetting import vignetting_model

B = np.array([1.0, -2.0e-5, 1.5e-9])        # y = x - 2e-5 x^2 + 1.5e-9 x^3: ~6 % compressive at 3000 DN
BLACK, TOP, BITS = 64.0, 3900.0, 12


def test_inverse_lut_inverts_the_polynomial_against_its_roots():
    lut = inverse_response_lut(B, BLACK, TOP, BITS)
    for code in (70, 500, 1800, 3600):
        y = code - BLACK
        roots = np.roots([B[2], B[1], B[0], -y])                    # independent: the cubic's real root
        x = min(r.real for r in roots if abs(r.imag) < 1e-9 and r.real > 0)
        # the table interpolates linearly between 4096 nodes 1.15 DN apart on a curve whose
        # second derivative is < 4e-5 /DN: the interpolation error is < 1e-5 DN; 1e-3 is the bound
        assert abs(lut[code] - x) < 1e-3
    assert lut[int(BLACK) - 4] == -4.0                                 # below black: unbiased noise


def _sensor_frames(radiance, t_s, k=(-0.3, 0.05), centre=(11.0, 17.0)):
    """Raw frames (E, H, W, 3) of a linear radiance image (H, W, 3) through vignetting and the response."""
    h, w = radiance.shape[:2]
    rows, cols = np.mgrid[0:h, 0:w].astype(float)
    r2 = ((rows - centre[0]) ** 2 + (cols - centre[1]) ** 2) / (0.25 * (h * h + w * w))
    v = 1.0 + k[0] * r2 + k[1] * r2 ** 2                               # written out, not the module's function
    out = []
    for t in t_s:
        x = np.minimum(radiance * t * v[..., None], 5000.0)
        y = x + B[1] * x ** 2 + B[2] * x ** 3
        out.append(np.clip(np.rint(y + BLACK), 0, 4095).astype(np.uint16))
    return np.stack(out)


def test_camera_model_recovers_linear_radiance_through_response_and_vignetting():
    rng = np.random.default_rng(1)
    radiance = rng.uniform(2e4, 2e5, (24, 36, 3))                      # counts per second
    t_s = np.array([4e-3, 16e-3])
    frames = _sensor_frames(radiance, t_s)
    radio = CameraRadiometry(np.full(3, BLACK), B, TOP, (-0.3, 0.05), (11.0, 17.0), (24, 36))
    got = radio.hdr(frames, t_s)
    ok = np.isfinite(got)
    assert ok.mean() > 0.99
    # rounding to whole DN at >= 80 DN of signal: < 0.6 % per pixel; median far below
    assert np.median(np.abs(got[ok] / radiance[ok] - 1)) < 2e-3
    naive = CameraRadiometry.linear(BLACK, TOP, (24, 36)).hdr(frames, t_s)
    assert np.median(np.abs(naive[ok] / radiance[ok] - 1)) > 0.03    # what the model buys


def test_the_hdr_of_some_pixels_is_the_hdr_of_the_frame_at_those_pixels():
    rng = np.random.default_rng(4)
    t_s = np.array([4e-3, 16e-3])
    frames = _sensor_frames(rng.uniform(2e3, 4e5, (24, 36, 3)), t_s)       # some saturate: NaN at both
    radio = CameraRadiometry(np.full(3, BLACK), B, TOP, (-0.3, 0.05), (11.0, 17.0), (24, 36))
    pixels = rng.choice(24 * 36, 200, replace=False)
    whole = radio.hdr(frames, t_s).reshape(-1, 3)[pixels]
    np.testing.assert_array_equal(radio.hdr_pixels(frames, t_s, pixels), whole)
    assert radio.inverse_lut() is radio.inverse_lut()                       # computed once a model
    with pytest.raises(ValueError):
        radio.inverse_lut()[0] = 1.0                                         # and nobody may edit it


def test_colour_model_gives_the_albedo_through_crosstalk_and_gains():
    """L' / E' is the reflectance when both cameras mix channels and differ in gain (colour.py)."""
    rng = np.random.default_rng(2)
    albedo = np.array([0.62, 0.45, 0.36])
    i_true = np.array([1.0, 0.9, 0.7])                                  # an LED's colour
    work = np.array([1.0, 0.95, 0.8])                                   # the work light's tint
    cross = {c: np.eye(3) + rng.uniform(0.01, 0.06, (3, 3)) * (1 - np.eye(3)) for c in ("ref", "cam1")}
    gain = {"ref": 1.0, "cam1": 1.7}
    # the colour step's matrices: M rgb = s rho for rgb = g C (rho * work)  (least squares over a chart)
    chart = rng.uniform(0.05, 0.9, (24, 3))
    mats = {}
    for c in cross:
        rgb = gain[c] * (chart * work) @ cross[c].T
        mt, *_ = np.linalg.lstsq(rgb, chart, rcond=None)
        mats[c] = mt.T
    lights = LightCalibration({1: np.zeros(3)}, {1: gain["ref"] * cross["ref"] @ i_true},
                              {"ref": 1.0, "cam1": gain["cam1"] / gain["ref"]}, {})
    radios = {c: CameraRadiometry.linear(BLACK, TOP, (2, 2)) for c in cross}
    model = RadianceModel(RadiometrySet(radios, mats, "ref"), lights)
    e_common = model.lights.intensity[1]
    for c in cross:
        seen = gain[c] * cross[c] @ (albedo * i_true)                 # the camera's linear RGB of the skin
        l_common = model.matrices[c] @ seen
        np.testing.assert_allclose(l_common / e_common, albedo, rtol=1e-9)
        assert model.lights.camera_gain[c] == 1.0
    # without the colour model the red albedo of the mixing reference camera is off by > 1 %
    raw = (gain["ref"] * cross["ref"] @ (albedo * i_true)) / lights.intensity[1]
    assert abs(raw[0] / albedo[0] - 1) > 0.01


def test_the_file_round_trips_and_bad_sets_say_what_to_do(tmp_path):
    radios = {"cam00": CameraRadiometry(np.full(3, BLACK), B, TOP, (-0.3, 0.05), (11.0, 17.0), (24, 36))}
    RadiometrySet(radios, {"cam00": np.eye(3) * 1.1}, "cam00", "test").write(tmp_path)
    back = read_radiometry(tmp_path)
    np.testing.assert_allclose(back.cameras["cam00"].response_b, B)
    np.testing.assert_allclose(back.colour_matrix["cam00"], np.eye(3) * 1.1)
    np.testing.assert_allclose(back.cameras["cam00"].vignetting_map(), vignetting_model((24, 36), (11.0, 17.0),
                                                                                          (-0.3, 0.05)))
    with pytest.raises(CalibrationError, match="has no radiometry.*dome calibrate daily"):
        read_radiometry(tmp_path / "elsewhere")
    doc = json.loads((tmp_path / RADIOMETRY_FILE).read_text())
    (tmp_path / RADIOMETRY_FILE).write_text(json.dumps({**doc, "schema": "facedome.radiometry/0"}))
    with pytest.raises(CalibrationError, match=RADIOMETRY_SCHEMA):
        read_radiometry(tmp_path)
    doc["cameras"]["cam00"]["response_b"] = [float("nan")]
    (tmp_path / RADIOMETRY_FILE).write_text(json.dumps(doc))
    with pytest.raises(CalibrationError, match="non-finite"):
        read_radiometry(tmp_path)
