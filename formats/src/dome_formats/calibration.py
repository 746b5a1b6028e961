"""The calibration set's files: their names and schema versions, declared once, and the version check.

A calibration set is a folder ``<store>/calibration/<UTC time>/``.  Every
JSON file in it carries ``"schema": "<name>/<version>"``; its reader calls
:func:`check_schema` before reading anything else, so a file of another
version is refused with a message that names the file, the version found and
the version expected.  Files written before the version key existed have the
layout of version 1 and read as it (a missing ``schema`` means version 1).

References
----------
libcamera's tuning files: calibration as versioned per-device documents.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

CALIBRATION_DIR = "calibration"
FAILED_SUFFIX = "-failed"


@dataclass(frozen=True)
class CalibrationFile:
    """One file of a calibration set: its name and the schema its readers expect."""

    name: str
    schema: str
    meaning: str

    @property
    def version(self) -> int:
        return int(self.schema.rsplit("/", 1)[1])


LIGHTS = CalibrationFile("lights.json", "facedome.lights/1",
                         "LED positions, radiance and beam, camera relative gains")
CAMERAS = CalibrationFile("cameras.json", "facedome.cameras/1",
                          "camera geometry, levels, per-camera response and colour")
RADIOMETRY = CalibrationFile("radiometry.json", "facedome.radiometry/1",
                             "the processing radiometry model (applied before Eq. 8)")
QC = CalibrationFile("qc.json", "facedome.calibration-qc/1",
                     "residuals, flagged LEDs, the steps' verdicts, validity")
FIBER_DAILY = CalibrationFile("fiber.json", "facedome.fiber-daily/1",
                              "the daily fiber calibration (dark model, spots, radii, phantoms)")
FIBER_SENSOR = CalibrationFile("fiber-sensor.json", "facedome.fiber-calibration/1",
                               "the file the fiber measurement reads")

CALIBRATION_FILES = (LIGHTS, CAMERAS, RADIOMETRY, QC, FIBER_DAILY, FIBER_SENSOR)


class SchemaVersionError(ValueError):
    """A calibration file of a schema or version its reader does not read."""


def check_schema(doc: dict, file: CalibrationFile, path: Path | str | None = None) -> None:
    """Refuse ``doc`` unless it is ``file``'s schema and version (absent: version 1)."""
    where = str(path) if path is not None else file.name
    if not isinstance(doc, dict):
        raise SchemaVersionError(f"{where} is not a JSON object; expected a {file.schema} document")
    found = doc.get("schema")
    if found is None and file.version == 1:
        return
    if found != file.schema:
        raise SchemaVersionError(
            f"{where} has schema {found!r}; this software reads {file.schema!r}. Nothing was read: "
            f"use a calibration set written by this version (rerun `dome calibrate daily`), or the "
            f"software version that wrote it")
