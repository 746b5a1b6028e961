"""HidPort at the hidapi boundary: a fake ``hid.device`` stands in for the
controller (no HID device exists here; the real thing is hardware-verified
only, see docs/firmware.md).  The fake answers like the firmware: it
decodes the frame out of each 65-byte output report and sends each answer
as one padded 64-byte input report."""

from __future__ import annotations

import queue

import pytest

from dome_host.errors import HardwareError
from dome_host.mcu import McuLink
from dome_host.mcu import transport_hid
from dome_host.mcu.transport_hid import HidPort
from dome_host.protocol import FrameDecoder, decode_command, encode_frame, encode_message
from dome_host.protocol.dictionary import PROTOCOL_VERSION, SCHEMA_HASH


class FakeHidDevice:
    """hid.device's methods as the cython hidapi binding has them."""

    def __init__(self):
        self.expect = 0
        self.reports_out: list[bytes] = []
        self.inbox: queue.Queue[bytes] = queue.Queue()
        self.closed = False
        self.tick = 123_456

    def write(self, buff):
        buff = bytes(buff)
        self.reports_out.append(buff)
        assert len(buff) == 65 and buff[0] == 0, "report id 0 + 64 bytes"
        frames = FrameDecoder().feed(buff[1:1 + buff[1]])
        assert len(frames) == 1 and not any(buff[1 + buff[1]:]), "one frame, zero padding"
        f = frames[0]
        name, _ = decode_command(f.payload)
        if f.seq == self.expect:
            self.expect = (self.expect + 1) & 0xFF
        if name == "identify":
            reply = encode_message("identify_response", protocol_version=PROTOCOL_VERSION,
                                   schema_hash=SCHEMA_HASH, reset_cause=0, tick_hz=1_000_000,
                                   max_steps=384, n_leds=150, n_triggers=16, max_led_on_us=250_000,
                                   min_period_us=33_334, heartbeat_timeout_ms=1000)
        else:
            self.tick += 1000
            reply = encode_message("clock", tick=self.tick)
        frame = encode_frame(self.expect, reply)
        self.inbox.put(frame + bytes(64 - len(frame)))
        return len(buff)

    def read(self, max_length, timeout_ms=0):
        assert max_length == 64 and timeout_ms > 0, "never a blocking read"
        try:
            return list(self.inbox.get(timeout=timeout_ms / 1000))
        except queue.Empty:
            return []

    def close(self):
        self.closed = True


def test_identify_and_clock_over_reports():
    dev = FakeHidDevice()
    link = McuLink(HidPort(dev))
    try:
        ident = link.identify()
        assert ident.schema_hash == SCHEMA_HASH
        t1 = link.call("get_clock")["tick"]
        t2 = link.call("get_clock")["tick"]
        assert t2 == t1 + 1000
    finally:
        link.close()
    assert dev.closed
    # The link's opening flush (a lone 0x7e) is not sent as a report.
    assert len(dev.reports_out) == 3


def test_cutter_sends_whole_frames_only():
    dev = FakeHidDevice()
    port = HidPort(dev)
    frame = encode_frame(0, bytes([0x02]))           # get_clock
    port.write(b"\x7e" + frame[:3])
    assert dev.reports_out == []
    port.write(frame[3:])
    assert len(dev.reports_out) == 1
    answer = port.read(64)                           # padding stripped by the len byte
    frames = FrameDecoder().feed(answer)
    assert len(answer) == answer[0] and [f.payload[0] for f in frames] == [0x82]
    assert port._cutter.dropped == 0


def test_open_failure_speaks_plainly(monkeypatch):
    class NoDevice:
        def open(self, *a):
            raise OSError("open failed")

    import hid
    monkeypatch.setattr(hid, "device", NoDevice)
    with pytest.raises(HardwareError, match="USB HID") as e:
        transport_hid.HidPort.open()
    assert "udev" in e.value.hint
