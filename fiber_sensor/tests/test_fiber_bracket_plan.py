"""Sparse bracketing: at most half of the paper's 88 s, sigma_tr within 1 % of the full 23 brackets.

Two simulated sites (forehead and cheek media drawn from Weyrich 2006
Table 1, heads of seeds 0 and 1) are measured with the full ladder, with
:class:`fiber_sensor.bracket_plan.DynamicRangePlan`, and with the full
ladder again under other camera noise.

Tolerance: 1 % is the requirement of issue 15.  Against the noise: the
full ladder repeated under other camera noise moves PBD sigma_tr by at most
0.12 % on these two sites (0.45 % on any of the six of
docs/accuracy-speed.md), so the 1 % is not spent by the camera alone and
the test asserts that floor too (if it rose to 1 % the bound would say
nothing about the plan).  Note what the bound does not show: sigma_tr is
insensitive to the far fibers (a 2 s budget still stayed within 0.9 % on
forehead 1), so the test guards the plan's time and its profile, not an
optimum.
"""

import numpy as np
import pytest

from fiber_sensor import bracket_exposures_s
from fiber_sensor.bracket_plan import PAPER_SEQUENCE_S, DynamicRangePlan

study = pytest.importorskip("dome_sim.sensor_head.bracket_study")


@pytest.mark.parametrize("site,subject", [("forehead", 1), ("cheek", 0)])
def test_sparse_plan_halves_the_time_within_one_percent(tmp_path, site, subject):
    runs = study.measure_plans(site, subject, tmp_path, plans=("full", "sparse", "full_repeat"))
    full, sparse = runs["full"], runs["sparse"]
    assert full["brackets"] == 23
    assert sparse["sequence_s"] <= 0.5 * PAPER_SEQUENCE_S
    assert sparse["brackets"] < 12
    assert np.all(np.isfinite(sparse["sigma_tr"]["pbd"]))
    assert np.all(np.abs(study.change(runs, "full_repeat")) < 0.01)      # the noise floor (docstring)
    assert np.all(np.abs(study.change(runs, "sparse")) < 0.01)
    # every fiber finite in both profiles agrees within 4.5 of the two profiles' combined standard
    # deviations: for 2 x 84 (fiber, channel) values a Gaussian exceeds that by chance with p ~ 0.1 %
    pf, ps = full["profile"], sparse["profile"]
    both = np.isfinite(pf.rd_mm2) & np.isfinite(ps.rd_mm2)
    z = (ps.rd_mm2 - pf.rd_mm2)[both] / np.hypot(ps.rd_std_mm2, pf.rd_std_mm2)[both]
    assert both.sum() >= 0.7 * both.size and np.all(np.abs(z) < 4.5)


def test_plan_refuses_a_ladder_it_cannot_use(make_head):
    _, cal = make_head(n_photons=300_000)
    with pytest.raises(ValueError, match="increasing"):
        DynamicRangePlan(cal, bracket_exposures_s()[::-1])
    with pytest.raises(ValueError, match="budget"):
        DynamicRangePlan(cal, bracket_exposures_s(), budget_s=1e-3)


def test_plan_moves_forward_and_respects_the_budget(make_head):
    from fiber_sensor import run_brackets

    sim, cal = make_head(n_photons=300_000, rng=0)
    exp = bracket_exposures_s()
    plan = DynamicRangePlan(cal, exp, budget_s=5.0, readout_s=sim.sensor.readout_s)
    c0 = sim.state.clock_s
    br = run_brackets(sim.camera, sim.head, exp, next_bracket=plan)
    assert np.all(np.diff(plan.taken) > 0)
    assert np.allclose(br.exposures_s, exp[plan.taken])
    assert sim.state.clock_s - c0 - sim.head.settle_s <= 5.0 + 1e-9
