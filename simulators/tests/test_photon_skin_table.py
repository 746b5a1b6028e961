"""PBD and the dipole on Monte Carlo profiles of Jensen's skins at g = 0.9.

The profiles are the committed table of dome_sim.photon.skin_table (200 k
photons per channel, seed 0; the command is in its docstring), checked here
against a fresh independent run.  The fitted sigma_tr's own error from the
Monte Carlo noise is 0.2-0.6 % (bias_study --jensen), so 5 % is the issue's
bar with an order of magnitude to spare for noise.  The red channels, with
the lowest absorption, are 7-9 % low: photon beam diffusion's source (the
similarity relation, sigma_s' exp(-sigma_t' t)) misplaces a forward-
scattering beam; at g = 0 the same fit is within 2.2 % (docs/subsurface.md).
Their test pins that known bias between -12 % and -5 %, so that a better
model shows as a failure to update the docs, not as silence.
"""

import numpy as np
import pytest

from dome_sim.photon import simulate_pencil_beam
from dome_sim.photon.skin_table import ETA, G_SKIN, JENSEN_SKIN, N_BINS, R_MAX_MM, load_skin_profiles
from skin_model.subsurface import fit_profile, sigma_tr

PROFILES = load_skin_profiles()
FIBERS = (PROFILES.r_mm >= 1.0) & (PROFILES.r_mm <= 8.0)  # the fiber range of the issue


def _fit(k, model="pbd"):
    p = PROFILES
    return fit_profile(p.r_mm[FIBERS], p.rd_mm2[k, FIBERS], model=model, eta=p.eta,
                       sigma=p.rd_std_mm2[k, FIBERS], r_min_mm=1.0)


def test_the_table_holds_jensens_skins_at_g_09():
    assert PROFILES.g == G_SKIN == 0.9 and PROFILES.eta == ETA == 1.38
    assert PROFILES.names == [f"{s}-{c}" for s in JENSEN_SKIN for c in "rgb"]
    i = PROFILES.names.index("skin2-r")
    assert (PROFILES.sigma_a[i], PROFILES.sigma_s_prime[i]) == (0.013, 1.09)


def test_the_table_is_the_monte_carlo(tmp_path):
    # skin1-b (the cheapest, ~170 events per photon) traced afresh with another seed:
    # exitance in 1-2, 2-4, 4-8 mm bands within 4 combined standard errors.
    k = PROFILES.names.index("skin1-b")
    fresh = simulate_pencil_beam(PROFILES.sigma_a[k], PROFILES.sigma_s_prime[k] / (1 - G_SKIN), g=G_SKIN,
                                 eta=ETA, n_photons=20_000, rng=11, r_max_mm=R_MAX_MM, n_bins=N_BINS,
                                 cache_dir=tmp_path)
    area = np.diff(np.pi * fresh.r_edges_mm**2)
    for lo, hi in ((1, 2), (2, 4), (4, 8)):
        b = (PROFILES.r_mm >= lo) & (PROFILES.r_mm < hi)
        t, f = np.sum(PROFILES.rd_mm2[k, b] * area[b]), np.sum(fresh.rd_mm2[b] * area[b])
        se = np.hypot(np.sqrt(np.sum((PROFILES.rd_std_mm2[k, b] * area[b]) ** 2)),
                      np.sqrt(np.sum((fresh.rd_std_mm2[b] * area[b]) ** 2)))
        assert abs(t - f) < 4 * se, (lo, hi, t, f, se)


@pytest.mark.parametrize("name", ["skin1-g", "skin1-b", "skin2-g", "skin2-b"])
def test_pbd_sigma_tr_within_5_percent(name):
    k = PROFILES.names.index(name)
    f = _fit(k)
    bias = f.sigma_tr / sigma_tr(PROFILES.sigma_a[k], PROFILES.sigma_s_prime[k]) - 1
    assert f and abs(bias) < 0.05, bias


@pytest.mark.parametrize("name", ["skin1-r", "skin2-r"])
def test_pbd_known_low_bias_at_low_absorption(name):
    k = PROFILES.names.index(name)
    f = _fit(k)
    bias = f.sigma_tr / sigma_tr(PROFILES.sigma_a[k], PROFILES.sigma_s_prime[k]) - 1
    assert f and -0.12 < bias < -0.05, bias


def test_pbd_beats_the_dipole_on_every_channel():
    # At g = 0.9 the classic dipole is 6-33 % low on these profiles.
    for k, name in enumerate(PROFILES.names):
        t = sigma_tr(PROFILES.sigma_a[k], PROFILES.sigma_s_prime[k])
        assert abs(_fit(k).sigma_tr / t - 1) < abs(_fit(k, "dipole").sigma_tr / t - 1), name
