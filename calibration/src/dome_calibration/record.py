"""The files one daily run writes: cameras.json (geometry, levels, radiometry, colour), radiometry.json,
qc.json, fiber.json.

``radiometry.json`` (:mod:`skin_model.radiometry.calibration_file`, schema
``facedome.radiometry/1``) is what processing applies before Eq. 8: every
camera's black level, response, usable maximum, flat field and colour matrix.

``cameras.json`` keeps the keys processing reads (``name, width, height, K,
R, t_mm, black_level, saturation, trigger_line``) and adds, per camera,
``dist`` (OpenCV k1 k2 p1 p2 k3), ``reprojection_rms_px``, ``radiometry``
(:class:`~dome_calibration.radiometry.CameraRadiometry`) and
``colour_matrix`` (3x3, camera linear RGB to the common space).
``saturation`` is the usable maximum that the response step measured.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dome_calibration.fiber import read_fiber_json
from dome_calibration.geometry import CameraGeometry
from dome_calibration.radiometry import CameraRadiometry
from dome_calibration.state import DailyState
from dome_calibration.step_result import StepResult
from dome_calibration.store import read_cameras_doc, read_qc
from dome_formats.calibration import FIBER_DAILY, FIBER_SENSOR, LIGHTS
from skin_model.io.calibration import LightCalibration
from skin_model.radiometry import RADIOMETRY_FILE, RadiometrySet


def inherit(state: DailyState, folder: Path, run: set) -> list[str]:
    """Fill ``state`` with the parts of set ``folder`` that the steps in ``run`` will not measure."""
    cams = read_cameras_doc(folder)["cameras"]
    parts = []
    if "radiometry" not in run:
        state.radiometry = {c["name"]: CameraRadiometry.from_json(c["radiometry"]) for c in cams}
        old_qc = read_qc(folder).get("radiometry_qc", {})
        state.radiometry_qc = {c: {"response_curve": curve} for c, curve in old_qc.items()}
        parts.append("radiometry")
    if "geometry" not in run:
        state.geometry = {c["name"]: CameraGeometry(
            c["name"], np.asarray(c["K"]), np.asarray(c.get("dist", np.zeros(5))), np.asarray(c["R"]),
            np.asarray(c["t_mm"]), c["width"], c["height"], c.get("reprojection_rms_px", float("nan")),
            c.get("views", 0), c.get("corners", 0), np.zeros((0, 2)),
            c.get("lens_model", "k1, k2")) for c in cams}          # sets before the lens model: k1, k2 fitted
        parts.append("geometry")
    if "colour" not in run:
        state.colour = {c["name"]: np.asarray(c["colour_matrix"]) for c in cams if "colour_matrix" in c}
        parts.append("colour")
    if "lights" not in run:
        state.lights = LightCalibration.read(Path(folder) / LIGHTS.name)
        state.lights_report = None
        parts.append("lights")
    if "fiber" not in run and (Path(folder) / FIBER_DAILY.name).exists():
        state.fiber = read_fiber_json(Path(folder) / FIBER_DAILY.name)
        parts.append("fiber")
    return parts


def calibration_documents(state: DailyState, results: list[StepResult]) -> tuple:
    """(lights, cameras_doc, extra files, qc) from a daily run's state and step results."""
    design = state.design
    lights = state.lights
    cams = []
    for name, g in state.geometry.items():
        radio = state.radiometry[name]
        doc = g.to_json()
        doc.update({"black_level": int(round(float(np.mean(radio.black_level)))),
                    "saturation": int(np.floor(radio.usable_max_dn)),
                    "trigger_line": design.cameras[name].get("trigger_line"),
                    "radiometry": radio.to_json()})
        if name in state.colour:
            doc["colour_matrix"] = state.colour[name].tolist()
        cams.append(doc)
    cameras_doc = {"source": "dome calibrate daily", "cameras": cams}
    report = state.lights_report
    flagged = list(report.flagged) if report is not None else []
    if state.drift is not None:
        flagged += list(state.drift.flagged)
    qc = {"verdict": "pass", "steps": [r.to_json() for r in results],
          "flagged_leds": [[int(l), why] for l, why in flagged],
          "led_residual_rms": {str(l): f.residual_rms for l, f in report.fits.items()} if report else {},
          "rig": design.meta,
          "radiometry_qc": {c: q["response_curve"] for c, q in state.radiometry_qc.items()}}
    # the file processing reads before Eq. 8 (schema dome_formats.calibration.RADIOMETRY)
    extra = {RADIOMETRY_FILE: RadiometrySet(dict(state.radiometry), dict(state.colour),
                                            design.reference_camera, "dome calibrate daily").to_json()}
    if state.fiber is not None:
        extra[FIBER_DAILY.name] = state.fiber.to_json()
        if state.fiber.sensor:
            # the file fiber_sensor.measure reads (schema facedome.fiber-calibration/1)
            extra[FIBER_SENSOR.name] = state.fiber.sensor_json()
    return lights, cameras_doc, extra, qc
