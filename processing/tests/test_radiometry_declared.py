"""radiometry.json as declared in dome_formats (the docs table) is what processing writes and reads."""

import numpy as np
import pytest

from dome_formats.calibration import RADIOMETRY_DOC
from dome_formats.declare import check, json_schema
from skin_model.errors import CalibrationError
from skin_model.radiometry import CameraRadiometry, RadiometrySet

SCHEMA = json_schema({"radiometry.json": RADIOMETRY_DOC}, "test", "radiometry")
ROOT = {"$ref": "#/$defs/radiometry"}


def _written():
    radio = CameraRadiometry(np.full(3, 64.0), np.array([1.0, -2e-6]), 3846.99, (-0.1, 0.02), (120.0, 160.0),
                             (240, 320), 0.04, 0.005, 0.001, 12)
    matrix = np.eye(3) + 0.01
    return RadiometrySet({"cam00": radio, "cam01": radio}, {"cam00": matrix}, "cam00", "test").to_json()


def test_what_processing_writes_fits_the_declaration():
    doc = _written()
    assert check(doc, ROOT, SCHEMA) == []
    assert doc["cameras"]["cam01"]["colour_matrix"] is None      # declared nullable: no matrix measured


@pytest.mark.parametrize("key", ["usable_max_dn", "response_b", "shape_hw"])
def test_a_required_key_is_required_by_both(key):
    doc = _written()
    del doc["cameras"]["cam00"][key]
    assert any(f"lacks {key!r}" in p for p in check(doc, ROOT, SCHEMA))
    with pytest.raises(CalibrationError, match="not a camera radiometry"):
        RadiometrySet.from_json(doc)


def test_every_key_the_reader_knows_is_declared():
    declared = set(RADIOMETRY_DOC.field("cameras").of.names)
    assert set(_written()["cameras"]["cam00"]) == declared
