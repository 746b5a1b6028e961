"""Clock fit on synthetic round trips: offset, drift and the RTT filter."""

from __future__ import annotations

import random

from dome_host.mcu import ClockSync


def test_fit_recovers_offset_and_drift_despite_slow_round_trips():
    rng = random.Random(3)
    cs = ClockSync(window=64)
    drift = 50e-6
    for i in range(64):
        t_send = 100.0 + i * 0.01
        # a few round trips are slow, and slow on the way back: a biased midpoint
        rtt = 0.0002 if i % 4 else 0.005
        t_mcu = t_send + 0.0001          # the MCU answers 100 us after the send
        tick = int(7_000_000 + (t_mcu - 100.0) * 1e6 * (1 + drift))
        cs.add_sample(t_send, t_send + rtt + rng.uniform(0, 1e-5), tick)
    q = cs.quality
    assert abs(q["drift_ppm"] - 50) < 2
    assert q["rtt_us"] < 300             # the slow ones were dropped
    assert q["rms_us"] < 10
    t = 100.3
    assert abs(cs.host_to_mcu(t) - (7_000_000 + (t - 100.0) * 1e6 * (1 + drift))) < 20
    assert abs(cs.mcu_to_host(cs.host_to_mcu(t)) - t) < 2e-6


def test_few_samples_use_nominal_rate():
    cs = ClockSync()
    cs.add_sample(10.0, 10.0002, 5_000_100)
    assert cs.quality["drift_ppm"] == 0
    assert cs.host_to_mcu(11.0001) == 6_000_100
