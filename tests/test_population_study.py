"""The population study on a handful of subjects: measured, processed, analysed, compared.

The 149-subject run is ``bench/population_study.py`` at its defaults (its figures are
in docs/statistics.md); this runs the same code on six subjects with fewer photons.
"""

import importlib.util
import json
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow
SCRIPT = Path(__file__).resolve().parents[1] / "bench" / "population_study.py"


def _study():
    spec = importlib.util.spec_from_file_location("population_study", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_six_subjects_come_back_with_their_regional_means_and_translucency(tmp_path, capsys):
    out = _study().main(["--out", str(tmp_path), "--subjects", "6", "--lumitexels", "30",
                         "--bootstrap", "50", "--photons", "20000", "--json"])
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["subjects"] == 6
    assert out["subjects"] == 6 and Path(out["database"], "subjects.jsonl").exists()
    # The regional means of the fits against the drawn truth, in units of their sampling
    # error over six subjects: the fit's own error (about 0.5 % of a region's value at 30
    # lumitexels of 300 samples and 3 % noise) is far inside it, so |z| < 2 everywhere.
    assert out["regions_within_2se"] == out["regions_total"] == 20, out["regions"]
    # sigma_tr at forehead and cheek (the sites of sigma_tr_avg) from Monte Carlo profiles at
    # g = 0.9 fitted by the better model: its bias on skin is up to -9 % in red
    # (docs/subsurface.md), so within 15 % of the truth.  The neck is left out, as the paper
    # leaves it out of the average: its Table 1 variance (sd 0.6 / mm in green) puts some
    # subjects' profiles below the Monte Carlo's noise within the fibers' reach.
    for site in ("forehead", "cheek"):
        want, got = out["sigma_tr_sites_true"][site], out["sigma_tr_sites_recovered"][site]
        for g, w in zip(got, want):
            assert g == pytest.approx(w, rel=0.15), (site, got, want)
    assert sum(v["M"] + v["F"] for v in out["table2"].values()) == 6
