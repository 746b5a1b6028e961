"""The simulated fiber camera, coupled to the controller firmware's pump and source LED.

In the simulated rig the pump loop, vent valve and source LED are the native
firmware's (core/pump.c over its simulated pneumatics), exactly as on the
real head: the host drives them with :class:`dome_host.mcu.McuSensorHead`.
This camera reads the firmware's state at each capture, so the skin is lit
only when the firmware really turned the source on, and the contact
pressure that shapes the profile is the vacuum the firmware really holds.

Exposures take real time, scaled by ``time_scale`` (the paper's 23
brackets take ~85 s; at the default 0.02 a site takes under two seconds),
so that a leak injected into the firmware mid-sequence is noticed by the
firmware's own loss detection between brackets, as it would be on a face.
"""

from __future__ import annotations

import time

import numpy as np

from dome_sim.sensor_head.head import SensorHeadSim

# The skin's profile is recomputed (Monte Carlo, cached) for each contact pressure it sees;
# the firmware's reading is quantised to this step so a settled membrane, whose reading
# wanders within its tolerance, costs a few transport runs rather than one per frame.
# At 0.02 per kPa of density change, a 0.25 kPa step moves the profile by 0.5 %.
VACUUM_STEP_KPA = 0.25


class FirmwareCoupledFiberCamera:
    """``capture(exposure_s, temperature_c)`` of a simulated head whose pump is the firmware's."""

    def __init__(self, sim: SensorHeadSim, sensor_head, time_scale: float = 0.02,
                 leak_at_capture: int | None = None, leak_permille: int = 1000):
        self.sim, self.sensor_head, self.time_scale = sim, sensor_head, time_scale
        self.leak_at_capture, self.leak_permille = leak_at_capture, leak_permille
        self.shape = sim.camera.shape
        self.captures = 0

    def capture(self, exposure_s: float, temperature_c: float) -> np.ndarray:
        if self.leak_at_capture is not None and self.captures == self.leak_at_capture:
            # the membrane lifts off the skin: a leak in the firmware's simulated pneumatics
            self.sensor_head.link.call("sim_leak", leak_permille=self.leak_permille)
        self.captures += 1
        time.sleep(exposure_s * self.time_scale)
        status = self.sensor_head.status()
        state = self.sim.state
        state.vacuum_kpa = max(0.0, round(status.vacuum_kpa / VACUUM_STEP_KPA) * VACUUM_STEP_KPA)
        state.source_on = status.source_level > 0
        return self.sim.camera.capture(exposure_s, temperature_c)
