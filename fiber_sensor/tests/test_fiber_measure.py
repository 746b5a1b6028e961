"""Simulate -> measure -> recover sigma_tr, with the files of one site.

Tolerances (docs/subsurface.md, docs/fiber-sensor.md): the simulated skin
scatters forward (g = 0.9), where photon beam diffusion's own sigma_tr bias
against the Monte Carlo is 2.5-4.6% low (-4.6/-3.2/-2.5% r/g/b at the
automatic 1/sigma_t' cut; within 2% at g = 0); camera noise adds a fitted
sigma_tr_std of ~0.9/0.3/0.3%; fiber-radius errors (10 um rms) and the core
average (0.2 mm) add well under 0.5%. So PBD is held to 5% (its worst model
bias plus the 0.3% head-to-head scatter) and to 5% plus four of its own
standard errors. The classic dipole is 5-7% low here (model error, not
noise): it is reported and held only to its known band, never to the truth.
PBD with the fitter's Monte Carlo correction (pbd_mc, its own table, another
seed than the head's profiles) is within 1.5 % on held-out Monte Carlo
profiles of skin (docs/subsurface.md); with the camera noise (0.9 % in red)
and the fiber-radius errors (< 0.5 %) it is held to 3 %.
"""

import json

import numpy as np

from fiber_sensor import load_site_record, measure_site, read_profile_csv


def test_site_round_trip_recovers_sigma_tr(make_head, tmp_path):
    sim, cal = make_head(rng=0, spot_shift_px=(1.3, -2.4), spot_jitter_px=0.2)
    res = measure_site(sim.camera, sim.head, cal, tmp_path / "forehead", site="forehead",
                       subject="sub-01")
    truth = sim.truth().media.sigma_tr
    pbd, dip = res.fits["pbd"], res.fits["dipole"]
    bias_pbd, bias_dip = pbd.sigma_tr / truth - 1, dip.sigma_tr / truth - 1
    bias_mc = res.fits["pbd_mc"].sigma_tr / truth - 1
    print("sigma_tr bias pbd", np.round(100 * bias_pbd, 2), "% dipole", np.round(100 * bias_dip, 2), "%",
          "pbd_mc", np.round(100 * bias_mc, 2), "%")
    assert pbd and dip and res.fits["pbd_mc"]
    assert np.all(np.abs(bias_mc) < 0.03)
    assert np.all(np.abs(bias_pbd) < 0.05 + 4 * pbd.sigma_tr_std / truth)
    assert np.all(np.abs(bias_pbd) < 0.05)
    assert np.all((bias_dip > -0.20) & (bias_dip < 0.0))  # the dipole's known low bias
    assert np.all(np.abs(bias_dip[1:]) > 2 * np.abs(bias_pbd[1:]))

    # Files: brackets, profile.csv, fit.json; the csv round-trips exactly.
    names = sorted(p.name for p in (tmp_path / "forehead").iterdir())
    assert names == ["brackets.npz", "fit.json", "profile.csv"]
    r, rd, sd, flags = read_profile_csv(tmp_path / "forehead" / "profile.csv")
    np.testing.assert_array_equal(r, cal.radius_mm)
    np.testing.assert_array_equal(rd, res.profile.rd_mm2)
    np.testing.assert_array_equal(sd, res.profile.rd_std_mm2)
    assert set(flags.ravel()) <= {"ok", "below_floor", "saturated"}
    assert np.all(flags[:10] == "ok")
    with np.load(tmp_path / "forehead" / "brackets.npz") as z:
        assert z["frames"].shape == (23, 32, 352, 3) and z["frames"].dtype == np.uint16
    doc = json.loads((tmp_path / "forehead" / "fit.json").read_text())
    assert set(doc["fits"]) == {"dipole", "pbd", "pbd_mc"}
    rec = load_site_record(tmp_path / "forehead")
    assert rec.site == "forehead" and rec.subject == "sub-01"
    np.testing.assert_allclose(rec.sigma_tr_mm, pbd.sigma_tr, rtol=1e-15)

    # The measured profile against the core-averaged MC truth where it is precise.
    prof = sim.truth().profile
    good = res.profile.rd_std_mm2 < 0.01 * res.profile.rd_mm2
    z = (res.profile.rd_mm2 - prof.rd_mm2)[good] / res.profile.rd_std_mm2[good]
    # Radius errors (10 um) shift R by up to ~1.5% near the source: 5 sigma.
    assert good.sum() > 40 and np.median(np.abs(z)) < 5


def test_membrane_pressure_compresses_skin(make_head, tmp_path):
    # k = 1 + 0.02 (p - 5 kPa): at 7 kPa every coefficient and sigma_tr is 4% higher.
    out = {}
    for kpa in (5.0, 7.0):
        sim, cal = make_head(rng=2)
        sim.head.set_vacuum(kpa)
        res = measure_site(sim.camera, sim.head, cal, tmp_path / f"p{kpa}", site="cheek",
                           models=("pbd",))
        out[kpa] = res.fits["pbd"].sigma_tr
    np.testing.assert_allclose(out[7.0] / out[5.0], 1.04, atol=0.012)
