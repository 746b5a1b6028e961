"""Cutting the link's byte stream into whole frames, for packet transports.

McuLink writes a byte stream: whole frames, and now and then a lone sync
byte (0x7e) that flushes a half frame out of a UART parser.  A packet
transport (a 64-byte HID report, a run of CAN segments) carries one whole
frame per packet, so it needs the stream cut at frame boundaries.  The
frame's first byte is its length, which is all the cutting needs; the CRC
is left to the decoders at either end.
"""

from __future__ import annotations

import threading

from dome_host.protocol.codec import MAX_FRAME, MIN_FRAME, SYNC


class FrameCutter:
    """Bytes in, whole frames out; lone syncs and junk between frames dropped."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.dropped = 0

    def feed(self, data: bytes) -> list[bytes]:
        self._buf += data
        out = []
        while self._buf:
            n = self._buf[0]
            if n == SYNC or not MIN_FRAME <= n <= MAX_FRAME:
                # A flush (harmless: packets never hold half frames) or junk.
                self.dropped += n != SYNC
                del self._buf[0]
                continue
            if len(self._buf) < n:
                break
            out.append(bytes(self._buf[:n]))
            del self._buf[:n]
        return out


def frame_length(packet: bytes) -> int:
    """Length of the frame a packet starts with, or 0 if it holds none."""
    if packet and MIN_FRAME <= packet[0] <= min(MAX_FRAME, len(packet)):
        return packet[0]
    return 0


class PacketPort:
    """The byte-stream side shared by the packet transports (what McuLink reads and writes).

    A subclass sends whole frames in :meth:`write` (cut by ``self._cutter``) and
    implements :meth:`_pull`: wait up to its timeout for one packet and append
    the frame it carries to ``self._rx``.
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self._cutter = FrameCutter()
        self._rx = bytearray()
        self._lock = threading.Lock()

    def _pull(self) -> None:
        raise NotImplementedError

    def read(self, n: int) -> bytes:
        with self._lock:
            if not self._rx:
                self._pull()
            out = bytes(self._rx[:n])
            del self._rx[:n]
            return out

    @property
    def in_waiting(self) -> int:
        with self._lock:
            return len(self._rx)
