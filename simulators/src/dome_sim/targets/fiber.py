"""The fiber sensor head's references, for the daily fiber calibration.

Dark frames come from the sensor-head simulator's own camera
(:class:`dome_sim.sensor_head.SensorHeadSim`, source off: dark current that
doubles every few degrees, shot and read noise).  Reference frames put
Gaussian spots at the head's true spot centres, carrying each fiber's true
response (throughput x source x camera) times:

* ``"flat"``: a uniform source over the bundle face (the same light in every fiber);
* ``"phantom-a"``, ``"phantom-b"``: solid phantoms of certified radial
  reflectance R(r) = A_c exp(-s_c r) / r^1.5 (mm^-2), sampled at each fiber's
  *true* radius, so the calibration can find the radii.

The phantom law is a smooth stand-in for a certificate table; it is not the
dipole that processing fits.
"""

from __future__ import annotations

import numpy as np

from dome_sim.sensor_head import SensorHeadSim

PHANTOMS = {"phantom-a": (np.array([0.0020, 0.0018, 0.0015]), np.array([0.35, 0.55, 0.80])),
            "phantom-b": (np.array([0.0030, 0.0026, 0.0020]), np.array([0.30, 0.45, 0.65]))}
FLAT_FRACTION = 5.0e-5            # fraction of the source each fiber core collects from the flat reference


class SimFiberRig:
    def __init__(self, seed: int = 0, noise: bool = True, radius_error_mm: float = 0.03):
        self.sim = SensorHeadSim(rng=seed, noiseless=not noise, radius_error_mm=radius_error_mm,
                                 spot_jitter_px=0.3)
        self.sim.head.source_off()
        self.rng = np.random.default_rng([seed, 0xF1B])
        self.noise = noise
        rows, cols = self.sim.layout.image_shape_px
        self._rr, self._cc = np.mgrid[0:rows, 0:cols].astype(float)

    @property
    def layout(self):
        return self.sim.layout

    def dark(self, exposure_s: float, temperature_c: float) -> np.ndarray:
        self.sim.head.source_off()
        return self.sim.camera.capture(exposure_s, temperature_c)

    def phantom_profile(self, name: str, radius_mm: np.ndarray) -> np.ndarray:
        A, s = PHANTOMS[name]
        r = np.asarray(radius_mm, float)[:, None]
        return A[None, :] * np.exp(-s[None, :] * r) / r**1.5

    def reference(self, name: str, exposure_s: float, temperature_c: float = 25.0) -> np.ndarray:
        sim, p = self.sim, self.sim.sensor
        if name == "flat":
            frac = np.full((sim.layout.n_fibers, 3), FLAT_FRACTION)
        else:
            frac = self.phantom_profile(name, sim.radius_true_mm) * sim.layout.core_area_mm2
        rate = np.zeros(self._rr.shape + (3,))
        sig = sim.layout.spot_sigma_px
        for j, (r0, c0) in enumerate(sim.spot_rc_px):
            g = np.exp(-((self._rr - r0) ** 2 + (self._cc - c0) ** 2) / (2 * sig * sig)) / (2 * np.pi * sig * sig)
            rate += g[..., None] * (sim.response[j] * frac[j])[None, None, :]
        mean_e = (rate * exposure_s) * p.e_per_count + p.dark_e_per_s(temperature_c) * exposure_s
        if self.noise:
            counts = self.rng.poisson(mean_e) / p.e_per_count + self.rng.normal(0, p.read_noise_counts, mean_e.shape)
        else:
            counts = mean_e / p.e_per_count
        return np.clip(np.rint(counts + p.black_level_counts), 0, p.saturation_counts).astype(np.uint16)

    def truth(self) -> dict:
        s = self.sim
        return {"throughput": s.throughput, "response": s.response, "radius_mm": s.radius_true_mm,
                "spot_rc_px": s.spot_rc_px, "dark_e_per_s_ref": s.sensor.dark_e_per_s_ref,
                "dark_doubling_c": s.sensor.dark_doubling_c, "black_level": s.sensor.black_level_counts,
                "e_per_count": s.sensor.e_per_count}
