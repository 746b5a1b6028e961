"""The daily calibration measures the file the fiber measurement reads.

The simulated head (``SensorHeadSim``: throughput, true radii 10 um off nominal, a shifted
and jittered spot row) is calibrated on its references (``SimReferenceHead``: the same
head on a cap, a flat and two Monte Carlo phantoms) by ``dome_calibration.fiber_head``,
which computes the phantoms' profiles from their certificates (photon beam diffusion,
never the simulator). The schema-(a) file it writes is read by ``fiber_sensor`` and used
to measure simulated skin under a plain ``SensorHeadSim`` with the same head parameters.

Tolerance on sigma_tr (pbd): with the simulator's *true* calibration the same measurement
is within 5% (fiber_sensor/tests/test_fiber_measure.py: on the g = 0.9 skin PBD's own bias
is 2.5-4.6% low against the transport, plus camera noise). The phantom calibration adds
(i) a per-channel scale error of the response of ~1-2% (PBD vs transport on the phantom,
300 k photon phantoms), which moves sigma_tr by well under 1%, and (ii) per-fiber response
scatter of ~2-4% (phantom Monte Carlo noise, radius residuals absorbed by the response),
which the fit's standard error already carries. Measured at g = 0: |bias| <= 1.1% over
seeds 0-2; at g = 0.9 (seed 0): -3.1/-3.6/-2.0%, the model's own bias. So 5% (and 4.5%
plus four standard errors) holds and still catches a wrong radius or response convention
(a 30 um radius bias or a 10% slope in the response both exceed it).
"""

import numpy as np
import pytest

from dome_calibration.fiber import write_fiber_json, write_sensor_calibration
from dome_calibration.fiber_head import calibrate_head

sensor_head = pytest.importorskip("dome_sim.sensor_head")
from dome_sim.sensor_head.reference import SimReferenceHead  # noqa: E402
from fiber_sensor import measure_site, read_fiber_calibration  # noqa: E402

HEAD = dict(rng=0, n_photons=300_000, radius_error_mm=0.01, spot_shift_px=(0.8, -1.1), spot_jitter_px=0.2)


def test_phantom_calibration_recovers_sigma_tr_on_skin(tmp_path):
    ref = SimReferenceHead(sensor_head.SensorHeadSim(**HEAD), rng=1)
    cal, refs = calibrate_head(ref)
    truth = ref.truth()
    resp = np.asarray(cal.sensor["response_counts_per_s"])
    resp_err = resp / truth["response_counts_per_s"] - 1
    r_err = cal.radius_mm - truth["radius_mm"]
    print("response error % mean", np.round(100 * resp_err.mean(0), 2), "rms",
          np.round(100 * resp_err.std(0), 2), "radius rms um", round(1e3 * np.sqrt(np.mean(r_err**2)), 1),
          "(nominal", round(1e3 * np.sqrt(np.mean((ref.design.radius_mm - truth["radius_mm"]) ** 2)), 1),
          ") check rms", round(cal.phantom_rms, 4))
    assert np.all(np.abs(resp_err.mean(0)) < 0.03) and np.all(resp_err.std(0) < 0.06)
    assert np.sqrt(np.mean(r_err**2)) < 0.03
    assert np.abs(np.asarray(cal.sensor["spot_rc_px"]) - truth["spot_rc_px"]).max() < 0.5
    assert cal.sensor["camera"]["black_level_counts"] == pytest.approx(64.0, abs=0.2)
    assert cal.phantom_rms < 0.05

    write_fiber_json(tmp_path / "fiber.json", cal)
    write_sensor_calibration(tmp_path / "fiber-sensor.json", cal)
    fc = read_fiber_calibration(tmp_path / "fiber-sensor.json")
    skin = sensor_head.SensorHeadSim(**HEAD)                         # the same head, on the subject
    res = measure_site(skin.camera, skin.head, fc, tmp_path / "forehead", site="forehead", models=("pbd",))
    fit = res.fits["pbd"]
    st = skin.truth().media.sigma_tr
    bias = fit.sigma_tr / st - 1
    print("sigma_tr", np.round(fit.sigma_tr, 4), "truth", np.round(st, 4), "bias %", np.round(100 * bias, 2),
          "std %", np.round(100 * fit.sigma_tr_std / st, 2))
    assert np.all(np.abs(bias) < 0.045 + 4 * fit.sigma_tr_std / st)
    assert np.all(np.abs(bias) < 0.05)
