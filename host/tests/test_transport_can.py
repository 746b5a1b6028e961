"""CanPort: frames in CAN segments.  Against a Python peer on python-can's
`virtual` bus, and against the native firmware serving SLCAN on a second
pty, driven by python-can's own `slcan` interface."""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import threading

import can
import pytest

from dome_host.mcu import McuLink
from dome_host.mcu.transport_can import CAN_ID_HOST, CAN_ID_MCU, CanPort, Reassembler, segment
from dome_host.protocol import FrameDecoder, decode_command, encode_frame, encode_message
from dome_host.protocol.dictionary import PROTOCOL_VERSION, SCHEMA_HASH

FIRMWARE = pathlib.Path(os.environ.get("FACEDOME_FIRMWARE",
                                       "/work/main/build/firmware/native/facedome-fw"))


def test_segments_round_trip_every_length():
    r = Reassembler()
    for n in range(0, 60):
        frame = encode_frame(n, bytes(range(n)))
        segs = segment(frame, n)
        assert len(segs) == -(-len(frame) // 7) and all(2 <= len(s) <= 8 for s in segs)
        got = [r.feed(s) for s in segs]
        assert got[:-1] == [None] * (len(segs) - 1) and got[-1] == frame
    assert r.errors == 0


def test_lost_segment_is_never_spliced():
    r = Reassembler()
    a, b = encode_frame(1, bytes(30)), encode_frame(2, bytes(3))
    segs = segment(a, 1)
    out = [r.feed(s) for i, s in enumerate(segs) if i != 1] + [r.feed(s) for s in segment(b, 2)]
    assert [o for o in out if o] == [b] and r.errors >= 1


class PythonPeer(threading.Thread):
    """A controller on the bus that answers identify and get_clock."""

    def __init__(self, channel: str):
        super().__init__(daemon=True)
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.stop = threading.Event()
        self.tick, self.tid, self.expect = 1_000_000, 0, 0

    def run(self):
        reasm, dec = Reassembler(), FrameDecoder()
        while not self.stop.is_set():
            msg = self.bus.recv(0.02)
            if msg is None or msg.arbitration_id != CAN_ID_HOST:
                continue
            frame = reasm.feed(bytes(msg.data))
            for f in dec.feed(frame or b""):
                name, _ = decode_command(f.payload)
                self.expect = (f.seq + 1) & 0xFF
                if name == "identify":
                    reply = encode_message(
                        "identify_response", protocol_version=PROTOCOL_VERSION, schema_hash=SCHEMA_HASH,
                        reset_cause=0, tick_hz=1_000_000, max_steps=384, n_leds=150, n_triggers=16,
                        max_led_on_us=250_000, min_period_us=33_334, heartbeat_timeout_ms=1000)
                else:
                    self.tick += 500
                    reply = encode_message("clock", tick=self.tick)
                for seg in segment(encode_frame(self.expect, reply), self.tid):
                    self.bus.send(can.Message(arbitration_id=CAN_ID_MCU, data=seg, is_extended_id=False))
                self.tid = (self.tid + 1) & 7
        self.bus.shutdown()


def test_identify_over_virtual_bus():
    peer = PythonPeer("facedome-test")
    peer.start()
    link = McuLink(CanPort(can.Bus(interface="virtual", channel="facedome-test")))
    try:
        assert link.identify().schema_hash == SCHEMA_HASH
        assert link.call("get_clock")["tick"] == 1_000_500
        q = link.clock.sync(link, n=8)
        assert q["n_samples"] == 8
    finally:
        link.close()
        peer.stop.set()
        peer.join()


@pytest.mark.skipif(not FIRMWARE.is_file(), reason=f"native firmware not built at {FIRMWARE}")
def test_native_firmware_over_slcan(tmp_path):
    slcan = tmp_path / "can.pty"
    proc = subprocess.Popen([str(FIRMWARE), "--link", str(tmp_path / "mcu.link"), "--slcan", str(slcan)],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().startswith("link: /dev/pts/")
        line = proc.stdout.readline()
        assert line.startswith("slcan: /dev/pts/"), line
        link = McuLink.open_can("slcan", str(slcan), bitrate=500_000, sleep_after_open=0)
        try:
            ident = link.identify()
            assert ident.schema_hash == SCHEMA_HASH and ident.n_leds == 150
            t1 = link.call("get_clock")["tick"]
            t2 = link.call("get_clock")["tick"]
            assert t2 > t1
            assert link.clock.sync(link, n=8)["rtt_us"] < 50_000
        finally:
            link.close()
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=5) == 0
