"""`dome fiber measure` end to end: the native firmware's pump loop, the simulated head, the fits.

The skin under the simulated head at a site is the rig's skin of that site
(``dome_sim.rigs.site_media``: drawn around the paper's Table 1, seeded by
the rig's seed); its profile comes from the independent Monte Carlo
transport, never from the models being fitted.
"""

import json

import numpy as np
import pytest

from dome_host.cli import main
from dome_host.session.fiber_site import measure_with
from dome_host.errors import EXIT_SAFETY, SafetyShutdown
from dome_sim.rigs import provide, site_media
from dome_sim.sim_rig import SIM_RIG

pytestmark = pytest.mark.slow
SIGMA_TR_FOREHEAD = site_media(SIM_RIG["seed"], "forehead").sigma_tr     # what `measure` put the head on


def _session(tmp_path):
    ses = tmp_path / "sub-S0001" / "ses-1"
    ses.mkdir(parents=True)
    (ses / "session.json").write_text(json.dumps({"subject": "S0001", "calibration": {"folder": None}}))
    return ses


def _factory_calibration(tmp_path):
    with provide({"n_leds": 2, "size_px": 16, "workdir": str(tmp_path / "cal-rig")}) as handle:
        return handle.write_fiber_factory_calibration(tmp_path / "fiber.json")


def test_a_site_is_measured_through_the_firmware_pump_and_recovers_sigma_tr(tmp_path, capsys):
    ses = _session(tmp_path)
    cal = _factory_calibration(tmp_path)
    code = main(["--json", "fiber", "measure", "--site", "forehead", "--session", str(ses),
                 "--fiber-calibration", str(cal), "--sim", "--rig-opt", "n_leds=2",
                 "--rig-opt", "size_px=16", "--rig-opt", f"workdir={json.dumps(str(tmp_path / 'rig'))}"])
    assert code == 0
    doc = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    pbd = np.array(doc["sigma_tr"]["pbd"])
    # photon beam diffusion against this g = 0.9 Monte Carlo: up to ~4 % low in red, where
    # absorption is weakest (docs/subsurface.md), plus the profile noise of 200k photons per
    # channel and the camera's shot noise (~1 %): 5 % covers both
    np.testing.assert_allclose(pbd, SIGMA_TR_FOREHEAD, rtol=0.05)
    site = ses / "fiber" / "forehead"
    for name in ("profile.csv", "fit.json", "brackets.npz", "suction.csv"):
        assert (site / name).exists(), name
    trace = np.genfromtxt(site / "suction.csv", delimiter=",", names=True, dtype=None, encoding=None)
    settled = trace["vacuum_kpa"][trace["state"] == "settled"]
    assert settled.size and np.all(np.abs(settled - 5.0) < 0.5)   # the firmware's 0.3 kPa tolerance + noise
    # a site is never measured twice into the same session
    code = main(["fiber", "measure", "--site", "forehead", "--session", str(ses),
                 "--fiber-calibration", str(cal), "--sim", "--rig-opt", "n_leds=2"])
    assert code == 2 and "already measured" in capsys.readouterr().err


def test_a_leak_mid_bracket_aborts_the_site_with_the_vent_open(tmp_path):
    ses = _session(tmp_path)
    cal = _factory_calibration(tmp_path)
    options = {"n_leds": 2, "size_px": 16, "workdir": str(tmp_path / "rig"), "fiber_leak_at_capture": 8}
    with provide(options) as handle:
        with pytest.raises(SafetyShutdown, match="vacuum lost during bracket") as err:
            measure_with(handle, ses, "cheek", cal)
        status = handle.sensor_head.status()
        assert status.vent_open and status.source_level == 0 and status.pwm == 0
    assert err.value.code == EXIT_SAFETY
    assert "vent open" in err.value.message
    assert not (ses / "fiber" / "cheek").exists()
    assert (ses / "fiber" / "cheek-aborted-suction.csv").exists()


def test_the_fast_preset_measures_a_site_with_the_sparse_plan(tmp_path, capsys):
    ses = _session(tmp_path)
    cal = _factory_calibration(tmp_path)
    rig = ["--sim", "--rig-opt", "n_leds=2", "--rig-opt", "size_px=16",
           "--rig-opt", f"workdir={json.dumps(str(tmp_path / 'rig'))}"]
    code = main(["--json", "fiber", "measure", "--site", "forehead", "--session", str(ses),
                 "--fiber-calibration", str(cal), "--preset", "fast", *rig])
    assert code == 0
    fit = json.loads((ses / "fiber" / "forehead" / "fit.json").read_text())
    # the sparse plan within the fast preset's 10 s budget (skin_model.pipeline.presets): a few
    # brackets in increasing order, their exposures (plus 50 ms readout each) under 10 s
    exposures = np.array(fit["exposures_s"])
    assert 3 <= exposures.size < 23 and np.all(np.diff(exposures) > 0)
    assert exposures.sum() + 0.05 * exposures.size <= 10.0
    assert all(v is not None for v in fit["fits"]["pbd"]["sigma_tr_per_mm"])
    code = main(["fiber", "measure", "--site", "cheek", "--session", str(ses), "--fiber-calibration", str(cal),
                 "--preset", "fast", "--adaptive", *rig])
    assert code == 2 and "--preset sets the bracketing" in capsys.readouterr().err
