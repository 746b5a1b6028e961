"""Texture, colour and BRDF transfer between face models (Weyrich 2006, Sec. 8)."""

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from skin_model.edit.face_edit import EditRequest, edit_face
from skin_model.edit.parameter_transfer import region_histograms, transfer_maps
from skin_model.edit.texture_transfer import texture_statistics, transfer_texture
from skin_model.model.face_model import FaceModel
from skin_model.model.modulation import SubsurfaceParameters

N = 256


def _albedo(seed, freckle_density, n=N):
    """Skin-like albedo: smooth colour variation plus dark freckles of ~2 px radius."""
    g = np.random.default_rng(seed)
    low = np.stack([gaussian_filter(g.standard_normal((n, n)), 8) for _ in range(3)], -1) * 8
    spots = np.clip(gaussian_filter((g.random((n, n)) < freckle_density).astype(float), 1.5)
                    * 12, 0, 1)
    base = np.array([0.62, 0.45, 0.36]) * (1 + 0.08 * low)
    return (base * (1 - np.array([0.35, 0.45, 0.5]) * spots[..., None])).astype(np.float32)


def _dark_fraction(a):
    lum = a.mean(axis=2)
    return float((lum < 0.8 * np.median(lum)).mean())


def test_the_histogram_vector_has_the_papers_23808_elements():
    assert texture_statistics(_albedo(1, 0.002)).vector().shape == (256 * 31 * 3,)


def test_texture_transfer_brings_freckles_and_the_pyramid_histograms_of_the_target():
    src, tgt = _albedo(2, 0.0005), _albedo(3, 0.01)
    out = transfer_texture(src, tgt, rng=np.random.default_rng(0))
    # The matched statistics: the distance must fall several-fold (measured ~8x at this size);
    # 4x leaves room for the seed while failing any transfer that does not match the bands.
    assert out.distance_after < out.distance_before / 4
    # And what a viewer sees: the fraction of dark (freckled) texels becomes the target's,
    # within a quarter of it (the target's own freckle count varies by ~10 % between seeds).
    assert _dark_fraction(out.albedo) == pytest.approx(_dark_fraction(tgt), rel=0.25)
    assert _dark_fraction(src) < 0.3 * _dark_fraction(tgt)


def test_a_region_restricted_transfer_leaves_the_rest_untouched_and_nan_stays_nan():
    src, tgt = _albedo(4, 0.0005), _albedo(5, 0.01)
    src[:8, :8] = np.nan
    mask = np.zeros((N, N), bool)
    mask[64:192, 64:192] = True
    out = transfer_texture(src, tgt, source_mask=mask, rng=np.random.default_rng(1)).albedo
    np.testing.assert_array_equal(out[~mask], src[~mask])
    assert not np.array_equal(out[mask], src[mask])
    assert np.isnan(out[:8, :8]).all()


def _model(albedo, rho, m, alpha_avg=(0.5, 0.4, 0.3)):
    shape = albedo.shape[:2]
    n = np.zeros(shape + (3,), np.float32)
    n[..., 2] = 1.0
    sub = SubsurfaceParameters(np.array([0.03, 0.1, 0.2]), np.array([1.1, 1.0, 0.9]),
                               np.array([0.55, 0.98, 1.55]), np.array(alpha_avg))
    return FaceModel(albedo=albedo, normal=n, micro_normal=n, brdf={"rho_s": rho, "m": m},
                     brdf_model="torrance_sparrow", subsurface=sub,
                     provenance={"subject": "S0001"})


def test_brdf_transfer_moves_each_region_to_the_other_faces_distribution():
    rng = np.random.default_rng(6)
    regions = np.zeros((N, N), np.int32)
    regions[:, N // 2:] = 1
    rho_a = rng.normal(0.10, 0.02, (N, N)).astype(np.float32)
    m_a = rng.normal(0.30, 0.05, (N, N)).astype(np.float32)
    rho_b = np.where(regions == 0, rng.normal(0.20, 0.01, (N, N)),
                     rng.normal(0.05, 0.01, (N, N))).astype(np.float32)
    target = region_histograms({"rho_s": rho_b}, regions)
    out = transfer_maps({"rho_s": rho_a, "m": m_a}, target, 1.0, regions)
    # Matched per region: medians within a bin (range ~0.09 / 256) plus sampling noise.
    for r, want in ((0, 0.20), (1, 0.05)):
        assert np.median(out["rho_s"][regions == r]) == pytest.approx(want, abs=2e-3)
    np.testing.assert_array_equal(out["m"], m_a)          # a map the target lacks is kept
    half = transfer_maps({"rho_s": rho_a}, target, 0.5, regions)["rho_s"]
    assert np.median(half[regions == 0]) == pytest.approx(0.15, abs=2e-3)


def test_editing_a_face_keeps_its_translucency_and_records_the_edit():
    a = _model(_albedo(7, 0.0005), np.full((N, N), 0.1, np.float32),
               np.full((N, N), 0.3, np.float32))
    b = _model(_albedo(8, 0.01), np.full((N, N), 0.2, np.float32),
               np.full((N, N), 0.25, np.float32), alpha_avg=(0.6, 0.5, 0.4))
    out, report = edit_face(a, b, EditRequest(texture=True, brdf=True))
    assert out.subsurface == a.subsurface                 # Weyrich 2006, Sec. 8
    np.testing.assert_allclose(out.modulation, out.albedo / a.subsurface.alpha_avg, rtol=1e-6)
    assert report.texture_distance_after < report.texture_distance_before
    assert np.median(out.brdf["rho_s"]) == pytest.approx(0.2, abs=1e-3)
    assert out.provenance["edit"]["texture"] and out.provenance["subject"] == "S0001"
    with pytest.raises(ValueError, match="at least one"):
        EditRequest()
    with pytest.raises(ValueError, match="region map"):
        edit_face(a, b, EditRequest(brdf=True, regions=(1,)))
