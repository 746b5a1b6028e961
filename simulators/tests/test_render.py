"""The simulator's radiometry against closed forms it does not itself use."""

import math

import numpy as np

from dome_sim.brdf_truth import fresnel_dielectric, skin_brdf
from dome_sim.render.radiance import camera_rays, render_led
from dome_sim.render.scenes import FluorilonTarget, SphereSubject, icosphere
from dome_sim.leds import LedModel
from dome_sim.rig import CameraSpec, LedSpec, Rig


def test_fresnel_at_normal_incidence_and_grazing():
    eta = 1.38
    assert math.isclose(fresnel_dielectric(np.array(1.0), eta), ((eta - 1) / (eta + 1)) ** 2, rel_tol=1e-12)
    assert math.isclose(fresnel_dielectric(np.array(0.0), eta), 1.0, rel_tol=1e-12)


def test_lambertian_target_radiance_is_rho_over_pi_times_irradiance():
    cam = CameraSpec("c", 0, (0.0, 0.0, 1000.0), (0.0, 0.0, 0.0), 800.0, 33, 33, gain=1.0)
    led = LedSpec(0, (300.0, 0.0, 400.0), (2.0e5, 1.0e5, 5.0e4))
    leds = LedModel.from_rig(Rig(leds=[led], cameras=[cam], seed=1)).isotropic()
    img = render_led(FluorilonTarget(reflectance=0.99), cam, leds, 0)
    # centre pixel looks at the origin; LED at distance 500 mm, cos(theta_i) = 400 / 500
    expect = 0.99 / math.pi * np.array(led.intensity) * 0.8 / 500.0**2
    np.testing.assert_allclose(img[16, 16], expect, rtol=1e-9)


def test_camera_rays_pass_through_the_look_at_point():
    cam = CameraSpec("c", 0, (200.0, 100.0, 900.0), (0.0, 0.0, 0.0), 500.0, 21, 21, gain=1.0)
    origin, dirs = camera_rays(cam)
    centre = dirs[10, 10]
    expect = -origin / np.linalg.norm(origin)
    np.testing.assert_allclose(centre, expect, atol=1e-12)


def test_skin_brdf_diffuse_part_conserves_energy_for_unit_albedo():
    # white furnace bound: with albedo 1 and no specular, integral of f cos over the hemisphere
    # is (1/pi) Ft(wi) int Ft(wo) cos dwo <= 1; checked by quadrature at normal incidence.
    n = np.array([0.0, 0.0, 1.0])
    wi = n
    th = (np.arange(400) + 0.5) / 400 * (math.pi / 2)
    wo = np.stack([np.sin(th), 0 * th, np.cos(th)], -1)
    f = skin_brdf(n, wi, wo, np.ones(3), rho_s=0.0, m=0.3)[:, 0]
    total = np.sum(f * np.cos(th) * np.sin(th)) * (math.pi / 2 / 400) * 2 * math.pi
    assert 0.85 < total < 1.0    # Fresnel losses at both interfaces keep it below 1


def test_skin_brdf_is_reciprocal():
    rng = np.random.default_rng(1)
    n = np.array([0.0, 0.0, 1.0])
    a = rng.normal(size=(50, 3)); a[:, 2] = np.abs(a[:, 2]); a /= np.linalg.norm(a, axis=1)[:, None]
    b = rng.normal(size=(50, 3)); b[:, 2] = np.abs(b[:, 2]); b /= np.linalg.norm(b, axis=1)[:, None]
    f1 = skin_brdf(n, a, b, np.array([0.5, 0.4, 0.3]), 0.6, 0.35)
    f2 = skin_brdf(n, b, a, np.array([0.5, 0.4, 0.3]), 0.6, 0.35)
    np.testing.assert_allclose(f1, f2, rtol=1e-9)


def test_sphere_silhouette_and_icosphere_are_consistent():
    s = SphereSubject(radius_mm=80.0)
    cam = CameraSpec("c", 0, (0.0, 0.0, 1000.0), (0.0, 0.0, 0.0), 600.0, 161, 161, gain=1.0)
    origin, dirs = camera_rays(cam)
    hit, p, n = s.intersect(origin, dirs)
    # projected radius of a sphere seen from distance D: f * r / sqrt(D^2 - r^2)
    r_px = 600.0 * 80.0 / math.sqrt(1000.0**2 - 80.0**2)
    assert abs(hit[80].sum() - 2 * r_px) <= 2
    v, f = icosphere(3)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0)
    assert len(f) == 20 * 4**3
