"""Calibration files carry a schema version; a reader refuses another, naming file, found and expected."""

from __future__ import annotations

import pytest

from dome_formats.calibration import CALIBRATION_FILES, LIGHTS, SchemaVersionError, check_schema


def test_every_calibration_file_has_a_distinct_name_and_versioned_schema():
    assert len({f.name for f in CALIBRATION_FILES}) == len(CALIBRATION_FILES)
    assert all(f.version >= 1 and f.schema.startswith("facedome.") for f in CALIBRATION_FILES)


def test_a_file_of_another_version_is_refused_with_file_found_and_expected(tmp_path):
    check_schema({"schema": LIGHTS.schema}, LIGHTS)
    check_schema({}, LIGHTS)                   # written before the version key: version 1's layout
    with pytest.raises(SchemaVersionError) as err:
        check_schema({"schema": "facedome.lights/2"}, LIGHTS, tmp_path / "lights.json")
    text = str(err.value)
    assert str(tmp_path / "lights.json") in text and "facedome.lights/2" in text and LIGHTS.schema in text
