"""McuLink failure paths against a scripted fake port: a protocol
mismatch names the side to update, silence and refusals raise plain
errors, a latched shutdown raises SafetyShutdown, a nak resyncs seq."""

from __future__ import annotations

import queue

import pytest

from dome_host.errors import HardwareError, ProtocolMismatch, SafetyShutdown
from dome_host.mcu import McuLink
from dome_host.protocol import FrameDecoder, decode_command, encode_frame, encode_message
from dome_host.protocol.dictionary import ERRORS, PROTOCOL_VERSION, SCHEMA_HASH

ERR = {name: code for code, (name, _) in ERRORS.items()}


class FakeMcu:
    """Answers commands through `handler(name, fields) -> payload | None`."""

    def __init__(self, handler, expect_seq=0):
        self.handler = handler
        self.expect = expect_seq
        self.rx = FrameDecoder()
        self.out: queue.Queue[bytes] = queue.Queue()
        self.seen: list[tuple[int, str]] = []

    def write(self, data):
        for f in self.rx.feed(data):
            name, fields = decode_command(f.payload)
            self.seen.append((f.seq, name))
            if f.seq != self.expect:
                self.out.put(encode_frame(self.expect, encode_message("nak")))
                continue
            reply = self.handler(name, fields)
            if reply is None:
                continue  # silence
            self.expect = (self.expect + 1) & 0xFF
            self.out.put(encode_frame(self.expect, reply))
        return len(data)

    def read(self, n):
        try:
            return self.out.get(timeout=0.02)
        except queue.Empty:
            return b""

    def close(self):
        pass


def identity(version=PROTOCOL_VERSION, schema_hash=SCHEMA_HASH):
    return encode_message("identify_response", protocol_version=version, schema_hash=schema_hash,
                          reset_cause=0, tick_hz=1_000_000, max_steps=384, n_leds=150, n_triggers=16,
                          max_led_on_us=250_000, min_period_us=33_334, heartbeat_timeout_ms=1000)


@pytest.mark.parametrize("version, schema_hash, side", [
    (PROTOCOL_VERSION - 1, 0x1234, "update the firmware"),
    (PROTOCOL_VERSION + 1, 0x1234, "update the host"),
    (PROTOCOL_VERSION, SCHEMA_HASH ^ 1, "rebuild and flash the firmware"),
])
def test_mismatch_names_the_side_to_update(version, schema_hash, side):
    with McuLink(FakeMcu(lambda n, f: identity(version, schema_hash))) as lk:
        with pytest.raises(ProtocolMismatch, match=side):
            lk.identify()


def test_undecodable_identify_still_reports_versions():
    longer = identity(PROTOCOL_VERSION + 1, 0x1234) + b"\x00\x00"   # a newer, longer layout
    with McuLink(FakeMcu(lambda n, f: longer)) as lk:
        with pytest.raises(ProtocolMismatch, match="update the host"):
            lk.identify()


def test_silence_is_a_hardware_error_after_retries():
    fake = FakeMcu(lambda n, f: None)
    with McuLink(fake) as lk:
        with pytest.raises(HardwareError, match="no answer to get_clock"):
            lk.call("get_clock", timeout_s=0.3)
    assert len(fake.seen) > 2 and len({s for s, _ in fake.seen}) == 1   # same frame, resent


def test_error_reply_is_a_plain_hardware_error():
    reply = encode_message("error", cmd_id=0x11, code=ERR["on_time_too_long"])
    with McuLink(FakeMcu(lambda n, f: reply)) as lk:
        with pytest.raises(HardwareError, match="maximum LED on-time"):
            lk.call("plan_step", index=0, led=1, level=1, settle_us=0, exposure_us=300_000,
                    period_us=400_000, trigger_mask=1)


def test_latched_shutdown_raises_safety_shutdown():
    reply = encode_message("error", cmd_id=0x10, code=ERR["shutdown_latched"])
    with McuLink(FakeMcu(lambda n, f: reply)) as lk:
        with pytest.raises(SafetyShutdown):
            lk.call("plan_clear")


def test_nak_adopts_the_mcu_seq():
    fake = FakeMcu(lambda n, f: encode_message("clock", tick=42), expect_seq=200)
    with McuLink(fake) as lk:
        assert lk.call("get_clock") == {"tick": 42}
        assert lk.call("get_clock") == {"tick": 42}
    assert [s for s, _ in fake.seen] == [0, 200, 201]


def test_subscribe_rejects_non_async():
    with McuLink(FakeMcu(lambda n, f: None)) as lk:
        with pytest.raises(ValueError, match="not an async"):
            lk.subscribe("clock")
