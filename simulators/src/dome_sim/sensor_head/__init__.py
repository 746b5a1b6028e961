"""Simulated fiber sensor head (Weyrich 2006, Sec. 5.4) with ground truth.

* :mod:`.layout` -- the 28-fiber line and the calibration file it writes;
* :mod:`.media` -- per-channel skin media and their Monte Carlo profiles
  averaged over each fiber core, with contact-pressure compression;
* :mod:`.head` -- the head (vacuum, source LED) and the fiber camera.

Runtime code (``fiber_sensor``) never imports this package; it reads the
calibration file and drives ``SensorHeadSim.head`` and ``.camera`` through
the same methods as the hardware drivers.

References
----------
.. [1] T. Weyrich et al., "Analysis of Human Faces using a
   Measurement-Based Skin Reflectance Model", SIGGRAPH 2006, Sec. 5.4.
"""

from dome_sim.sensor_head.head import FiberCamera, HeadTruth, SensorHeadSim, SensorParams, SimHead
from dome_sim.sensor_head.layout import CALIBRATION_SCHEMA, FiberLayout, default_layout
from dome_sim.sensor_head.media import (
    TABLE1,
    FiberProfileTruth,
    SkinMedia,
    draw_site_media,
    fiber_averaged_profile,
    nominal_media,
)

__all__ = [
    "CALIBRATION_SCHEMA",
    "TABLE1",
    "FiberCamera",
    "FiberLayout",
    "FiberProfileTruth",
    "HeadTruth",
    "SensorHeadSim",
    "SensorParams",
    "SimHead",
    "SkinMedia",
    "default_layout",
    "draw_site_media",
    "fiber_averaged_profile",
    "nominal_media",
]
