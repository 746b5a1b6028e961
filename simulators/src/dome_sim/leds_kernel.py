"""The irradiance one LED of :class:`dome_sim.leds.LedModel` puts on a plane, as one compiled pass.

The daily calibration's Fluorilon step images the target under every LED
from several cameras (~4,200 images at 150 LEDs); each image needs the
LED's irradiance at every target point the camera sees.  :func:`plane_irradiance`
is :meth:`LedModel.towards` followed by Lambert's cosine on the plane, the
same formula (the tests compare the two), without the NumPy temporaries::

    E = I0 * drift * cos(theta)^p * max(1 + a_u (d . u) + a_v (d . v), 0) * max(wi . n, 0) / |P - p|^2

with ``d = -wi`` the emission direction, zero behind the LED (``d . aim <= 0``).
It runs on one thread: the calibration calls it thousands of times on ~30k
points each, where a parallel region's start costs more than it saves (and
on a loaded machine much more: 33 ms against 4 ms a call, measured).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def plane_irradiance(points_mm, normal, led_mm, aim, u, v, exponent, asym_u, asym_v, intensity):
    """Irradiance (N, C) at ``points_mm`` (N, 3) on a plane of unit ``normal`` (3,) from one LED.

    ``intensity`` (C,) is the LED's on-axis radiant intensity of the day (I0 times drift).
    """
    n = points_mm.shape[0]
    out = np.zeros((n, intensity.shape[0]))
    for i in range(n):
        tx = led_mm[0] - points_mm[i, 0]
        ty = led_mm[1] - points_mm[i, 1]
        tz = led_mm[2] - points_mm[i, 2]
        d2 = tx * tx + ty * ty + tz * tz
        inv = 1.0 / np.sqrt(d2)
        wx, wy, wz = tx * inv, ty * inv, tz * inv
        cos_t = -(wx * aim[0] + wy * aim[1] + wz * aim[2])
        cos_i = wx * normal[0] + wy * normal[1] + wz * normal[2]
        if cos_t <= 0.0 or cos_i <= 0.0:
            continue
        tilt = 1.0 - asym_u * (wx * u[0] + wy * u[1] + wz * u[2]) - asym_v * (wx * v[0] + wy * v[1] + wz * v[2])
        if tilt <= 0.0:
            continue
        scale = cos_t ** exponent * tilt * cos_i / d2
        for c in range(intensity.shape[0]):
            out[i, c] = intensity[c] * scale
    return out
