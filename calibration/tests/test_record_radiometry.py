"""The daily run writes radiometry.json, the file processing reads before Eq. 8, and processing reads it back."""

import numpy as np

from dome_calibration.daily import StepResult
from dome_calibration.geometry import CameraGeometry
from dome_calibration.radiometry import CameraRadiometry
from dome_calibration.record import calibration_documents
from dome_calibration.state import DailyState
from dome_calibration.rig import RigDesign
from dome_calibration.store import write_calibration
from skin_model.io.calibration import LightCalibration
from skin_model.radiometry import RADIOMETRY_FILE, read_radiometry


def test_a_daily_set_carries_the_radiometry_processing_reads(tmp_path):
    names = ["cam00", "cam01"]
    design = RigDesign({c: {"width": 32, "height": 24, "bit_depth": 12, "trigger_line": i}
                        for i, c in enumerate(names)}, {0: np.array([0.0, 0.0, 900.0])}, "cam00")
    geo = {c: CameraGeometry(c, np.diag([50.0, 50.0, 1.0]), np.zeros(5), np.eye(3), np.array([0.0, 0.0, 500.0]),
                             32, 24, 0.1, 4, 100, np.zeros((0, 2))) for c in names}
    radio = {c: CameraRadiometry(np.full(3, 64.0), np.array([1.0, -1e-5]), 3800.0, (-0.3, 0.04), (11.5, 15.5),
                                 (24, 32)) for c in names}
    mats = {"cam00": np.eye(3) * 2e-6}                 # cam01 did not see the chart
    lights = LightCalibration({0: np.array([0.0, 0.0, 900.0])}, {0: np.ones(3)}, {"cam00": 1.0, "cam01": 0.9}, {})
    state = DailyState(design, geometry=geo, radiometry=radio, colour=mats, lights=lights)
    lights, cams, extra, qc = calibration_documents(state, [StepResult("radiometry", True)])
    folder = write_calibration(tmp_path, lights, cams, qc, extra)
    assert (folder / RADIOMETRY_FILE).exists()
    back = read_radiometry(folder)
    assert back.reference_camera == "cam00" and set(back.cameras) == set(names)
    np.testing.assert_allclose(back.cameras["cam01"].response_b, [1.0, -1e-5])
    assert set(back.colour_matrix) == {"cam00"}
