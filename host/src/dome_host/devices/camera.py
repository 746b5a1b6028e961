"""The camera protocol that every backend implements (Aravis, V4L2, libcamera, simulated).

Vocabulary after Bluesky/ophyd-async: a detector is armed with a
:class:`TriggerInfo`, fires on external trigger edges from the controller, and
hands back :class:`Frame` objects that carry their own metadata (frame id,
device timestamp, exposure, status) so the session engine can match each one
to the controller's frame report without trusting arrival order alone.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np


class TriggerMode(str, enum.Enum):
    EXTERNAL_WIDTH = "external_width"   # exposure lasts as long as the trigger line is high
    EXTERNAL_EDGE = "external_edge"     # exposure of a preset length starts at the rising edge
    SOFTWARE = "software"


class FrameStatus(str, enum.Enum):
    OK = "ok"
    CORRUPT = "corrupt"        # wrong size, truncated payload, bad checksum
    INCOMPLETE = "incomplete"  # the transport delivered part of the frame


@dataclass(frozen=True)
class TriggerInfo:
    """How a camera is armed for one sequence."""

    number_of_events: int
    mode: TriggerMode = TriggerMode.EXTERNAL_WIDTH
    exposure_us: tuple[int, ...] = ()     # per-event exposure where the mode needs it
    deadtime_us: int = 0
    steps: tuple[int, ...] = ()           # the plan step of each event, in order (a simulated
                                          # camera renders each step's subject at its own time)


@dataclass
class Frame:
    """One image with the metadata the camera itself reported."""

    camera: str
    frame_id: int               # the camera's own counter, from 0 at arm
    device_tick: int            # the camera's timestamp of exposure start, in its own ticks
    exposure_us: int            # the exposure the camera measured or applied
    data: np.ndarray            # (H, W) or (H, W, C) raw counts, uint16
    status: FrameStatus = FrameStatus.OK
    meta: dict = field(default_factory=dict)


@dataclass(frozen=True)
class CameraInfo:
    serial: str
    width: int
    height: int
    channels: int               # 1 mono / raw Bayer, 3 for demosaiced colour
    bit_depth: int
    black_level: int
    saturation: int             # highest trustworthy raw value


@runtime_checkable
class Camera(Protocol):
    """A camera the session engine can arm, trigger from the controller and read."""

    @property
    def info(self) -> CameraInfo: ...

    def arm(self, trigger: TriggerInfo) -> None:
        """Prepare for ``trigger.number_of_events`` externally triggered frames."""

    def get_frame(self, timeout_s: float) -> Frame | None:
        """The next frame, or None if none arrived within ``timeout_s``."""

    def disarm(self) -> None:
        """Stop acquisition; frames not yet read are discarded."""

    def close(self) -> None: ...
