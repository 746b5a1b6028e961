"""Calibration targets for the simulated dome and the rig the daily calibration drives.

* :mod:`.planar` -- Fluorilon, ChArUco board and colour chart as textured Lambertian planes;
* :mod:`.fiber` -- the fiber sensor head's dark frames and reference measurements;
* :mod:`.provider` -- :class:`SimCalibrationRig`, the ``dome.rigs`` provider ``sim``.
"""
