"""The renderer at the extremes: grazing light and view, m from 0.01 to 2, Blinn-Phong exponent 10,000,
all-black albedo, float32 maps.  Every pixel must be finite and non-negative, and nothing silently wrong."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from skin_model.render import render_face
from skin_model.render.lights import DistantLight

_spec = importlib.util.spec_from_file_location("render_plane", Path(__file__).with_name("render_plane.py"))
rp = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(rp)


def _grazing_light(deg):
    t = np.radians(deg)
    return DistantLight(np.array([np.sin(t), 0.0, np.cos(t)]), np.array([1.0, 1.0, 1.0]))


def _finite(r):
    for a in (r.image, r.diffuse, r.specular):
        assert np.all(np.isfinite(a)) and np.all(a >= 0.0)


@pytest.mark.parametrize("m", [0.01, 0.1, 2.0])
@pytest.mark.parametrize("deg", [0.0, 89.0, 89.99])
def test_torrance_sparrow_at_grazing_light_and_any_roughness(m, deg):
    model = rp.plane_model(rho_s=0.3, m=m, size=64)
    cam = rp.look_at_camera((0.0, 0.0, 400.0), size=24)
    r = render_face(model, rp.scene(cam, [_grazing_light(deg)], subsurface=True, subsurface_samples=4))
    _finite(r)
    if deg == 89.99:
        # cos(89.99 deg) = 1.7e-4: the diffuse light is that small, never larger than at normal incidence
        ref = render_face(model, rp.scene(cam, [_grazing_light(0.0)], subsurface=False))
        assert r.diffuse.max() <= 2e-4 * ref.diffuse.max()


def test_grazing_view_at_89_99_degrees():
    model = rp.plane_model(rho_s=0.3, m=0.01, size=64)
    t = np.radians(89.99)
    cam = rp.look_at_camera((400.0 * np.sin(t), 0.0, 400.0 * np.cos(t)), size=24, focal=400.0)
    r = render_face(model, rp.scene(cam, [_grazing_light(89.99)], subsurface=True, subsurface_samples=4))
    _finite(r)
    # edge-on, the 80 mm plane still covers a row of pixels, and they are lit: light and view at 89.99 deg
    # on the same side (no mirror direction, so no specular at m = 0.01), a diffuse of the albedo's colour
    assert r.covered.any() and not r.covered.all()
    assert np.all(r.image[~r.covered] == 0.0) and np.all(r.specular == 0.0)
    seen = r.diffuse[r.covered]
    assert np.all(seen > 0.0)
    # the albedo (0.5, 0.4, 0.3) scales every path of the diffuse term alike; 1e-4: float32 output
    np.testing.assert_allclose(seen / seen[:, 1:2], np.broadcast_to([1.25, 1.0, 0.75], seen.shape), rtol=1e-4)


@pytest.mark.parametrize("exponent", [1.0, 1000.0, 10000.0])
def test_blinn_phong_exponents_to_ten_thousand(exponent):
    model = rp.plane_model(rho_s=0.3, exponent=exponent, size=64)
    cam = rp.look_at_camera((0.0, 100.0, 400.0), size=33)
    r = render_face(model, rp.scene(cam, [rp.led((0.0, -100.0, 400.0))], brdf="bp", subsurface=False))
    _finite(r)
    # the peak (N.H = 1 at the centre pixel) is rho_s (n + 2) / (2 pi) E, however large n is
    d2 = 100.0 ** 2 + 400.0 ** 2
    np.testing.assert_allclose(r.specular[16, 16, 0], 0.3 * (exponent + 2) / (2 * np.pi) * 1e6 * 400 / d2 ** 1.5,
                               rtol=1e-5)


def test_all_black_albedo_renders_zero_diffuse_and_finite_subsurface():
    model = rp.plane_model(albedo=(0.0, 0.0, 0.0), rho_s=0.0, size=64)
    cam = rp.look_at_camera((0.0, 0.0, 400.0), size=24)
    r = render_face(model, rp.scene(cam, [rp.led((50.0, 0.0, 300.0))], subsurface=True, subsurface_samples=8))
    _finite(r)
    assert r.image.max() == 0.0


def test_render_is_float32_and_deterministic():
    model = rp.plane_model(rho_s=0.2, m=0.2, size=64)
    cam = rp.look_at_camera((0.0, 30.0, 400.0), size=24)
    s = rp.scene(cam, [rp.led((0.0, -30.0, 400.0))], subsurface=True, subsurface_samples=8)
    a = render_face(model, s).image
    # the package is float32 on disk; the renderer computes in float64 and returns float32
    assert a.dtype == np.float32
    b = render_face(model, s.with_(subsurface_samples=8)).image
    np.testing.assert_array_equal(a, b)                     # deterministic: no hidden randomness


def test_bad_scene_options_are_refused():
    cam = rp.look_at_camera((0.0, 0.0, 400.0), size=8)
    with pytest.raises(ValueError, match="brdf must be one of"):
        rp.scene(cam, [rp.led((0, 0, 400.0))], brdf="phong")
    with pytest.raises(ValueError, match="subsurface_samples"):
        rp.scene(cam, [rp.led((0, 0, 400.0))], subsurface_samples=0)
    with pytest.raises(ValueError, match="shadows"):
        rp.scene(cam, [rp.led((0, 0, 400.0))], shadows="maybe")
