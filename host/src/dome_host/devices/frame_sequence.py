"""Map a device's raw frame counter to frame ids counted from 0 at arm.

Every camera backend gets a raw counter from its transport (a GigE Vision
block id, a V4L2 buffer sequence number) that does not start at 0, may wrap,
and skips values when a frame is lost on the wire.  The capture engine matches
the k-th frame of a camera to the k-th trigger, so a lost frame must not shift
every later one: :class:`SequenceTracker` turns the raw counter into the
frame id the engine expects and reports the ids that were skipped, so that a
backend can hand out a placeholder frame for each (status INCOMPLETE) instead
of dropping it silently.

Counters
--------
GigE Vision 1.x block ids are 16 bit, run 1..65535 and skip 0 on wrap
(``modulus=65535``); a GEV 2.x camera with extended ids gives 64-bit ids and
never wraps in practice.  V4L2 ``sequence`` is a 32-bit counter from 0 at
``VIDIOC_STREAMON`` (``modulus=2**32``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dome_host.devices.camera import Frame, FrameStatus

GIGE_BLOCK_ID_MODULUS = 0xFFFF     # 16-bit block ids skip 0: 65534, 65535, 1, 2
V4L2_SEQUENCE_MODULUS = 1 << 32


@dataclass
class SequenceStep:
    """What one raw counter value means for the frame ids of this sequence."""

    frame_id: int | None          # None: a duplicate or a counter running backwards
    lost_ids: list[int] = field(default_factory=list)   # ids skipped just before this frame


class SequenceTracker:
    """Frame ids from 0 at arm, out of a raw counter that may wrap and skip.

    Parameters
    ----------
    modulus : int or None
        The raw counter's period (it counts modulo this); None for a counter
        that does not wrap.  A raw value above the modulus switches the
        tracker to no wrapping (a GEV 2.x camera with extended ids).
    max_gap : int
        A jump larger than this is not taken as lost frames but as a counter
        reset, and the frame is treated as a duplicate (frame_id None): the
        engine's timestamp check then decides, instead of thousands of
        placeholders.
    """

    def __init__(self, modulus: int | None = None, max_gap: int = 4096):
        self.modulus = modulus
        self.max_gap = max_gap
        self._last_raw: int | None = None
        self._next_id = 0
        self._unnumbered = 0          # frames since the last raw value that carried none

    @property
    def next_id(self) -> int:
        """The frame id the next frame should carry."""
        return self._next_id

    def step(self, raw: int | None) -> SequenceStep:
        """Account for one frame with raw counter ``raw`` (None when the transport lost it).

        A frame without a raw counter takes the next id and, later, one of the
        raw values the counter has moved on by.
        """
        if raw is None:
            self._unnumbered += 1
            self._next_id += 1
            return SequenceStep(self._next_id - 1)
        if self._last_raw is None:
            self._last_raw, self._unnumbered = raw, 0
            self._next_id += 1
            return SequenceStep(self._next_id - 1)
        if self.modulus is not None and raw > self.modulus:
            self.modulus = None
        delta = raw - self._last_raw
        if self.modulus is not None:
            delta %= self.modulus
        if delta <= 0 or delta > self.max_gap:
            return SequenceStep(None)
        self._last_raw = raw
        skipped = max(0, delta - 1 - self._unnumbered)
        self._unnumbered = 0
        lost = list(range(self._next_id, self._next_id + skipped))
        frame_id = self._next_id + skipped
        self._next_id = frame_id + 1
        return SequenceStep(frame_id, lost)


def lost_frame(camera: str, frame_id: int, shape: tuple[int, ...], exposure_us: int,
               reason: str) -> Frame:
    """A placeholder for a frame the transport never delivered: zeros, status INCOMPLETE."""
    return Frame(camera=camera, frame_id=frame_id, device_tick=0, exposure_us=exposure_us,
                 data=np.zeros(shape, dtype=np.uint16), status=FrameStatus.INCOMPLETE,
                 meta={"lost": True, "reason": reason})


def planned_exposure_us(exposures_us: tuple[int, ...], frame_id: int) -> int:
    """The exposure planned for ``frame_id``: the last one repeats, 0 when none was planned."""
    if not exposures_us:
        return 0
    return int(exposures_us[min(max(frame_id, 0), len(exposures_us) - 1)])
