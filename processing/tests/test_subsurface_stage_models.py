"""The subsurface stage's choice of profile model per site (skin_model.pipeline.subsurface)."""

import json

import numpy as np

from skin_model.pipeline.subsurface import subsurface_stage


def _site(root, site, fits):
    (root / "fiber" / site).mkdir(parents=True)
    doc = {"site": site, "fits": {m: {"sigma_tr_per_mm": v, "status": [0, 0, 0]} for m, v in fits.items()}}
    (root / "fiber" / site / "fit.json").write_text(json.dumps(doc))


def test_a_site_without_pbd_mc_falls_back_to_its_pbd_and_says_so(tmp_path):
    # forehead measured before pbd_mc existed (dipole and pbd only); cheek with all three
    _site(tmp_path, "forehead", {"dipole": [0.4, 0.8, 1.2], "pbd": [0.5, 1.0, 1.5]})
    _site(tmp_path, "cheek", {"dipole": [0.5, 0.9, 1.3], "pbd": [0.6, 1.0, 1.5], "pbd_mc": [0.7, 1.2, 1.7]})
    albedo = np.array([0.6, 0.42, 0.3])
    out = subsurface_stage(tmp_path, albedo, model="pbd_mc", use="subject")
    assert out["site_models"] == {"forehead": "pbd", "cheek": "pbd_mc"}
    np.testing.assert_allclose(out["sigma_tr"], [0.6, 1.1, 1.6])  # mean of forehead pbd and cheek pbd_mc
    # any other model has no stand-in: the dipole is the dipole at both sites
    out = subsurface_stage(tmp_path, albedo, model="dipole", use="subject")
    assert out["site_models"] == {"forehead": "dipole", "cheek": "dipole"}
    np.testing.assert_allclose(out["sigma_tr"], [0.45, 0.85, 1.25])
