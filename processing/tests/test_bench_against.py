"""``dome bench brdf --against REV``: the plumbing of the paired benchmark (not its timing).

Against ``HEAD`` the earlier tree is today's committed fitter: the child must
import it from the extracted folder (not the installed package), fit the same
lumitexels, and report a finite ratio.
"""

import argparse
import subprocess
from pathlib import Path

import numpy as np
import pytest

from skin_model.bench import against, brdf
from skin_model.bench.synthetic import make_lumitexels

ROOT = Path(against.__file__).resolve().parents[4]


def _git(*args):
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True)


pytestmark = pytest.mark.skipif(_git("rev-parse", "HEAD").returncode != 0, reason="not a git checkout")


def test_against_head_times_the_extracted_tree_beside_today_on_the_same_inputs():
    data = make_lumitexels(40, 200, rng=3)
    pair = against.paired("HEAD", data, 1.38, rounds=2, reps=1)
    assert pair["commit"] == _git("rev-parse", "HEAD").stdout.strip()
    assert pair["rho_s_fitted_rev"] == pair["rho_s_fitted_today"] == 40
    for key in ("lumitexels_per_s_rev", "lumitexels_per_s_today", "speedup_vs_rev", "speedup_vs_rev_cpu"):
        assert np.isfinite(pair[key]) and pair[key] > 0, key
    if _git("diff", "--quiet", "HEAD", "--", against.PACKAGE + "/fit").returncode == 0:
        # the same committed fitter on the same inputs: the same numbers to rounding (each tree is compiled
        # by numba on its own, and the fast-math sums may be vectorised differently; seen: 8e-15)
        assert pair["rho_s_max_rel_diff"] < 1e-12


def test_the_child_refuses_to_time_a_tree_without_skin_model(tmp_path):
    data = make_lumitexels(4, 50, rng=3)
    inputs = tmp_path / "in.npz"
    np.savez(inputs, n=data.n, wi=data.wi, wo=data.wo, fs=data.fs, eta=1.38)
    # an empty folder first on sys.path: the installed skin_model is found instead, which must be refused
    with pytest.raises(RuntimeError, match="not from"):
        against._time_tree(tmp_path, inputs, 1)


def test_an_unknown_revision_is_refused_naming_it():
    with pytest.raises(RuntimeError, match="no-such-rev-facedome"):
        against.paired("no-such-rev-facedome", make_lumitexels(4, 50, rng=3), 1.38, rounds=1, reps=1)


def test_the_bench_option_reaches_the_paired_run(monkeypatch, capsys):
    seen = {}

    def fake_paired(rev, data, eta, rounds):
        seen.update(rev=rev, n=len(data.fs), eta=eta, rounds=rounds)
        return {"rev": rev, "commit": "0" * 40, "rounds": rounds, "lumitexels_per_s_rev": 1.0,
                "lumitexels_per_s_today": 2.0, "speedup_vs_rev": 2.0, "speedup_vs_rev_cpu": 2.0,
                "rho_s_max_rel_diff": 0.0}

    monkeypatch.setattr(against, "paired", fake_paired)
    parser = argparse.ArgumentParser()
    brdf.add_arguments(parser)
    args = parser.parse_args(["--lumitexels", "8", "--samples", "100", "--scipy-lumitexels", "2",
                              "--against", "HEAD~1", "--against-rounds", "1"])
    result = brdf.run(args)
    assert seen == {"rev": "HEAD~1", "n": 8, "eta": 1.38, "rounds": 1}
    assert result["against"]["speedup_vs_rev"] == 2.0
    assert "today 2.00x REV" in capsys.readouterr().out
