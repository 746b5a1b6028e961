"""Frame and message codec: CRC vector, layout, resync, strict fields."""

from __future__ import annotations

import random

import pytest

from dome_host.protocol import (
    FrameDecoder, crc16, decode_command, decode_message, encode_command, encode_frame, encode_message,
)
from dome_host.protocol.codec import MAX_FRAME, MAX_PAYLOAD


def test_crc_check_value():
    assert crc16(b"123456789") == 0x29B1


def test_frame_layout():
    f = encode_frame(7, b"\x01")
    assert f[0] == len(f) == 6 and f[1] == 7 and f[-1] == 0x7E
    assert crc16(f[:3]) == (f[3] << 8 | f[4])
    assert len(encode_frame(0, bytes(MAX_PAYLOAD))) == MAX_FRAME
    with pytest.raises(ValueError):
        encode_frame(0, bytes(MAX_PAYLOAD + 1))


def test_decoder_split_and_back_to_back():
    d = FrameDecoder()
    stream = encode_frame(1, b"a") + encode_frame(2, b"bb") + encode_frame(3, b"")
    got = [f for b in stream for f in d.feed(bytes([b]))]
    assert [(f.seq, f.payload) for f in got] == [(1, b"a"), (2, b"bb"), (3, b"")]
    assert d.errors == 0


def test_decoder_drops_bad_crc_and_resyncs():
    bad = bytearray(encode_frame(1, b"LIGHT"))
    bad[3] ^= 0x40
    d = FrameDecoder()
    got = d.feed(bytes(bad) + encode_frame(2, b"ok"))
    assert [f.seq for f in got] == [2]
    assert d.errors == 1


def test_decoder_survives_noise():
    rng = random.Random(1)
    d = FrameDecoder()
    noise = bytes(rng.randrange(256) for _ in range(50_000))
    assert d.feed(noise) == []
    got = d.feed(b"\x7e" + encode_frame(9, b"after"))
    assert [f.payload for f in got] == [b"after"]


def test_truncated_frame_does_not_eat_the_following():
    whole = encode_frame(1, b"0123456789")
    stream = whole[:-4] + encode_frame(2, b"A") + encode_frame(3, b"B") + encode_frame(4, b"C")
    seqs = [f.seq for f in FrameDecoder().feed(stream)]
    assert 1 not in seqs and seqs[-1] == 4


def test_command_roundtrip_and_strictness():
    p = encode_command("plan_step", index=3, led=149, level=255, settle_us=2000,
                       exposure_us=10_000, period_us=40_000, trigger_mask=0x8001)
    name, fields = decode_command(p)
    assert name == "plan_step" and fields["trigger_mask"] == 0x8001 and fields["led"] == 149
    with pytest.raises(ValueError, match="not a u8"):
        encode_command("plan_step", index=3, led=256, level=1, settle_us=0,
                       exposure_us=1, period_us=1, trigger_mask=0)
    with pytest.raises(ValueError, match="unknown fields"):
        encode_command("identify", bogus=1)
    with pytest.raises(ValueError, match="unknown command"):
        encode_command("make_coffee")


def test_message_roundtrip_and_length_check():
    p = encode_message("frame_report", step=2, trigger_mask=3, start_tick=2**40 + 5,
                       end_tick=2**40 + 10_005, flags=1)
    assert decode_message(p) == ("frame_report", {"step": 2, "trigger_mask": 3, "start_tick": 2**40 + 5,
                                                  "end_tick": 2**40 + 10_005, "flags": 1})
    with pytest.raises(ValueError):
        decode_message(p[:-1])
    with pytest.raises(ValueError):
        decode_message(b"\x7f")
