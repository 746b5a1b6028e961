"""The fiber sensor head's references, for the daily fiber calibration.

The head is the measurement's own simulated head
(:class:`dome_sim.sensor_head.SensorHeadSim`: layout, throughput, true radii
and spot placement errors) on its references,
:class:`dome_sim.sensor_head.reference.SimReferenceHead`: the lens cap (dark
frames: dark current doubling every few degrees, shot and read noise), the
flat (the same light into every fiber) and the phantoms ``"phantom-a"`` (fit)
and ``"phantom-b"`` (check), whose spots come from the Monte Carlo of the
phantom's coefficients while the calibration computes them from the
certificate. :class:`SimFiberRig` implements
``dome_calibration.fiber_head.ReferenceHead`` (``design``, ``cap``, ``place``,
``capture``, ``certificate``) and, for the older ``dome_calibration.rig.FiberRig``
protocol, ``dark``, ``reference`` and ``phantom_profile``.
"""

from __future__ import annotations

import numpy as np

from dome_calibration.fiber_head import core_averaged_profile
from dome_sim.sensor_head import SensorHeadSim
from dome_sim.sensor_head.reference import SimReferenceHead
from dome_sim.sim_rig import FIBER_HEAD

PHANTOM_PHOTONS = 300_000         # Monte Carlo photons per channel and phantom (cached on disk)


class SimFiberRig:
    def __init__(self, seed: int = 0, noise: bool = True, radius_error_mm: float = FIBER_HEAD["radius_error_mm"],
                 n_photons: int = PHANTOM_PHOTONS, sim: SensorHeadSim | None = None):
        self.sim = sim if sim is not None else SensorHeadSim(
            rng=seed, noiseless=not noise, radius_error_mm=radius_error_mm,
            spot_jitter_px=FIBER_HEAD["spot_jitter_px"], n_photons=n_photons)
        self.sim.head.source_off()
        self.ref = SimReferenceHead(self.sim, rng=seed)
        self.design = self.ref.design
        self.noise = noise

    @property
    def layout(self):
        return self.sim.layout

    # -- dome_calibration.fiber_head.ReferenceHead --------------------------------------------
    def cap(self) -> None:
        self.ref.cap()

    def place(self, reference: str) -> None:
        self.ref.place(reference)

    def capture(self, exposure_s: float, temperature_c: float) -> np.ndarray:
        return self.ref.capture(exposure_s, temperature_c)

    def certificate(self, phantom: str):
        return self.ref.certificate(phantom)

    # -- dome_calibration.rig.FiberRig (older protocol) ---------------------------------------
    def dark(self, exposure_s: float, temperature_c: float) -> np.ndarray:
        self.ref.cap()
        return self.ref.capture(exposure_s, temperature_c)

    def phantom_profile(self, name: str, radius_mm: np.ndarray) -> np.ndarray:
        """Certified core-averaged R (N, C) per unit incident power (computed, not simulated)."""
        return core_averaged_profile(self.ref.certificate(name), 0.5 * self.layout.core_diameter_mm)(radius_mm)

    def reference(self, name: str, exposure_s: float, temperature_c: float = 25.0) -> np.ndarray:
        self.ref.place(name)
        return self.ref.capture(exposure_s, temperature_c)

    def truth(self) -> dict:
        s = self.sim
        t = self.ref.truth()
        return {"throughput": s.throughput, "response": s.response, "radius_mm": s.radius_true_mm,
                "spot_rc_px": s.spot_rc_px, "dark_e_per_s_ref": s.sensor.dark_e_per_s_ref,
                "dark_doubling_c": s.sensor.dark_doubling_c, "black_level": s.sensor.black_level_counts,
                "e_per_count": s.sensor.e_per_count,
                "response_counts_per_s": t["response_counts_per_s"]}
