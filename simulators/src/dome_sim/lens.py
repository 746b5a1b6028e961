"""The simulated cameras' lens: a 25 mm C-mount machine-vision lens on a 2/3-inch sensor.

The dome's 16 cameras (Weyrich 2006, Section 5) have the project's 1300 x 1030
frame (``dome_sim.geodesic.FULL_WIDTH_PX``): a 2/3-inch machine-vision sensor of
6.7 um pixels, 8.7 x 6.9 mm.  The simulated
dome's field of view, 330 mm across at 1050 mm (``dome_sim.geodesic.paper_rig``),
gives a focal length of 4136 px = 27.7 mm on that sensor: the lens of this rig
is a 25 mm f/1.4 2/3-inch C-mount fixed-focal lens (the class of e.g. the
Computar M2514-MP2 or the Fujinon HF25HA-1B), not a 12-16 mm one, whose field
would be twice as wide as the head.  Lenses of that class are specified with
a barrel (negative) distortion of a few tenths of a per cent at the corner
of the 2/3-inch format; the simulated lens takes -0.5 % at the frame corner
(the pessimistic end of that range, not one datasheet's value: none is held
here), i.e. 4.2 px at the corner of 1300 x 1030 and 1.0 px at the 320 x 254
of ``make demo``.

Brown-Conrady terms in OpenCV's order and convention
(:mod:`skin_model.geometry.lens`): ``k1`` sets the -0.5 % at the corner's
normalised radius r_c = 0.2003 (k1 r_c^2 = -0.005); ``k2`` and ``k3`` of a lens
this narrow are invisible (k2 r_c^4 < 2e-4 for |k2| < 0.1); the decentering
terms ``p1, p2`` of an assembled lens are of order 1e-4.  Each camera's
lens differs (manufacturing spread, seeded): k1 by 8 % (one sigma), k2 by
0.05, p1 and p2 by 1e-4.  Because the model acts on normalised coordinates
and the rig's focal length scales with its width, the same lens at any frame
size displaces pixels in proportion to the frame.

References
----------
Brown, "Decentering distortion of lenses", Photogrammetric Engineering 32(3), 1966;
Weyrich et al., "Analysis of human faces using a measurement-based skin reflectance
model", SIGGRAPH 2006, Section 5 (the dome).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LensDesign:
    """A lens type's nominal Brown-Conrady terms and the spread between units (one sigma)."""

    name: str
    k1: float
    k2: float
    k1_spread: float                 # relative
    k2_spread: float                 # absolute
    p_spread: float                  # absolute, p1 and p2 alike

    def units(self, n: int, rng: np.random.Generator) -> list[tuple[float, float, float, float, float]]:
        """``n`` lenses of this type, each its ``dist`` (k1, k2, p1, p2, k3) in OpenCV's order."""
        out = []
        for _ in range(n):
            k1 = self.k1 * (1.0 + self.k1_spread * rng.standard_normal())
            k2 = self.k2 + self.k2_spread * rng.standard_normal()
            p1, p2 = self.p_spread * rng.standard_normal(2)
            out.append((float(k1), float(k2), float(p1), float(p2), 0.0))
        return out


# -0.5 % at the corner radius 0.2003 of the rig's normalised frame: k1 = -0.005 / 0.2003^2
LENS_25MM = LensDesign(name="25 mm f/1.4 2/3-inch C-mount machine-vision lens", k1=-0.125, k2=0.0,
                       k1_spread=0.08, k2_spread=0.05, p_spread=1.0e-4)


def camera_lenses(seed: int, n_cameras: int, design: LensDesign = LENS_25MM):
    """The lens of each of ``n_cameras`` cameras of the rig of ``seed`` (its own random stream, so a
    rig with and without lenses has the same mounting errors, gains and LEDs)."""
    return design.units(n_cameras, np.random.default_rng([int(seed), 0x1E25]))
