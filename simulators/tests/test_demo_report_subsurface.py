"""The demo report's fiber-site section shows every profile model against the Monte Carlo truth."""

import json

import numpy as np

from dome_sim.demo.report import _subsurface_html


def test_every_fitted_model_gets_a_row_with_its_bias(tmp_path):
    sa, ssp = np.array([0.0341, 0.113, 0.2702]), np.array([2.929, 2.714, 2.693])
    true = np.sqrt(3 * sa * (sa + ssp))  # Weyrich 2006, Eq. 15
    sites = {"forehead": {"dipole": (true * 0.95).tolist(), "pbd": (true * 0.97).tolist(),
                          "pbd_mc": (true * 1.002).tolist()}}
    sub = {"sites": sites, "model": "pbd_mc", "sigma_tr_source": "population",
           "sigma_tr_subject_forehead_cheek": true.tolist(), "sigma_tr": true.tolist(),
           "alpha_avg": [0.6, 0.42, 0.3], "sigma_a": sa.tolist(), "sigma_s_prime": ssp.tolist()}
    (tmp_path / "subsurface.json").write_text(json.dumps(sub))
    truth = {"fiber_skin": {"forehead": {"sigma_a": sa.tolist(), "sigma_s_prime": ssp.tolist()}}}
    html = _subsurface_html(tmp_path, truth)
    for model, bias in (("dipole", "-5.0%"), ("pbd", "-3.0%"), ("pbd_mc", "+0.2%")):
        row = next(line for line in html.split("<tr>") if f"<td>{model}</td>" in line)
        assert row.count(bias) == 3, (model, row)
    assert "pbd_mc" in html.split("<table>")[0]  # the text says what pbd_mc is
