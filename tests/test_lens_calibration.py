"""The daily geometry step recovers the simulated lenses, and invents none on a distortion-free rig.

The simulated dome (``dome_sim.sim_rig``) at the demo's frame (320 x 254), with
and without its 25 mm lenses (:mod:`dome_sim.lens`: -0.5 % at the corner,
1.0 px at 320 px, each camera its own unit), is calibrated by the daily
routine's radiometry and geometry steps (ChArUco board on the fixture
positions, the full sensor model).  The corner error is the largest
difference, over the four frame corners, between the displacement the
calibrated ``dist`` gives and the true lens's (each with its own K).
"""

from dataclasses import replace

import numpy as np
import pytest

from dome_calibration import daily
from dome_calibration.state import DailyState
from dome_sim.targets.provider import SimCalibrationRig
from skin_model.geometry.lens import corner_displacement_px

pytestmark = pytest.mark.slow
CAMERAS = ("cam00", "cam03", "cam06", "cam09", "cam12", "cam15")    # the rows and sides of the dome
# measured at 320 px with the lens: worst 0.18 px over the 16 cameras in one noise draw
# (bench/lens_calibration.py), 0.27 px over these 6 in this test's (cam09), medians 0.12 and 0.10 px:
# corner localisation noise through 5-12 board views that stop short of the frame corners (k1 to
# ~10 %), a third of the lens's 1 px; 0 px on the pinhole rig, where Schwarz's criterion keeps the
# lens-free model for every camera (docs/calibration.md, "The lens model")
CORNER_ERROR_PX = 0.35


def _calibrate(lens: bool):
    rig = SimCalibrationRig(n_leds=4, fiber=False, lens=lens)
    design = rig.design()
    state = DailyState(replace(design, cameras={c: design.cameras[c] for c in CAMERAS}))
    plan = daily.DailyPlan()
    for step in (daily.step_radiometry, daily.step_geometry):
        result = step(rig, state, plan)
        assert result.ok, result.line()
    errors = {}
    for c, g in state.geometry.items():
        spec = rig.specs[c]
        true = corner_displacement_px(spec.intrinsics(), spec.dist, spec.width, spec.height)
        fitted = corner_displacement_px(g.K, g.dist, g.width, g.height)
        errors[c] = (float(np.linalg.norm(fitted - true, axis=1).max()),
                     float(np.linalg.norm(true, axis=1).max()), g.lens_model)
    return errors


def test_the_lens_is_recovered_at_the_frame_corners():
    errors = _calibrate(lens=True)
    print({c: tuple(round(x, 3) if isinstance(x, float) else x for x in e) for c, e in errors.items()})
    for c, (err, true_px, model) in errors.items():
        assert model == "k1" and true_px > 0.8          # the lens is there (1 px at 320) and found
        assert err < CORNER_ERROR_PX, c


def test_no_lens_is_invented_on_a_distortion_free_rig():
    errors = _calibrate(lens=False)
    print(errors)
    for c, (err, true_px, model) in errors.items():
        assert true_px < 1e-9                           # (rounding of K's inverse: 1e-14 px)
        # measured: no distortion kept for all 6 (so 0 px invented); the bound is the lensed one's
        assert model == "none" and err < CORNER_ERROR_PX, c
