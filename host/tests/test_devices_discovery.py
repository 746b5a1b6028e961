"""The camera configuration: strict checks before anything is opened, and all-or-nothing opening."""

from __future__ import annotations

import sys
import types

import pytest

from dome_host.devices import discovery
from dome_host.devices.discovery import open_cameras, parse_camera_config, trigger_lines
from dome_host.errors import CameraError, UsageError

GOOD = {
    "cam00": {"backend": "aravis", "address": "192.168.10.100", "serial": "DOME00", "trigger_line": 0,
              "pixel_format": "Mono16", "roi_px": [0, 0, 640, 480], "trigger_source": "Line1"},
    "cam01": {"backend": "v4l2", "device": "/dev/video0", "width_px": 640, "height_px": 480,
              "trigger_line": 1, "exposure_unit_us": 100},
    "cam02": {"backend": "libcamera", "camera_num": 0, "width_px": 1456, "height_px": 1088,
              "trigger_line": 2, "raw_format": "R10",
              "trigger_param_path": "/sys/module/imx296/parameters/trigger_mode"},
}


def test_a_good_config_parses_into_typed_entries():
    entries = parse_camera_config(GOOD)
    assert [e.backend for e in entries.values()] == ["aravis", "v4l2", "libcamera"]
    assert entries["cam00"].option("address") == "192.168.10.100"
    assert trigger_lines(entries) == {"cam00": 0, "cam01": 1, "cam02": 2}


@pytest.mark.parametrize("name, change, message", [
    ("cam00", {"exposure": 5}, "unknown key 'exposure' for backend aravis"),
    ("cam00", {"device": "/dev/video1"}, "unknown key 'device' for backend aravis"),
    ("cam01", {"address": "10.0.0.1"}, "unknown key 'address' for backend v4l2"),
    ("cam00", {"backend": "gige"}, "backend 'gige' is not one of"),
    ("cam00", {"trigger_line": 16}, "outside 0..15"),
    ("cam00", {"trigger_line": "0"}, "is not a int"),
    ("cam00", {"trigger_line": True}, "is not a int"),
    ("cam00", {"roi_px": [0, 0, 640]}, "is not [x, y, width, height]"),
    ("cam01", {"width_px": 0}, "must be positive"),
    ("cam02", {"trigger_line": 0}, "trigger_line 0 is also given to camera cam00"),
    ("cam01", {"device": None}, "is not a str"),
])
def test_bad_configs_are_refused_naming_camera_and_key(name, change, message):
    config = {k: dict(v) for k, v in GOOD.items()}
    config[name].update(change)
    with pytest.raises(UsageError) as info:
        parse_camera_config(config)
    assert message in info.value.message and f"[{name}]" in info.value.message


def test_missing_keys_and_duplicates_are_refused():
    with pytest.raises(UsageError, match="missing trigger_line, address or serial"):
        parse_camera_config({"c": {"backend": "aravis"}})
    with pytest.raises(UsageError, match="missing device, width_px"):
        parse_camera_config({"c": {"backend": "v4l2", "trigger_line": 0}})
    twice = {"a": {"backend": "aravis", "address": "10.0.0.5", "trigger_line": 0},
             "b": {"backend": "aravis", "address": "10.0.0.5", "trigger_line": 1}}
    with pytest.raises(UsageError, match="address '10.0.0.5' is also given to camera a"):
        parse_camera_config(twice)
    with pytest.raises(UsageError, match="empty"):
        open_cameras({})


def test_the_unknown_key_error_lists_what_the_backend_takes():
    with pytest.raises(UsageError) as info:
        parse_camera_config({"c": {"backend": "libcamera", "camera_num": 0, "width_px": 1, "height_px": 1,
                                   "trigger_line": 0, "serial": "x"}})
    assert "raw_format" in info.value.hint and "camera_num" in info.value.hint


def test_opening_is_all_or_nothing(monkeypatch):
    closed = []

    class Opened:
        def __init__(self, name):
            self.name = name

        def close(self):
            closed.append(self.name)

    def fake_open(entry):
        if entry.backend == "libcamera":
            raise CameraError(f"camera {entry.name} did not answer")
        return Opened(entry.name)

    monkeypatch.setattr(discovery, "_open_one", fake_open)
    with pytest.raises(CameraError, match="cam02 did not answer"):
        open_cameras(GOOD)
    assert closed == ["cam00", "cam01"]


def test_entries_reach_the_backends_settings(monkeypatch):
    module = types.ModuleType("picamera2")
    made = []

    class Picamera2:
        def __init__(self, num):
            made.append(num)
            self.camera_properties = {"Model": "imx296"}

    module.Picamera2 = Picamera2
    monkeypatch.setitem(sys.modules, "picamera2", module)
    cams = open_cameras({"cam02": GOOD["cam02"]})
    cam = cams["cam02"]
    assert made == [0] and cam.settings.raw_format == "R10" and cam.info.width == 1456
    assert cam.settings.trigger_param_path.endswith("imx296/parameters/trigger_mode")
