"""Subsurface fiber sensor (Weyrich 2006, Sec. 5.4): sequence to R(r) to sigma_tr.

* :mod:`.calibration` -- the fiber calibration file (geometry, response);
* :mod:`.sequence` -- settle, source on, 23 brackets, source off; darks;
* :mod:`.adaptive` -- stop the brackets once every fiber is well exposed;
* :mod:`.bracket_plan` -- only the brackets a site's dynamic range needs, within a budget;
* :mod:`.hdr` -- dark-subtracted, noise-weighted bracket merge;
* :mod:`.spots` -- find and integrate the 28 fiber spots;
* :mod:`.profile` -- R(r) in mm^-2 with per-fiber uncertainty;
* :mod:`.measure` -- one site end to end, with its files;
* :mod:`.statistics` -- Table 1 and sigma_tr_avg.

References
----------
.. [1] T. Weyrich et al., "Analysis of Human Faces using a
   Measurement-Based Skin Reflectance Model", SIGGRAPH 2006, Sec. 5.4.
"""

from fiber_sensor.adaptive import WellExposedStop
from fiber_sensor.calibration import CameraNoise, FiberCalibration, read_fiber_calibration
from fiber_sensor.hdr import BLACK, SATURATED, HdrImage, merge_brackets
from fiber_sensor.measure import SiteResult, load_site_record, measure_site, process_brackets
from fiber_sensor.profile import FiberProfile, radial_profile, read_profile_csv, write_profile_csv
from fiber_sensor.sequence import (
    N_BRACKETS,
    T0_S,
    Brackets,
    VacuumError,
    VacuumLostError,
    bracket_exposures_s,
    capture_darks,
    run_brackets,
)
from fiber_sensor.spots import SpotMeasurement, find_spots, integrate_spots, measure_spots
from fiber_sensor.statistics import (
    SITES,
    SiteRecord,
    TranslucencyTable,
    sigma_tr_average,
    translucency_table,
)

__all__ = [
    "BLACK", "N_BRACKETS", "SATURATED", "SITES", "T0_S",
    "Brackets", "CameraNoise", "FiberCalibration", "FiberProfile", "HdrImage", "SiteRecord",
    "SiteResult", "SpotMeasurement", "TranslucencyTable", "VacuumError", "VacuumLostError",
    "WellExposedStop",
    "bracket_exposures_s", "capture_darks", "find_spots", "integrate_spots", "load_site_record",
    "measure_site", "measure_spots", "merge_brackets", "process_brackets", "radial_profile",
    "read_fiber_calibration", "read_profile_csv", "run_brackets", "sigma_tr_average",
    "translucency_table", "write_profile_csv",
]
