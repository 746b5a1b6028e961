"""The V4L2 backend against a fake at the linuxpy boundary (this sandbox has no /dev/video*).

The fake replaces ``linuxpy.video.device.Device``, ``VideoCapture`` and
``FrameReader`` with objects that answer the calls the backend makes and
yield scripted buffers (sequence number, timestamp, flags, payload).  The
real linuxpy is exercised for what needs no device: its enums and a missing
device node.
"""

from __future__ import annotations

import threading
from types import SimpleNamespace

import numpy as np
import pytest
from linuxpy.video import device as v4l2dev

from dome_host.devices.camera import FrameStatus, TriggerInfo, TriggerMode
from dome_host.devices.v4l2 import V4L2Camera, V4L2Settings
from dome_host.errors import CameraError

W, H = 8, 4


class FakeControl:
    def __init__(self, value=0):
        self.value, self.pushes = value, 0

    def push(self):
        self.pushes += 1


class FakeDevice:
    """Answers what V4L2Camera asks of a linuxpy Device; ``script`` is what the driver will deliver."""

    def __init__(self, path):
        self.path, self.closed, self.script = path, True, []
        self.fourcc, self.stride = "Y16 ", W * 2
        self.info = SimpleNamespace(card="fake-sensor", bus_info="platform:fake")
        self.controls = {"exposure_time_absolute": FakeControl(), "auto_exposure": FakeControl(3)}
        self.streaming = False
        FakeDevice.last = self

    def open(self):
        self.closed = False

    def close(self):
        self.closed = True

    def set_format(self, buffer_type, width, height, pixel_format):
        assert buffer_type == v4l2dev.BufferType.VIDEO_CAPTURE
        self.width, self.height = width, height

    def get_format(self, buffer_type):
        code = int.from_bytes(self.fourcc.encode(), "little")
        return v4l2dev.Format(width=self.width, height=self.height, pixel_format=code,
                              size=self.stride * self.height, bytes_per_line=self.stride)


class FakeCapture:
    def __init__(self, device, size):
        self.device, self.size = device, size
        self.buffer = SimpleNamespace(raw_read=None)

    def open(self):
        self.device.streaming = True

    def close(self):
        self.device.streaming = False


class FakeReader:
    def __init__(self, device, raw_read):
        self.device = device

    def read(self, timeout=None):
        if self.device.script:
            return self.device.script.pop(0)
        threading.Event().wait(timeout)      # nothing came within the timeout, as linuxpy's read
        return None


def buffer(sequence, t_s, payload=None, flags=0, stride=W * 2):
    data = payload if payload is not None else (np.arange(H * stride, dtype=np.uint8) % 251).tobytes()
    return SimpleNamespace(data=data, frame_nb=sequence, timestamp=t_s, flags=v4l2dev.BufferFlag(flags))


@pytest.fixture
def fake(monkeypatch):
    monkeypatch.setattr(v4l2dev, "Device", FakeDevice)
    monkeypatch.setattr(v4l2dev, "VideoCapture", FakeCapture)
    monkeypatch.setattr(v4l2dev, "FrameReader", FakeReader)
    return FakeDevice


def run(cam, script, trigger, n):
    cam._dev.script = list(script)
    cam.arm(trigger)
    frames = [cam.get_frame(2.0) for _ in range(n)]
    assert cam.get_frame(0.2) is None
    cam.disarm()
    return frames


def test_sequence_and_timestamps_map_into_frames(fake):
    cam = V4L2Camera("v0", "/dev/video0", V4L2Settings(width_px=W, height_px=H))
    assert cam.info.serial == "fake-sensor@platform:fake" and cam.info.bit_depth == 16
    script = [buffer(s, 1000.0 + 0.1 * s) for s in range(4)]
    frames = run(cam, script, TriggerInfo(4, TriggerMode.SOFTWARE, exposure_us=(1000, 2000, 3000, 4000)), 4)
    assert [f.frame_id for f in frames] == [0, 1, 2, 3]
    assert [f.device_tick for f in frames] == [1_000_000_000 + 100_000 * s for s in range(4)]
    assert [f.status for f in frames] == [FrameStatus.OK] * 4
    assert [f.exposure_us for f in frames] == [1000, 2000, 3000, 4000]   # 100 us control units
    assert frames[0].data.shape == (H, W) and frames[0].data.dtype == np.uint16
    assert fake.last.controls["auto_exposure"].value == 1                 # manual exposure
    assert not fake.last.streaming


def test_a_dropped_sequence_number_becomes_an_incomplete_placeholder(fake):
    cam = V4L2Camera("v0", "/dev/video0", V4L2Settings(width_px=W, height_px=H))
    script = [buffer(s, 5.0 + 0.1 * s) for s in (7, 8, 10, 11)]           # 9 was dropped by the driver
    frames = run(cam, script, TriggerInfo(5, TriggerMode.SOFTWARE), 5)
    assert [f.frame_id for f in frames] == [0, 1, 2, 3, 4]
    assert [f.status for f in frames] == [FrameStatus.OK, FrameStatus.OK, FrameStatus.INCOMPLETE,
                                          FrameStatus.OK, FrameStatus.OK]
    assert frames[2].meta["lost"] and not frames[2].data.any()
    assert [f.meta.get("sequence") for f in frames] == [7, 8, None, 10, 11]


def test_error_flag_and_short_payload_are_corrupt(fake):
    cam = V4L2Camera("v0", "/dev/video0", V4L2Settings(width_px=W, height_px=H))
    script = [buffer(0, 1.0, flags=int(v4l2dev.BufferFlag.ERROR)), buffer(1, 1.1, payload=b"\x01" * 10),
              buffer(2, 1.2)]
    frames = run(cam, script, TriggerInfo(3, TriggerMode.SOFTWARE), 3)
    assert [f.status for f in frames] == [FrameStatus.CORRUPT, FrameStatus.CORRUPT, FrameStatus.OK]


def test_padded_rows_are_cut_to_the_image_width(fake, monkeypatch):
    stride = W + 8                       # the driver pads each GREY row to a 16-byte boundary
    monkeypatch.setattr(FakeDevice, "get_format", lambda self, bt: v4l2dev.Format(
        width=W, height=H, pixel_format=int.from_bytes(b"GREY", "little"), size=stride * H,
        bytes_per_line=stride))
    cam = V4L2Camera("v2", "/dev/video2", V4L2Settings(width_px=W, height_px=H, pixel_format="GREY"))
    rows = np.tile(np.r_[np.arange(W, dtype=np.uint8), np.full(8, 255, np.uint8)], H).tobytes()
    frame = run(cam, [buffer(0, 1.0, payload=rows)], TriggerInfo(1, TriggerMode.SOFTWARE), 1)[0]
    assert frame.status == FrameStatus.OK
    assert (frame.data == np.arange(W)).all() and frame.data.dtype == np.uint16


def test_external_trigger_needs_a_driver_control(fake):
    cam = V4L2Camera("v0", "/dev/video0", V4L2Settings(width_px=W, height_px=H))
    with pytest.raises(CameraError, match="exposes no trigger control"):
        cam.arm(TriggerInfo(2, TriggerMode.EXTERNAL_EDGE, exposure_us=(500, 500)))
    cam2 = V4L2Camera("v1", "/dev/video1", V4L2Settings(width_px=W, height_px=H,
                                                         trigger_source_control="trigger_source",
                                                         trigger_source_value=2))
    cam2._dev.controls.update(trigger_mode=FakeControl(0), trigger_source=FakeControl(0))
    frames = run(cam2, [buffer(0, 2.0)], TriggerInfo(1, TriggerMode.EXTERNAL_WIDTH, exposure_us=(8000,)), 1)
    assert cam2._dev.controls["trigger_mode"].value == 1 and cam2._dev.controls["trigger_source"].value == 2
    assert frames[0].exposure_us == 8000 and frames[0].status == FrameStatus.OK


def test_a_format_the_driver_substitutes_is_refused(fake, monkeypatch):
    monkeypatch.setattr(FakeDevice, "get_format", lambda self, bt: v4l2dev.Format(
        width=W, height=H, pixel_format=int.from_bytes(b"YUYV", "little"), size=0, bytes_per_line=W * 2))
    with pytest.raises(CameraError, match="gives 'YUYV'"):
        V4L2Camera("v0", "/dev/video0", V4L2Settings(width_px=W, height_px=H))


def test_a_missing_device_node_is_a_camera_error_with_real_linuxpy():
    with pytest.raises(CameraError, match="could not be opened"):
        V4L2Camera("v9", "/dev/video99", V4L2Settings(width_px=W, height_px=H))
