"""The dome's LEDs as light sources: beam spread, colour, and day-to-day drift.

Each LED is a point source at ``position_mm`` aimed along ``aim`` (unit, a
seeded degree or two off the head centre).  Its radiant intensity towards a
unit emission direction w is

    I(w, day) = I0_c * drift(day) * cos(theta)^p * (1 + a_u sin(theta) cos(phi)
                                                     + a_v sin(theta) sin(phi)),

with theta, phi the polar and azimuth angles of w in the LED's own frame
(u, v, aim), an exponent ``p`` of its own (a real lens, not a polynomial: the
daily calibration's bi-variate 2nd-degree polynomial only approximates it)
and a slight asymmetry (a_u, a_v) from a tilted die.  ``I0_c`` is the on-axis
radiant intensity per colour channel (W/sr in the simulator's relative
units).  The drift is slow: a seasonal-looking sinusoid of a few tenths of a
percent, a slow ageing loss, and optionally one LED dimmed by a set factor
from a set day on (the calibration's drift test).

References
----------
Weyrich et al. 2006, Section 5 (per-LED radiance on Fluorilon, beam spread as
a bi-variate 2nd-degree polynomial); Weyrich et al. 2005 (technical report,
the dome's calibration).  Moreno & Sun, "Modeling the radiation pattern of
LEDs", Optics Express 16(3), 2008, for the cos^p law.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace

import numpy as np

from dome_sim.leds_kernel import beam_profile, plane_irradiance
from dome_sim.rig import LedSpec, Rig


def _local_frames(aim: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tangent axes u, v (N, 3) completing each unit ``aim`` (N, 3) to a right-handed frame."""
    up = np.where(np.abs(aim[:, 1:2]) < 0.95, np.array([[0.0, 1.0, 0.0]]), np.array([[1.0, 0.0, 0.0]]))
    u = np.cross(up, aim)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return u, np.cross(aim, u)


@dataclass
class LedModel:
    """Per-LED radiometric truth; arrays are indexed by LED channel (N LEDs).

    Attributes
    ----------
    position_mm : ndarray of shape (N, 3)
    aim : ndarray of shape (N, 3), unit beam axes
    exponent : ndarray of shape (N,), the cos^p exponents
    asymmetry : ndarray of shape (N, 2), (a_u, a_v)
    intensity0 : ndarray of shape (N, 3), on-axis radiant intensity per channel at day 0
    drift_amplitude, drift_period_days, drift_phase_rad, ageing_per_day : ndarray of shape (N,)
    dimmed : dict
        channel -> (factor, from_day): a deliberately dimmed LED.
    """

    position_mm: np.ndarray
    aim: np.ndarray
    exponent: np.ndarray
    asymmetry: np.ndarray
    intensity0: np.ndarray
    drift_amplitude: np.ndarray
    drift_period_days: np.ndarray
    drift_phase_rad: np.ndarray
    ageing_per_day: np.ndarray
    seed: int = 0
    dimmed: dict = field(default_factory=dict)

    @classmethod
    def from_rig(cls, rig: Rig, seed: int | None = None, aim_sigma_deg: float = 1.5,
                 exponent_range: tuple[float, float] = (3.0, 8.0),
                 asymmetry_max: float = 0.08) -> "LedModel":
        """Beam truth for ``rig``'s LEDs; positions and on-axis intensities come from the rig."""
        seed = rig.seed if seed is None else seed
        rng = np.random.default_rng([seed, 0x1ED])
        pos = np.array([led.position_mm for led in sorted(rig.leds, key=lambda l: l.channel)], float)
        n = len(pos)
        aim = -pos / np.linalg.norm(pos, axis=1, keepdims=True)
        u, v = _local_frames(aim)
        tilt = np.radians(rng.normal(0.0, aim_sigma_deg, (n, 2)))
        aim = aim + tilt[:, :1] * u + tilt[:, 1:] * v
        aim /= np.linalg.norm(aim, axis=1, keepdims=True)
        return cls(position_mm=pos, aim=aim,
                   exponent=rng.uniform(*exponent_range, n),
                   asymmetry=rng.uniform(-asymmetry_max, asymmetry_max, (n, 2)),
                   intensity0=np.array([led.intensity for led in sorted(rig.leds, key=lambda l: l.channel)], float),
                   drift_amplitude=rng.uniform(0.001, 0.004, n),
                   drift_period_days=rng.uniform(20.0, 90.0, n),
                   drift_phase_rad=rng.uniform(0.0, 2 * np.pi, n),
                   ageing_per_day=rng.uniform(0.0, 2.0e-4, n), seed=seed)

    @property
    def n_leds(self) -> int:
        return len(self.position_mm)

    def with_dimmed(self, channel: int, factor: float = 0.95, from_day: float = 0.0) -> "LedModel":
        """A copy in which LED ``channel`` emits ``factor`` times its drifted light from ``from_day`` on."""
        if not 0 <= channel < self.n_leds:
            raise ValueError(f"LED channel {channel} is not in 0..{self.n_leds - 1}")
        return replace(self, dimmed={**self.dimmed, int(channel): (float(factor), float(from_day))})

    def isotropic(self) -> "LedModel":
        """A copy without beam spread (the ``beam_spread`` effect switched off)."""
        return replace(self, exponent=np.zeros_like(self.exponent),
                       asymmetry=np.zeros_like(self.asymmetry))

    def drift(self, channel: int, day: float = 0.0) -> float:
        """Multiplicative drift of LED ``channel`` on ``day`` (1 on day 0 without dimming)."""
        c = int(channel)
        f = (1.0 + self.drift_amplitude[c] * (np.sin(2 * np.pi * day / self.drift_period_days[c]
                                                     + self.drift_phase_rad[c])
                                              - np.sin(self.drift_phase_rad[c]))
             - self.ageing_per_day[c] * day)
        factor, from_day = self.dimmed.get(c, (1.0, 0.0))
        return float(f * (factor if day >= from_day else 1.0))

    def falloff(self, channel: int, directions: np.ndarray) -> np.ndarray:
        """Relative beam profile (N,) towards unit emission ``directions`` (N, 3); 1 on axis."""
        c = int(channel)
        d = np.ascontiguousarray(np.asarray(directions, float).reshape(-1, 3))
        u, v = _local_frames(self.aim[c][None])
        return beam_profile(d, self.aim[c].astype(float), u[0], v[0], float(self.exponent[c]),
                            float(self.asymmetry[c, 0]), float(self.asymmetry[c, 1]))

    def intensity(self, channel: int, directions: np.ndarray, day: float = 0.0) -> np.ndarray:
        """Radiant intensity (N, 3) of LED ``channel`` in unit emission ``directions`` (N, 3)."""
        scale = self.falloff(channel, directions) * self.drift(channel, day)
        return scale[:, None] * self.intensity0[int(channel)][None, :]

    def towards(self, channel: int, points_mm: np.ndarray, day: float = 0.0):
        """What LED ``channel`` sends to ``points_mm`` (N, 3).

        Returns
        -------
        intensity : ndarray of shape (N, 3), radiant intensity towards each point
        wi : ndarray of shape (N, 3), unit direction from each point to the LED
        d2_mm2 : ndarray of shape (N,), squared distance
        """
        to_led = self.position_mm[int(channel)][None, :] - np.asarray(points_mm, float).reshape(-1, 3)
        d2 = np.sum(to_led**2, axis=1)
        wi = to_led / np.sqrt(d2)[:, None]
        return self.intensity(channel, -wi, day), wi, d2

    def plane_irradiance(self, channel: int, points_mm: np.ndarray, normal, day: float = 0.0) -> np.ndarray:
        """Irradiance (N, 3) that LED ``channel`` puts on a plane of unit ``normal`` at ``points_mm`` (N, 3):
        :meth:`towards` and Lambert's cosine, in one compiled pass (:mod:`dome_sim.leds_kernel`)."""
        c = int(channel)
        u, v = _local_frames(self.aim[c][None])
        return plane_irradiance(np.ascontiguousarray(np.asarray(points_mm, float).reshape(-1, 3)),
                                np.asarray(normal, float), self.position_mm[c].astype(float),
                                self.aim[c].astype(float), u[0], v[0], float(self.exponent[c]),
                                float(self.asymmetry[c, 0]), float(self.asymmetry[c, 1]),
                                (self.intensity0[c] * self.drift(c, day)).astype(float))

    def led_specs(self, day: float = 0.0) -> list[LedSpec]:
        """On-axis LedSpecs of ``day`` (for :func:`dome_sim.render.radiance.render_led`)."""
        return [LedSpec(c, tuple(float(x) for x in self.position_mm[c]),
                        tuple(float(x) for x in self.intensity0[c] * self.drift(c, day)))
                for c in range(self.n_leds)]

    def truth_json(self, day: float = 0.0) -> dict:
        """Ground truth as JSON-able data: the formula, per-LED parameters (the frame (u, v, aim)
        too), and ``day``'s drift."""
        frames = _local_frames(self.aim)
        return {"model": "I = I0_c * drift(day) * cos(theta)^p * (1 + a_u sin(theta)cos(phi) "
                         "+ a_v sin(theta)sin(phi)); theta, phi in the LED frame (u, v, aim)",
                "units": {"position_mm": "mm", "intensity0": "W/sr (simulator relative)"},
                "seed": self.seed, "day": day,
                "leds": [{"channel": c, "position_mm": self.position_mm[c].tolist(),
                          "aim": self.aim[c].tolist(), "u": frames[0][c].tolist(), "v": frames[1][c].tolist(),
                          "exponent": float(self.exponent[c]),
                          "asymmetry": self.asymmetry[c].tolist(),
                          "intensity0": self.intensity0[c].tolist(),
                          "drift": self.drift(c, day),
                          "intensity_on_axis": (self.intensity0[c] * self.drift(c, day)).tolist()}
                         for c in range(self.n_leds)],
                "dimmed": {str(k): {"factor": f, "from_day": d} for k, (f, d) in self.dimmed.items()}}

    def save_truth(self, path, day: float = 0.0) -> None:
        """Write :meth:`truth_json` to ``path``."""
        with open(path, "w") as fh:
            json.dump(self.truth_json(day), fh, indent=2)
