"""Shared fixtures: a simulated sensor head and its calibration file.

The simulated head's profiles come from the Monte Carlo of dome_sim.photon
at skin's g = 0.9, tabulated at unit scale for the head's default skin
(dome_sim.sensor_head.profile_table: 300 k photons per channel, committed),
so every site at that albedo costs no Monte Carlo; other media are traced
and cached under $FACEDOME_CACHE/photon or ~/.cache/facedome/photon.
"""

import pytest

dome_sim_head = pytest.importorskip("dome_sim.sensor_head")

from fiber_sensor import read_fiber_calibration  # noqa: E402


@pytest.fixture
def make_head(tmp_path):
    """Factory: ``make_head(**SensorHeadSim kwargs) -> (sim, calibration)``."""
    count = [0]

    def make(**kwargs):
        count[0] += 1
        sim = dome_sim_head.SensorHeadSim(**kwargs)
        path = tmp_path / f"fiber-{count[0]}.json"
        sim.write_calibration(path)
        return sim, read_fiber_calibration(path)

    return make
