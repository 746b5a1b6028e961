"""Face model: Eq. 7 modulation texture, Sec. 5.4 parameters, exact file round trip."""

import numpy as np
import pytest

from skin_model.model import (
    FaceModel,
    average_albedo,
    modulated_rd,
    modulation_texture,
    read_face_model,
    subsurface_from_albedo,
    subsurface_from_fits,
    write_face_model,
)
from skin_model.subsurface import SIGMA_TR_AVG, dipole_rd, jensen_diffuse_reflectance, sigma_tr


def _model(rng, h=8, w=12):
    albedo = rng.uniform(0.2, 0.7, (h, w, 3))
    albedo[0, 0] = np.nan  # a texel the fit declined
    n = rng.normal(size=(h, w, 3))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    sub = subsurface_from_albedo(average_albedo(albedo))
    brdf = {"rho_s.R": rng.uniform(0, 1, (h, w)), "rho_s.G": rng.uniform(0, 1, (h, w)),
            "rho_s.B": rng.uniform(0, 1, (h, w)), "m": rng.uniform(0.1, 0.5, (h, w))}
    return FaceModel(albedo, n, n[::-1].copy(), brdf, "torrance_sparrow", sub,
                     {"session": "ses-1", "pipeline": "test", "sigma_tr": list(SIGMA_TR_AVG)})


def test_modulation_is_albedo_over_average_and_averages_to_one():
    rng = np.random.default_rng(0)
    albedo = rng.uniform(0.1, 0.8, (6, 7, 3))
    mask = np.ones((6, 7), bool)
    mask[:, 0] = False
    m, avg = modulation_texture(albedo, mask)
    np.testing.assert_allclose(avg, albedo[:, 1:].reshape(-1, 3).mean(0), rtol=1e-15)
    np.testing.assert_allclose(m[:, 1:], albedo[:, 1:] / avg, rtol=1e-15)
    assert np.all(np.isnan(m[:, 0]))
    np.testing.assert_allclose(np.nanmean(m.reshape(-1, 3), 0), 1.0, rtol=1e-12)
    # Weyrich 2006, Eq. 7: R_d(r) M(x) = R(r) alpha(x) / alpha_avg, with R_d = R.
    sub = subsurface_from_albedo(avg)
    r = np.array([0.5, 1.0, 3.0])
    lhs = modulated_rd(r, m[2, 3], sub)
    rhs = dipole_rd(r[:, None], sub.sigma_a, sub.sigma_s_prime) * albedo[2, 3] / avg
    np.testing.assert_allclose(lhs, rhs, rtol=1e-12)


def test_subsurface_from_albedo_reproduces_alpha_avg_and_sigma_tr():
    avg = np.array([0.6, 0.42, 0.3])
    sub = subsurface_from_albedo(avg)
    np.testing.assert_allclose(sigma_tr(sub.sigma_a, sub.sigma_s_prime), SIGMA_TR_AVG, rtol=1e-9)
    alpha_p = sub.sigma_s_prime / (sub.sigma_a + sub.sigma_s_prime)
    np.testing.assert_allclose(jensen_diffuse_reflectance(alpha_p), avg, rtol=1e-9)  # Eq. 16
    fit = subsurface_from_fits(sub.sigma_a, sub.sigma_s_prime, avg)
    assert fit.source == "measured"
    np.testing.assert_allclose(fit.sigma_tr, SIGMA_TR_AVG, rtol=1e-9)


def test_face_model_round_trip_exact(tmp_path):
    model = _model(np.random.default_rng(1))
    write_face_model(tmp_path / "face", model)
    back = read_face_model(tmp_path / "face")
    for name in ("albedo", "normal", "micro_normal", "modulation"):
        a, b = getattr(model, name), getattr(back, name)
        assert b.dtype == np.float32 and b.shape == a.shape
        np.testing.assert_array_equal(a, b)  # bitwise, NaN in the same places
    assert sorted(back.brdf) == sorted(model.brdf)
    for k in model.brdf:
        np.testing.assert_array_equal(back.brdf[k], model.brdf[k])
    for k in ("sigma_a", "sigma_s_prime", "sigma_tr", "alpha_avg"):
        np.testing.assert_array_equal(getattr(back.subsurface, k), getattr(model.subsurface, k))
    assert back.provenance == model.provenance and back.brdf_model == "torrance_sparrow"


def test_write_refuses_existing_folder_and_leaves_no_partial(tmp_path):
    model = _model(np.random.default_rng(2))
    write_face_model(tmp_path / "face", model)
    with pytest.raises(FileExistsError):
        write_face_model(tmp_path / "face", model)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["face"]


def test_bad_shapes_are_refused():
    model = _model(np.random.default_rng(3))
    with pytest.raises(ValueError, match="normal"):
        FaceModel(model.albedo, model.normal[:-1], model.micro_normal, {}, "blinn_phong",
                  model.subsurface)
