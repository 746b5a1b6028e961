"""The libcamera backend against a fake picamera2 module (picamera2 cannot be installed here).

The fake is injected into ``sys.modules`` and implements the picamera2
calls the backend makes: ``Picamera2(camera_num)``, ``camera_properties``,
``create_still_configuration(raw=..., buffer_count=..., queue=...)``,
``configure``, ``set_controls``, ``start``/``stop``/``close``,
``capture_request(wait=False)`` with ``wait(job, timeout)`` and a completed
request's ``get_metadata``, ``make_array("raw")``, ``release`` and, where
the libcamera request is reachable, the raw buffer's sequence number.
"""

from __future__ import annotations

import sys
import threading
import types
from types import SimpleNamespace

import numpy as np
import pytest

from dome_host.devices.camera import FrameStatus, TriggerInfo, TriggerMode
from dome_host.devices.libcamera import LibcameraCamera, LibcameraSettings, parse_raw_format
from dome_host.errors import CameraError

W, H, STRIDE = 6, 4, 16          # a raw row of 6 uint16 samples padded to 16 bytes


class FakeRequest:
    def __init__(self, cam, md, sequence, raw):
        self._md, self._raw, self.released = md, raw, False
        if sequence is not None:
            self.request = SimpleNamespace(buffers={cam.stream_map["raw"]: SimpleNamespace(
                metadata=SimpleNamespace(sequence=sequence))})

    def get_metadata(self):
        return dict(self._md)

    def make_array(self, name):
        assert name == "raw"
        return self._raw

    def release(self):
        self.released = True


class FakePicamera2:
    instances: list = []

    def __init__(self, camera_num=0):
        self.camera_num = camera_num
        self.camera_properties = {"Model": "imx296"}
        self.stream_map = {"raw": object()}
        self.controls_log, self.started, self.script = [], False, []
        self.config = None
        FakePicamera2.instances.append(self)

    def create_still_configuration(self, main=None, raw=None, buffer_count=1, queue=True):
        return {"raw": raw, "buffer_count": buffer_count, "queue": queue}

    def configure(self, config):
        self.config = config

    def set_controls(self, controls):
        self.controls_log.append(dict(controls))

    def start(self):
        self.started = True

    def stop(self):
        self.started = False

    def close(self):
        pass

    def capture_request(self, wait=None):
        assert wait is False
        return object()

    def wait(self, job, timeout=None):
        if self.script:
            return self.script.pop(0)
        threading.Event().wait(timeout)
        raise TimeoutError


@pytest.fixture
def picamera2(monkeypatch):
    module = types.ModuleType("picamera2")
    module.Picamera2 = FakePicamera2
    monkeypatch.setitem(sys.modules, "picamera2", module)
    FakePicamera2.instances = []
    return module


def raw_rows(value):
    rows = np.zeros((H, STRIDE // 2), dtype="<u2")
    rows[:, :W] = value
    rows[:, W:] = 0xFFFF               # padding that must not reach the frame
    return rows.view(np.uint8)


def request(cam, ts_ns, exposure_us=1000, duration_us=83_334, sequence=None, raw=None):
    md = {"SensorTimestamp": ts_ns, "ExposureTime": exposure_us, "FrameDuration": duration_us}
    return FakeRequest(cam, md, sequence, raw_rows(100) if raw is None else raw)


def capture(cam, script, trigger, n):
    cam._cam.script = list(script)
    cam.arm(trigger)
    frames = [cam.get_frame(2.0) for _ in range(n)]
    assert cam.get_frame(0.2) is None
    cam.disarm()
    return frames


def test_raw_frames_carry_metadata_and_sequence(picamera2):
    cam = LibcameraCamera("pi0", 0, LibcameraSettings(width_px=W, height_px=H))
    fake = cam._cam
    script = [request(fake, 10_000_000 + k * 83_334_000, exposure_us=1000 * (k + 1), sequence=k + 5)
              for k in range(3)]
    frames = capture(cam, script, TriggerInfo(3, TriggerMode.SOFTWARE, exposure_us=(1000, 2000, 3000)), 3)
    assert [f.frame_id for f in frames] == [0, 1, 2]
    assert [f.exposure_us for f in frames] == [1000, 2000, 3000]
    assert frames[1].device_tick == (10_000_000 + 83_334_000) // 1000 - 2000   # exposure start
    assert frames[0].data.shape == (H, W) and (frames[0].data == 100).all()
    assert frames[0].meta["bayer_pattern"] == "RG" and frames[0].status == FrameStatus.OK
    assert fake.config["raw"] == {"format": "SRGGB12", "size": (W, H)} and fake.config["queue"] is False
    assert fake.controls_log[0]["AeEnable"] is False and fake.controls_log[0]["ExposureTime"] == 1000
    assert [c.get("ExposureTime") for c in fake.controls_log[1:]] == [2000, 3000]
    assert all(r.released for r in script)
    assert cam.info.serial == "imx296#0" and cam.info.saturation == 4095


def test_a_skipped_sequence_number_is_flagged(picamera2):
    cam = LibcameraCamera("pi0", 0, LibcameraSettings(width_px=W, height_px=H))
    script = [request(cam._cam, k * 1_000_000, sequence=s) for k, s in enumerate((0, 1, 3))]
    frames = capture(cam, script, TriggerInfo(4, TriggerMode.SOFTWARE), 4)
    assert [f.frame_id for f in frames] == [0, 1, 2, 3]
    assert [f.status for f in frames] == [FrameStatus.OK, FrameStatus.OK, FrameStatus.INCOMPLETE, FrameStatus.OK]


def test_without_sequence_a_timestamp_gap_is_taken_as_lost_frames(picamera2):
    cam = LibcameraCamera("pi0", 0, LibcameraSettings(width_px=W, height_px=H, raw_format="R10"))
    period_ns = 83_334_000
    script = [request(cam._cam, k * period_ns) for k in (0, 1, 4)]         # frames 2 and 3 never came
    frames = capture(cam, script, TriggerInfo(5, TriggerMode.SOFTWARE), 5)
    assert [f.frame_id for f in frames] == [0, 1, 2, 3, 4]
    assert [f.status.value for f in frames] == ["ok", "ok", "incomplete", "incomplete", "ok"]
    assert cam.info.bit_depth == 10 and "bayer_pattern" not in frames[0].meta


def test_a_wrong_sized_raw_buffer_is_corrupt(picamera2):
    cam = LibcameraCamera("pi0", 0, LibcameraSettings(width_px=W, height_px=H))
    short = np.zeros((H - 1, STRIDE), dtype=np.uint8)
    frames = capture(cam, [request(cam._cam, 1, sequence=0, raw=short)], TriggerInfo(1, TriggerMode.SOFTWARE), 1)
    assert frames[0].status == FrameStatus.CORRUPT and frames[0].data.shape == (H, W)


def test_external_trigger_writes_the_sensor_parameter(picamera2, tmp_path):
    param = tmp_path / "trigger_mode"
    param.write_text("0")
    cam = LibcameraCamera("pi0", 0, LibcameraSettings(width_px=W, height_px=H, trigger_param_path=str(param)))
    cam._cam.script = [request(cam._cam, 5_000_000, exposure_us=4000, sequence=0)]
    cam.arm(TriggerInfo(1, TriggerMode.EXTERNAL_WIDTH, exposure_us=(4000,)))
    assert param.read_text() == "1"
    assert "ExposureTime" not in cam._cam.controls_log[0]      # the pulse width sets the exposure
    frame = cam.get_frame(2.0)
    cam.disarm()
    assert param.read_text() == "0" and frame.exposure_us == 4000
    with pytest.raises(CameraError, match="cannot be armed for external_edge"):
        cam.arm(TriggerInfo(1, TriggerMode.EXTERNAL_EDGE, exposure_us=(4000,)))
    plain = LibcameraCamera("pi1", 1, LibcameraSettings(width_px=W, height_px=H))
    with pytest.raises(CameraError, match="cannot be armed for external_width") as info:
        plain.arm(TriggerInfo(1, TriggerMode.EXTERNAL_WIDTH))
    assert "trigger_param_path" in info.value.hint


def test_missing_picamera2_is_a_clear_camera_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "picamera2", None)      # import of it now raises ImportError
    with pytest.raises(CameraError, match="picamera2 is not available") as info:
        LibcameraCamera("pi0", 0, LibcameraSettings(width_px=W, height_px=H))
    assert "python3-picamera2" in info.value.hint


def test_packed_raw_formats_are_refused():
    assert parse_raw_format("SBGGR10") == (10, "BG")
    with pytest.raises(CameraError, match="packed or unknown"):
        parse_raw_format("SRGGB12_CSI2P")
