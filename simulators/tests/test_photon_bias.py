"""The better profile model's sigma_tr bias against Monte Carlo truth."""

import numpy as np

from dome_sim.photon import simulate_pencil_beam
from skin_model.subsurface import SIGMA_TR_AVG, fit_profile, scattering_from_albedo, sigma_tr


def test_beam_diffusion_sigma_tr_bias_under_5_percent():
    # Skin green channel at the paper's sigma_tr_avg and alpha_avg = 0.42,
    # isotropic scattering. 300k photons cost ~1 s on 2 cores and are cached
    # under ~/.cache/facedome/photon, so reruns are free.
    st = SIGMA_TR_AVG[1]
    sigma_a, sigma_s_prime = scattering_from_albedo(0.42, st)
    p = simulate_pencil_beam(sigma_a, sigma_s_prime, g=0.0, n_photons=300_000, rng=0,
                             r_max_mm=12 / st, n_bins=240)
    keep = p.r_mm < 8 / st
    fits = {
        m: fit_profile(p.r_mm[keep], p.rd_mm2[keep], model=m, sigma=p.rd_std_mm2[keep])
        for m in ("dipole", "pbd")
    }
    truth = sigma_tr(sigma_a, sigma_s_prime)
    bias = {m: f.sigma_tr / truth - 1 for m, f in fits.items()}
    # MC noise moves the fitted sigma_tr by ~0.3% at this photon count (the
    # fit's own sigma_tr_std, checked below), so 5% is the model's systematic
    # budget with >10 standard errors to spare; the measured bias is ~0.1%
    # (docs/subsurface.md).
    assert fits["pbd"] and fits["pbd"].sigma_tr_std / truth < 0.005
    assert abs(bias["pbd"]) < 0.05
    # The classic dipole is several times worse on the same data (~ -4%).
    assert abs(bias["dipole"]) > 2 * abs(bias["pbd"])
    assert np.all(fits["pbd"].excluded[p.r_mm[keep] < 0.3])
