"""The Mitsuba 3 export: its BSDF against Weyrich 2006's terms, and Mitsuba as the judge of ``dome render``.

The judge renders the exported scene with Mitsuba (ray-traced visibility
and shadows, its own plugins and texture look-ups) and compares with
``skin_model.render.render_face`` of the same package, camera and LED, with
the subsurface pass off on both sides (the export's diffuse term is Eq. 10's
local one): code that shares nothing with the renderer but the package.
"""

import dataclasses

import numpy as np
import pytest

mi = pytest.importorskip("mitsuba")

from skin_model.bench.render import CAMERA, example_camera, example_lights, synthetic_head  # noqa: E402
from skin_model.brdf.fresnel import fresnel_transmittance  # noqa: E402
from skin_model.brdf.torrance_sparrow import torrance_sparrow  # noqa: E402
from skin_model.export.judge import judge_view  # noqa: E402
from skin_model.export.mitsuba_scene import _surface_bsdf, use_mitsuba  # noqa: E402
from skin_model.export.tangent_space import tangent_space_map  # noqa: E402

ETA = 1.38


def _eval_surface(alpha, rho_s, m, wi, wo):
    """Mitsuba's value of the exported BSDF (flat textures, no normal maps) at one pair of directions."""
    mi = use_mitsuba()
    f_dr = float(mi.fresnel_diffuse_reflectance(1.0 / ETA))
    # constant bitmaps, as the export's textures (Mitsuba's "rgb" reflectance refuses values above 1)
    rgb = lambda v: {"type": "bitmap", "raw": True,  # noqa: E731
                     "bitmap": mi.Bitmap(np.full((2, 2, 3), v, np.float32))}
    bsdf = _surface_bsdf(ETA)
    bsdf["diffuse"] = bsdf["diffuse"]["bsdf"] | {"diffuse_reflectance": rgb(2 * ETA ** 2 * (1 - f_dr) * alpha)}
    bsdf["lobe"] = bsdf["lobe"]["bsdf"] | {"alpha": float(m), "specular_reflectance": rgb(8 * rho_s)}
    b = mi.load_dict(bsdf)
    si = mi.SurfaceInteraction3f()
    si.sh_frame = mi.Frame3f(mi.Normal3f(0, 0, 1))
    si.wi = mi.Vector3f(*wi)
    return float(np.array(b.eval(mi.BSDFContext(), si, mi.Vector3f(*wo)))[0]) / wo[2]   # eval carries cos_o


def test_exported_bsdf_is_eq10_plus_eq12_away_from_grazing():
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(300):
        theta, phi = np.radians(rng.uniform(0, 65, 2)), rng.uniform(0, 2 * np.pi, 2)   # within 65 deg
        wi, wo = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], 1)
        alpha, rho_s, m = rng.uniform(0.2, 0.9), rng.uniform(0.02, 0.4), rng.uniform(0.1, 0.6)
        # Weyrich 2006, Eq. 10 (local diffuse) + Eq. 12 (Torrance-Sparrow), the project's implementation
        want = (alpha / np.pi * fresnel_transmittance(wi[2], ETA) * fresnel_transmittance(wo[2], ETA)
                + torrance_sparrow([0, 0, 1], wi, wo, rho_s, m, ETA))
        worst = max(worst, abs(_eval_surface(alpha, rho_s, m, wi, wo) / want - 1))
    # Only G differs (Smith against the V-cavity): measured at most 3.3e-3 of the total within 65 deg
    # (float32 alone gives ~1e-6); a missing Ft, the factor 4 or Fresnel at the wrong angle give > 5 %
    assert worst < 5e-3


def test_tangent_space_map_round_trips_through_the_frame():
    model = synthetic_head(40, 64)
    ts = tangent_space_map(model.normal, model.mesh, "triangle")
    assert np.allclose(np.linalg.norm(ts, axis=-1), 1, atol=1e-5)
    # the smooth normal map is the interpolated vertex normal, so it is (0, 0, 1) up to the map's bilinear bake
    assert np.median(ts[..., 2]) > 0.9999


@pytest.fixture(scope="module")
def head():
    return synthetic_head(120, 256), {CAMERA: example_camera(256)}, example_lights()


@pytest.mark.parametrize("led", [1, 3])
def test_mitsuba_judges_dome_render_surface_terms(head, led, tmp_path):
    model, cams, lights = head
    j = judge_view(model, cams, lights, CAMERA, led, tmp_path / "face", width=128, spp=16)
    assert j.inner.sum() > 2500
    # Tolerances.  The LED beam falls by up to 1.6 % toward the face's edges, the export's point
    # emitter does not (export.json: beam_spread); Mitsuba averages each pixel's footprint (16 spp, box filter)
    # where dome render samples its centre, over a freckled albedo a texel or two across (about
    # 3 % RMS pixel to pixel, none in the mean); shadow maps against ray-traced shadows at the
    # nose.  Measured (docs/rendering.md): |bias| <= 1.5 %, rel. RMS <= 3.6 %.  A wrong Fresnel
    # factor, a lobe 4x off or a flipped uv gives a bias of 10 % or more.
    assert abs(j.bias) < 0.03
    assert j.rel_rms < 0.06
    assert j.median_abs_rel < 0.03


def test_mitsuba_judges_the_lobe_alone(head, tmp_path):
    model, cams, lights = head
    lobe_only = dataclasses.replace(model, albedo=np.zeros_like(model.albedo), modulation=None)
    j = judge_view(lobe_only, cams, lights, CAMERA, 1, tmp_path / "lobe", width=128, spp=16)
    # The Beckmann distribution, Fresnel and the factor 4 of Eq. 12 (Smith against V-cavity G is
    # < 0.4 % of the lobe here); the beam's 1.6 % as above; pixel footprints over the micro-normal
    # map (slopes 0.25, 1.5 texels) give the per-pixel scatter, not the sum.
    assert abs(j.bias) < 0.04


def test_sensor_sees_each_point_at_the_calibrations_pixel():
    """A point the calibration projects to pixel (u, v) lies on Mitsuba's ray through that pixel's centre."""
    from skin_model.export.mitsuba_scene import sensor_dict
    from skin_model.geometry.camera import PinholeCamera
    mi = use_mitsuba()
    W, H, f = 160, 120, 400.0
    K = np.array([[f, 0, 70.3], [0, f, 66.8], [0, 0, 1.0]])        # principal point well off centre
    a = np.radians(20.0)
    R = np.array([[np.cos(a), 0, -np.sin(a)], [0, -1.0, 0], [-np.sin(a), 0, -np.cos(a)]])
    R[2] = np.cross(R[0], R[1])
    cam = PinholeCamera("c", K, R, np.array([5.0, -3.0, 900.0]), W, H)
    sensor = mi.load_dict(sensor_dict(cam))
    points = np.array([[0.0, 0.0, 0.0], [40.0, -30.0, 10.0], [-60.0, 45.0, -20.0]])
    uv, _ = cam.project(points)
    for p, (u, v) in zip(points, uv):
        # Mitsuba's film coordinates run 0..1 over the pixel edges; the calibration's pixel centres are integers
        ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f((u + 0.5) / W, (v + 0.5) / H), mi.Point2f(0.5, 0.5))
        o, d = np.array(ray.o), np.array(ray.d)
        off = (p - o) - np.dot(p - o, d) * d
        assert np.linalg.norm(off) < 1e-3 * np.linalg.norm(p - o)   # float32 rays: ~1e-6 relative
