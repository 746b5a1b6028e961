"""The controller link over CAN (python-can): frames in 8-byte segments.

Each frame (<= 64 bytes) is cut into CAN frames of one header byte and up
to 7 frame bytes (firmware/core/cantp.h, the other end)::

    header = [first:1][tid:3][index:4]

``first`` marks a frame's first segment, ``tid`` counts frames mod 8 so a
segment of another frame is never spliced in, ``index`` counts segments.
The frame's own len byte says when it is complete and its CRC guards the
content; a missing segment drops the frame, and McuLink retransmits.  The
host sends with id ``can_id_host`` and listens to ``can_id_mcu`` (both from
the schema).  :class:`CanPort` is the byte-stream port McuLink takes.
"""

from __future__ import annotations

import can

from dome_host.mcu._packets import PacketPort
from dome_host.protocol.codec import MAX_FRAME, MIN_FRAME
from dome_host.protocol.dictionary import CONSTANTS

CAN_ID_HOST = CONSTANTS["can_id_host"]
CAN_ID_MCU = CONSTANTS["can_id_mcu"]
SEG_BYTES = 7
FIRST = 0x80


def segment(frame: bytes, tid: int) -> list[bytes]:
    """The CAN data fields that carry one frame."""
    return [bytes([(FIRST if off == 0 else 0) | (tid & 7) << 4 | (i & 0x0F)])
            + frame[off:off + SEG_BYTES]
            for i, off in enumerate(range(0, len(frame), SEG_BYTES))]


class Reassembler:
    """CAN data fields in, whole frames out (firmware/core/cantp.c in Python)."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self._active = False
        self._tid = self._next = 0
        self.errors = 0

    def feed(self, data: bytes) -> bytes | None:
        if not 2 <= len(data) <= 8:
            self.errors += 1
            return None
        h = data[0]
        tid, index = (h >> 4) & 7, h & 0x0F
        if h & FIRST:
            self.errors += self._active
            if index != 0 or not MIN_FRAME <= data[1] <= MAX_FRAME:
                self._active = False
                self.errors += 1
                return None
            self._active, self._tid, self._next = True, tid, 0
            self._buf = bytearray()
        elif not self._active or tid != self._tid or index != self._next:
            self.errors += self._active
            self._active = False
            return None
        self._buf += data[1:]
        self._next += 1
        if len(self._buf) < self._buf[0]:
            return None
        self._active = False
        return bytes(self._buf[:self._buf[0]])


class CanPort(PacketPort):
    """A byte stream over a python-can bus (``can.BusABC``)."""

    def __init__(self, bus: can.BusABC, tx_id: int = CAN_ID_HOST, rx_id: int = CAN_ID_MCU,
                 timeout_s: float = 0.05, name: str = "can"):
        self.bus, self.tx_id, self.rx_id = bus, tx_id, rx_id
        self.timeout_s = timeout_s
        super().__init__(name)
        self._reasm = Reassembler()
        self._tid = 0

    @classmethod
    def open(cls, interface: str, channel: str, timeout_s: float = 0.05, **kwargs) -> "CanPort":
        bus = can.Bus(interface=interface, channel=channel, **kwargs)
        return cls(bus, timeout_s=timeout_s, name=f"can:{interface}:{channel}")

    def write(self, data: bytes) -> int:
        for frame in self._cutter.feed(bytes(data)):
            for seg in segment(frame, self._tid):
                self.bus.send(can.Message(arbitration_id=self.tx_id, data=seg, is_extended_id=False))
            self._tid = (self._tid + 1) & 7
        return len(data)

    def close(self) -> None:
        self.bus.shutdown()

    def _pull(self) -> None:
        msg = self.bus.recv(self.timeout_s)
        while msg is not None:
            if msg.arbitration_id == self.rx_id and not msg.is_extended_id and not msg.is_remote_frame:
                frame = self._reasm.feed(bytes(msg.data))
                if frame:
                    self._rx += frame
                    return
            msg = self.bus.recv(0)
