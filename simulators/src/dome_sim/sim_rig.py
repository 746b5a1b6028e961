"""The one simulated dome: the same rig for calibration, capture and fiber measurement.

``dome calibrate daily --sim`` (:class:`dome_sim.targets.provider.SimCalibrationRig`)
and ``dome capture run --sim`` / ``dome fiber measure --sim``
(:func:`dome_sim.rigs.provide`) build their dome from :data:`SIM_RIG`, so a
calibration set measured on the simulated rig is the calibration of the rig
that captures: the same 150 LEDs at the same (seeded) mounting errors, beams
and radiances, the same 16 cameras and frame size, the same sensors.

The default frame size keeps ``make demo`` inside its 15 minutes on a
2-core machine; ``size_px=1300`` is the paper's 1300 x 1030.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from dome_sim.geodesic import paper_rig
from dome_sim.rig import Rig
from dome_sim.sensor import SensorModel

SIM_RIG = {"seed": 3, "size_px": 320, "n_leds": 150, "lens": True}
SENSORS = ("full", "linear")
# the fiber sensor head's manufacturing errors (dome_sim.sensor_head.SensorHeadSim), drawn from the seed
FIBER_HEAD = {"radius_error_mm": 0.03, "spot_jitter_px": 0.3}


def paper_sim_rig(seed: int = SIM_RIG["seed"], size_px: int = SIM_RIG["size_px"],
                  n_leds: int = SIM_RIG["n_leds"], lens: bool = SIM_RIG["lens"]) -> Rig:
    """The paper's geodesic dome (:func:`dome_sim.geodesic.paper_rig`) at the simulated rig's defaults:
    ``lens`` puts each camera behind its own 25 mm lens (:mod:`dome_sim.lens`), False gives pinholes."""
    return paper_rig(seed=int(seed), size_px=int(size_px), n_leds=int(n_leds), lens=bool(lens))


def calibration_sensor(cam, name: str, seed: int, noise: bool = True) -> SensorModel:
    """The calibration rig's model of camera ``cam`` for the rig option ``sensor``.

    ``full``: :meth:`SensorModel.from_camera` with its drawn defects, demosaicing (what
    ``sensor_effects("full")`` gives the capture's cameras); ``linear``: the capture's linear
    camera (:meth:`dome_sim.camera.SimCamera.expose`): linear response, no mosaic, vignetting,
    pixel non-uniformity or crosstalk, the same gain, black level and noise.
    """
    if name not in SENSORS:
        raise ValueError(f"rig option sensor={name!r}: choose one of {list(SENSORS)}")
    if name == "full":
        return SensorModel.from_camera(cam, seed=seed, demosaic=True, noise=noise)
    model = SensorModel.from_camera(cam, seed=seed, bayer=False, vignetting=False, nonlinear=False, noise=noise)
    return replace(model, crosstalk=np.eye(3), prnu_sigma=0.0, dark_counts_per_s=0.0)


def sensor_effects(name: str, noise: bool = True) -> dict | None:
    """Sensor settings for :class:`dome_sim.dome.SimulatedDome`.

    ``full``: the calibration rig's :class:`dome_sim.sensor.SensorModel` (crosstalk,
    vignetting, pixel non-uniformity, RGGB mosaic with bilinear demosaic, dark current,
    full well, non-linear response); ``linear``: the camera's linear model
    (:meth:`dome_sim.camera.SimCamera.expose`), None.
    """
    if name not in SENSORS:
        raise ValueError(f"rig option sensor={name!r}: choose one of {list(SENSORS)}")
    return {"demosaic": True, "noise": bool(noise)} if name == "full" else None
