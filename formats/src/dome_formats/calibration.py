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

from dome_formats.declare import Document, Field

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

# ---- radiometry.json, as processing reads it (skin_model.radiometry.calibration_file)

RADIOMETRY_CAMERA = Document("radiometry_camera", "One camera's raw counts to linear radiance", (
    Field("black_level", "array", "raw code of no light, per colour channel", unit="DN", of="number"),
    Field("response_b", "array", "b_1..b_J of the response y = sum_j b_j x^j (raw DN above black y of "
                                 "linear counts x); b_1 = 1; `[1.0]` is a linear sensor", of="number"),
    Field("usable_max_dn", "number", "the saturation threshold processing honours: a raw code at or above "
                                     "that pixel of that exposure is left out of the HDR merge "
                                     "(the manifest's `saturation` is the ADC's maximum, not this)",
          unit="DN"),
    Field("vignetting_k", "array", "k1, k2 of the flat field V(r) = 1 + k1 r^2 + k2 r^4, r = distance "
                                   "from the centre over the half-diagonal; processing divides by V; "
                                   "`[0, 0]` is none", of="number"),
    Field("vignetting_centre_rc", "array", "the flat field's centre (row, column)", unit="px", of="number"),
    Field("shape_hw", "array", "the frame size it was measured at (H, W); must be the session's",
          unit="px", of="integer"),
    Field("bit_depth", "integer", "ADC bits (the inverse response is tabulated for 2^bits codes)",
          unit="bit", required=False),
    Field("colour_matrix", "array", "3x3 M_c from this camera's linear, flat-fielded RGB to the set's "
                                    "common colour space, its gain included (row-major, applied as "
                                    "M_c @ rgb); null: M_ref / camera_gain (below)", of="array",
          nullable=True, required=False),
    Field("linearity_error", "number", "fit figure (EMVA 1288 linearity before correction); not used",
          required=False),
    Field("response_residual", "number", "fit figure; not used", required=False),
    Field("vignetting_residual", "number", "fit figure; not used", required=False),
), closed=False)

RADIOMETRY_DOC = Document("radiometry", f"{RADIOMETRY.name}: the processing radiometry model", (
    Field("schema", "string", "the file's schema", enum=(RADIOMETRY.schema,)),
    Field("reference_camera", "string", "the lights' reference camera (lights.json `meta.reference_camera`)"),
    Field("source", "string", "what wrote it", required=False),
    Field("cameras", "map", "per camera name; every camera of a session must be here", of=RADIOMETRY_CAMERA),
), closed=False)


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
