"""fiber_head on a synthetic head whose phantom spots follow the certified profile exactly.

No simulator: the head below puts Gaussian spots of each fiber's response times
``A R_inc(r_true)`` (the certificate's own core-averaged profile) on a noisy 12-bit
camera, so radii, response, black level and read noise must come back close to truth.
"""

import numpy as np
import pytest

from dome_calibration.fiber import read_fiber_json, write_fiber_json, write_sensor_calibration
from dome_calibration.fiber_head import (HeadDesign, PhantomCertificate, ReferencePlan, calibrate_head,
                                         core_averaged_profile, read_certificate)

N = 14
NOMINAL = 0.5 + 0.3 * np.arange(N) + 0.02 * np.arange(N) ** 2
CERTS = {"phantom-a": PhantomCertificate("phantom-a", np.array([0.06, 0.15, 0.35]), np.array([1.6, 1.5, 1.4])),
         "phantom-b": PhantomCertificate("phantom-b", np.array([0.12, 0.3, 0.6]), np.array([1.2, 1.1, 1.0]))}


class SyntheticHead:
    def __init__(self, seed=0):
        rng = np.random.default_rng(seed)
        self.r_true = NOMINAL + rng.normal(0, 0.01, N)
        self.rc_true = np.column_stack([np.full(N, 15.6), 12.0 + 12.0 * np.arange(N)]) + rng.normal(0, 0.2, (N, 2))
        self.resp = np.exp(rng.normal(0, 0.1, (N, 1))) * np.array([5e9, 5.5e9, 6.5e9])
        self.design = HeadDesign(NOMINAL, 0.2, (32, 184), np.column_stack([np.full(N, 15.6), 12.0 + 12.0 * np.arange(N)]),
                                 1.2, 4.5, dict(black_level_counts=60.0, saturation_counts=4095.0, e_per_count=4.0,
                                                read_noise_counts=1.0, bit_depth=12))
        self.rng, self.rate = rng, None
        rr, cc = np.mgrid[0:32, 0:184].astype(float)
        self.g = [np.exp(-((rr - r0) ** 2 + (cc - c0) ** 2) / 2.88) / (2 * np.pi * 1.44) for r0, c0 in self.rc_true]

    def certificate(self, name):
        return CERTS[name]

    def cap(self):
        self.rate = None

    def place(self, name):
        frac = np.full((N, 3), 5e-5) if name == "flat" else \
            core_averaged_profile(CERTS[name], 0.1)(self.r_true) * np.pi * 0.01
        self.rate = sum(g[..., None] * (self.resp[j] * frac[j]) for j, g in enumerate(self.g))

    def capture(self, t, T):
        dark_e = 5.0 * 2 ** ((T - 25) / 6.0) * t
        e = np.full((32, 184, 3), dark_e) + (0 if self.rate is None else self.rate * t * 4.0)
        counts = self.rng.poisson(e) / 4.0 + 64.0 + self.rng.normal(0, 2.0, e.shape)
        return np.clip(np.rint(counts), 0, 4095).astype(np.uint16)


def test_references_give_response_radii_and_camera(tmp_path):
    head = SyntheticHead()
    cal, ref = calibrate_head(head)
    doc = cal.sensor_json()
    assert doc["schema"] == "facedome.fiber-calibration/1"
    # black level and read noise are measured from the capped frames (the design said 60 / 1)
    assert doc["camera"]["black_level_counts"] == pytest.approx(64.0, abs=0.1)
    assert doc["camera"]["read_noise_counts"] == pytest.approx(2.0, abs=0.1)
    assert cal.dark.doubling_c == pytest.approx(6.0, rel=0.05)
    # flat centroids in a 9 x 9 window: the window's edge pulls an off-centre spot ~0.1 px inward;
    # the measurement re-finds the spots (global shift + local centroid) anyway
    assert np.abs(np.asarray(doc["spot_rc_px"]) - head.rc_true).max() < 0.25
    # the aperture (4.5 px, sigma 1.2 px) holds ~99.9% of a spot: response to ~1% (shot noise, radii)
    truth = head.resp * 0.999
    assert np.abs(np.asarray(doc["response_counts_per_s"]) / truth - 1).max() < 0.03
    # radii: exact profile, so only the median convention and the shrinkage separate them from truth
    err = cal.radius_mm - head.r_true
    assert np.sqrt(np.mean(err**2)) < np.sqrt(np.mean((NOMINAL - head.r_true) ** 2))
    assert cal.phantom_rms < 0.02
    # fiber.json keeps the document; it is readable by the measurement
    write_fiber_json(tmp_path / "fiber.json", cal)
    assert read_fiber_json(tmp_path / "fiber.json").sensor == doc
    fs = pytest.importorskip("fiber_sensor")
    write_sensor_calibration(tmp_path / "sensor.json", cal)
    fc = fs.read_fiber_calibration(tmp_path / "sensor.json")
    np.testing.assert_allclose(fc.radius_mm, cal.radius_mm)


def test_plan_flat_response_and_certificate_round_trip(tmp_path):
    cal, _ = calibrate_head(SyntheticHead(1), ReferencePlan(response_from="flat"))
    assert cal.phantom_rms < 0.02
    c = CERTS["phantom-a"]
    (tmp_path / "a.json").write_text(__import__("json").dumps(c.to_json()))
    back = read_certificate(tmp_path / "a.json")
    r = np.array([0.5, 2.0, 8.0])
    np.testing.assert_allclose(back.rd_mm2(r), c.rd_mm2(r))
    tab = PhantomCertificate("t", c.sigma_a, c.sigma_s_prime, table_r_mm=np.geomspace(0.1, 16, 400),
                             table_rd_mm2=c.rd_mm2(np.geomspace(0.1, 16, 400)))
    np.testing.assert_allclose(tab.rd_mm2(r), c.rd_mm2(r), rtol=1e-3)


def test_a_head_off_the_phantom_is_refused():
    head = SyntheticHead(2)
    head.place = lambda name: setattr(head, "rate", None)          # nothing lit: the flat is dark
    with pytest.raises(ValueError, match="carry no light"):
        calibrate_head(head)
