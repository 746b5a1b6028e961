"""Calibration files carry a schema version; a reader refuses another, naming file, found and expected."""

from __future__ import annotations

import pytest

from dome_formats.calibration import (CALIBRATION_FILES, LIGHTS, CalibrationFile, SchemaVersionError,
                                      check_schema)


def test_no_two_calibration_files_share_a_name_or_a_schema():
    # a shared schema would let one file's reader take another's document without a word
    assert len({f.name for f in CALIBRATION_FILES}) == len(CALIBRATION_FILES)
    assert len({f.schema.rsplit("/", 1)[0] for f in CALIBRATION_FILES}) == len(CALIBRATION_FILES)


@pytest.mark.parametrize("file", CALIBRATION_FILES, ids=lambda f: f.name)
def test_each_file_reads_its_own_version_and_refuses_the_next_and_every_other_file(file):
    check_schema({"schema": file.schema}, file)
    name, version = file.schema.rsplit("/", 1)
    assert int(version) == file.version >= 1
    for wrong in [f"{name}/{file.version + 1}", *(f.schema for f in CALIBRATION_FILES if f is not file)]:
        with pytest.raises(SchemaVersionError, match=file.schema):
            check_schema({"schema": wrong}, file)
    with pytest.raises(SchemaVersionError, match="not a JSON object"):
        check_schema([file.schema], file)


def test_a_file_without_a_schema_key_reads_only_as_version_1():
    later = CalibrationFile("lights.json", "facedome.lights/2", "a later layout")
    with pytest.raises(SchemaVersionError, match="None"):
        check_schema({}, later)          # absent means version 1, which version 2's reader refuses


def test_a_file_of_another_version_is_refused_with_file_found_and_expected(tmp_path):
    check_schema({"schema": LIGHTS.schema}, LIGHTS)
    check_schema({}, LIGHTS)                   # written before the version key: version 1's layout
    with pytest.raises(SchemaVersionError) as err:
        check_schema({"schema": "facedome.lights/2"}, LIGHTS, tmp_path / "lights.json")
    text = str(err.value)
    assert str(tmp_path / "lights.json") in text and "facedome.lights/2" in text and LIGHTS.schema in text
