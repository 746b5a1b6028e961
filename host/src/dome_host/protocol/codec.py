"""Frames and messages of the controller protocol, encoded by the dictionary.

Frame layout (both directions)::

    [len u8 = whole frame][seq u8][payload][crc16 hi][crc16 lo][0x7e]

The CRC is CRC-16/CCITT-FALSE over len..payload.  A payload is a message id
(u8) followed by its fields, little-endian, in schema order.  There is no
byte stuffing: a decoder that meets a bad frame resynchronises after the
next 0x7e and lets the CRC reject whatever it misframes, as the firmware's
parser does (firmware/core/frame.c).
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass

from dome_host.protocol.dictionary import COMMANDS, CONSTANTS, MESSAGES

SYNC = 0x7E
OVERHEAD = 5
MIN_FRAME = OVERHEAD
MAX_FRAME = CONSTANTS["max_frame_bytes"]
MAX_PAYLOAD = MAX_FRAME - OVERHEAD

_FORMATS = {"u8": "B", "u16": "H", "u32": "I", "u64": "Q", "i32": "i"}
_RANGES = {"u8": (0, 0xFF), "u16": (0, 0xFFFF), "u32": (0, 0xFFFFFFFF),
           "u64": (0, 0xFFFFFFFFFFFFFFFF), "i32": (-(1 << 31), (1 << 31) - 1)}


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xffff); crc16(b"123456789") == 0x29b1."""
    return binascii.crc_hqx(data, 0xFFFF)


def encode_frame(seq: int, payload: bytes) -> bytes:
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(payload)} bytes exceeds the {MAX_PAYLOAD}-byte frame limit")
    head = bytes((len(payload) + OVERHEAD, seq & 0xFF)) + payload
    crc = crc16(head)
    return head + bytes((crc >> 8, crc & 0xFF, SYNC))


@dataclass(frozen=True)
class Frame:
    seq: int
    payload: bytes


class FrameDecoder:
    """Byte stream in, good frames out; counts what it had to drop."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self._hunting = False
        self.errors = 0
        self.frames = 0

    def feed(self, data: bytes) -> list[Frame]:
        out: list[Frame] = []
        q = bytes(data)
        i = 0
        while i < len(q):
            c = q[i]
            i += 1
            if self._hunting:
                self._hunting = c != SYNC
                continue
            if not self._buf and not MIN_FRAME <= c <= MAX_FRAME:
                if c != SYNC:       # a lone sync between frames is a flush
                    self.errors += 1
                    self._hunting = True
                continue
            self._buf.append(c)
            if len(self._buf) < self._buf[0]:
                continue
            frame = bytes(self._buf)
            self._buf.clear()
            if frame[-1] == SYNC and crc16(frame[:-3]) == (frame[-3] << 8 | frame[-2]):
                self.frames += 1
                out.append(Frame(frame[1], frame[2:-3]))
                continue
            self.errors += 1
            # The bad frame may have swallowed the start of a good one.
            j = frame.find(SYNC, 1)
            if j < 0:
                self._hunting = True
            else:
                q = frame[j + 1:] + q[i:]
                i = 0
        return out


class _Layout:
    """The struct layout of one command or message."""

    def __init__(self, name: str, entry: dict):
        self.name = name
        self.id = entry["id"]
        self.fields = tuple(entry["fields"])
        self.struct = struct.Struct("<B" + "".join(_FORMATS[t] for _, t in self.fields))

    def encode(self, fields: dict) -> bytes:
        names = [n for n, _ in self.fields]
        unknown = set(fields) - set(names)
        missing = [n for n in names if n not in fields]
        if unknown or missing:
            raise ValueError(f"{self.name}: unknown fields {sorted(unknown)}, missing {missing}")
        values = []
        for n, t in self.fields:
            v = fields[n]
            lo, hi = _RANGES[t]
            if not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi:
                raise ValueError(f"{self.name}.{n} = {v!r} is not a {t}")
            values.append(v)
        return self.struct.pack(self.id, *values)

    def decode(self, payload: bytes) -> dict:
        if len(payload) != self.struct.size:
            raise ValueError(f"{self.name}: payload of {len(payload)} bytes, expected {self.struct.size}")
        values = self.struct.unpack(payload)[1:]
        return {n: v for (n, _), v in zip(self.fields, values)}


_COMMANDS = {n: _Layout(n, e) for n, e in COMMANDS.items()}
_MESSAGES = {n: _Layout(n, e) for n, e in MESSAGES.items()}
_BY_ID = {lay.id: lay for lay in (*_COMMANDS.values(), *_MESSAGES.values())}


def _layout(table: dict, name: str, kind: str) -> _Layout:
    try:
        return table[name]
    except KeyError:
        raise ValueError(f"unknown {kind} {name!r}; known: {', '.join(table)}") from None


def encode_command(name: str, **fields: int) -> bytes:
    """Payload (id + fields) of a host -> MCU command."""
    return _layout(_COMMANDS, name, "command").encode(fields)


def encode_message(name: str, **fields: int) -> bytes:
    """Payload of an MCU -> host message (for simulators and tests)."""
    return _layout(_MESSAGES, name, "message").encode(fields)


def _decode(payload: bytes, table: dict, kind: str) -> tuple[str, dict]:
    if not payload:
        raise ValueError("empty payload")
    lay = _BY_ID.get(payload[0])
    if lay is None or lay.name not in table:
        raise ValueError(f"unknown {kind} id {payload[0]:#04x}")
    return lay.name, lay.decode(payload)


def decode_message(payload: bytes) -> tuple[str, dict]:
    """(name, fields) of an MCU -> host payload; ValueError if malformed."""
    return _decode(payload, _MESSAGES, "message")


def decode_command(payload: bytes) -> tuple[str, dict]:
    """(name, fields) of a host -> MCU payload; ValueError if malformed."""
    return _decode(payload, _COMMANDS, "command")
