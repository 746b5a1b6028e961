"""Every calibration file's reader checks its schema version and names file, found and expected."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dome_calibration.fiber import SENSOR_SCHEMA, read_fiber_json
from dome_calibration.store import read_cameras_doc, read_qc, write_calibration
from dome_formats.calibration import CAMERAS, FIBER_DAILY, FIBER_SENSOR, LIGHTS, QC, SchemaVersionError
from fiber_sensor.calibration import SCHEMA as MEASUREMENT_SCHEMA
from skin_model.errors import CalibrationError
from skin_model.io.calibration import LightCalibration, read_camera_levels, read_cameras


def _lights() -> LightCalibration:
    return LightCalibration({0: np.zeros(3) + 500.0}, {0: np.ones(3)}, {"cam00": 1.0}, {})


def _camera() -> dict:
    return {"name": "cam00", "width": 8, "height": 6, "K": np.eye(3).tolist(), "R": np.eye(3).tolist(),
            "t_mm": [0, 0, 500], "black_level": 64, "saturation": 4000, "trigger_line": 0}


def test_a_written_set_carries_every_files_version_and_reads_back(tmp_path):
    folder = write_calibration(tmp_path, _lights(), {"cameras": [_camera()]}, {"verdict": "pass"})
    for file in (LIGHTS, CAMERAS, QC):
        assert json.loads((folder / file.name).read_text())["schema"] == file.schema
    assert LightCalibration.read(folder / LIGHTS.name).camera_gain == {"cam00": 1.0}
    assert set(read_cameras(folder / CAMERAS.name)) == {"cam00"}
    assert read_camera_levels(folder / CAMERAS.name) == {"cam00": (64, 4000)}
    assert read_qc(folder)["verdict"] == "pass" and read_cameras_doc(folder)["cameras"][0]["name"] == "cam00"


@pytest.mark.parametrize("file", [LIGHTS, CAMERAS])
def test_processing_refuses_lights_and_cameras_of_another_version(tmp_path, file):
    folder = write_calibration(tmp_path, _lights(), {"cameras": [_camera()]}, {"verdict": "pass"})
    path = folder / file.name
    doc = json.loads(path.read_text())
    path.write_text(json.dumps({**doc, "schema": file.schema[:-1] + "9"}))
    reader = LightCalibration.read if file is LIGHTS else read_cameras
    with pytest.raises(CalibrationError) as err:
        reader(path)
    assert str(path) in str(err.value) and file.schema[:-1] + "9" in str(err.value) and file.schema in str(err.value)


def test_calibration_refuses_qc_cameras_and_fiber_files_of_another_version(tmp_path):
    folder = write_calibration(tmp_path, _lights(), {"cameras": [_camera()]}, {"verdict": "pass"})
    (folder / QC.name).write_text(json.dumps({"schema": "facedome.calibration-qc/2"}))
    with pytest.raises(SchemaVersionError, match="calibration-qc/2"):
        read_qc(folder)
    (folder / CAMERAS.name).write_text(json.dumps({"schema": "facedome.cameras/0", "cameras": []}))
    with pytest.raises(SchemaVersionError, match="cameras/0"):
        read_cameras_doc(folder)
    (folder / FIBER_DAILY.name).write_text(json.dumps({"schema": "facedome.fiber-daily/7"}))
    with pytest.raises(SchemaVersionError, match=FIBER_DAILY.schema):
        read_fiber_json(folder / FIBER_DAILY.name)


def test_the_fiber_measurement_reads_the_version_dome_formats_declares():
    # fiber_sensor does not depend on dome_formats; this keeps its reader's literal the declared one
    assert MEASUREMENT_SCHEMA == SENSOR_SCHEMA == FIBER_SENSOR.schema
