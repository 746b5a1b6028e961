"""The light of a render: one calibrated dome LED, or a distant environment.

A dome LED is a point source (Weyrich 2006, Eq. 8 read forwards): the
irradiance at a surface point is ``E = I(w) cos(theta_i) / d^2``, with the
LED's calibrated on-axis radiant intensity ``I`` per colour channel and, where
the daily calibration fitted one, its beam-spread polynomial
(:class:`skin_model.io.calibration.BeamSpread`) along the emission direction
``w = -omega_i``.  Both come from ``lights.json`` of the calibration set
(:class:`skin_model.io.calibration.LightCalibration`), in the reference
camera's units, so a render is in the units processing divides by.

An environment is a set of distant sources, each a direction and a radiance
times solid angle (the irradiance it gives a surface facing it), for example
a latitude-longitude map reduced by :func:`environment_from_latlong`.

Every light answers :meth:`towards`: per surface point the unit vector to
the light, the intensity reaching it (before the cosine) and the position a
shadow map is seen from.

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Sec. 5, Eq. 8.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skin_model.io.calibration import BeamSpread, LightCalibration

__all__ = ["PointLight", "DistantLight", "point_light_of_led", "environment_from_latlong"]


@dataclass(frozen=True)
class PointLight:
    """An isotropic-or-beamed point source.

    Attributes
    ----------
    position_mm : ndarray of shape (3,)
    intensity : ndarray of shape (C,), radiant intensity on the beam axis
    beam : BeamSpread or None, relative intensity by emission direction
    name : str
    """

    position_mm: np.ndarray
    intensity: np.ndarray
    beam: BeamSpread | None = None
    name: str = "led"

    def towards(self, points_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unit vectors to the light (N, 3) and the irradiance on a surface facing it, I(w) / d^2 (N, C)."""
        to = self.position_mm[None, :] - points_mm
        d2 = np.maximum(np.einsum("nc,nc->n", to, to), 1e-12)
        wi = to / np.sqrt(d2)[:, None]
        i = np.broadcast_to(self.intensity, (len(points_mm), len(self.intensity)))
        if self.beam is not None:
            i = i * self.beam(-wi)                     # the emission direction is -omega_i
        return wi, i / d2[:, None]                     # Weyrich 2006, Eq. 8 without the cosine

    def shadow_eye(self, centre_mm: np.ndarray) -> np.ndarray:
        """Where a shadow map of this light is seen from."""
        return self.position_mm


@dataclass(frozen=True)
class DistantLight:
    """A source at infinity: ``direction`` (3,) unit, towards the light; ``irradiance`` (C,) normal to it."""

    direction: np.ndarray
    irradiance: np.ndarray
    name: str = "distant"

    def towards(self, points_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = len(points_mm)
        return (np.broadcast_to(self.direction, (n, 3)).copy(),
                np.broadcast_to(self.irradiance, (n, len(self.irradiance))).copy())

    def shadow_eye(self, centre_mm: np.ndarray) -> np.ndarray:
        """A far point along the direction (10 m): the shadow map's projection is nearly parallel."""
        return np.asarray(centre_mm, float) + 1.0e4 * self.direction


def point_light_of_led(lights: LightCalibration, led: int) -> PointLight:
    """The calibrated point source of LED channel ``led``; KeyError names the LEDs there are."""
    if led not in lights.positions_mm:
        raise KeyError(f"LED {led} is not in the calibration (it has {len(lights.positions_mm)} LEDs: "
                       f"{sorted(lights.positions_mm)[:8]}...)")
    return PointLight(np.asarray(lights.positions_mm[led], float), np.asarray(lights.intensity[led], float),
                      lights.beam.get(led), name=f"led{led}")


def environment_from_latlong(radiance: np.ndarray, n_lights: int = 64) -> list[DistantLight]:
    """A latitude-longitude radiance map (H, W, C) as ``n_lights`` distant lights of equal solid angle.

    Row 0 is straight up (+y), column 0 looks along -z and columns turn
    towards +x (the dome frame: the face looks along +z).  The map is cut into
    ``n_lights`` bands of equal solid angle in latitude and longitude; each
    light carries its band's radiance integrated over the band's solid angle.
    """
    L = np.asarray(radiance, np.float64)
    H, W, C = L.shape
    theta = (np.arange(H) + 0.5) / H * np.pi                  # polar angle from +y
    phi = (np.arange(W) + 0.5) / W * 2 * np.pi
    d_omega = (np.pi / H) * (2 * np.pi / W) * np.sin(theta)   # solid angle of each texel row
    n_lights = max(1, int(n_lights))
    rows = max(d for d in range(1, int(np.sqrt(n_lights / 2)) + 1) if n_lights % d == 0) if n_lights > 1 else 1
    cols = n_lights // rows                                   # rows x cols = n_lights exactly
    cos_edges = np.linspace(1.0, -1.0, rows + 1)              # equal solid angle bands
    row_band = np.clip(np.searchsorted(-cos_edges, -np.cos(theta)) - 1, 0, rows - 1)
    col_band = np.minimum((np.arange(W) * cols) // W, cols - 1)
    out = []
    for rb in range(rows):
        for cb in range(cols):
            r, c = row_band == rb, col_band == cb
            w = d_omega[r][:, None] * np.ones(c.sum())[None, :]
            if w.sum() <= 0:
                continue
            e = np.einsum("rw,rwc->c", w, L[r][:, c])
            t = np.average(np.repeat(theta[r], c.sum()), weights=w.ravel())
            p = np.average(np.tile(phi[c], r.sum()), weights=w.ravel())
            d = np.array([np.sin(t) * np.sin(p), np.cos(t), -np.sin(t) * np.cos(p)])
            out.append(DistantLight(d / np.linalg.norm(d), e, name=f"env{rb}.{cb}"))
    return out
