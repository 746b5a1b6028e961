"""Matching each camera frame to the step that exposed it, and checking the match.

The k-th frame a camera delivers in a pass belongs to the k-th step that
triggered it (cameras count their own frames: ``frame_id``).  The match is
checked against the step's *trigger record*, the real start and end tick of
its trigger: the exposure the camera measured must equal the trigger width,
and the offset between the camera's device tick and the trigger's start tick
must stay constant over the pass (a frame counter that slipped shows up as
an offset one period off).  A frame whose pixels cannot be stored (wrong
shape or type, values beyond the sensor) is rejected with the reason.

The matcher does not know how the cameras were triggered: whatever produced
the trigger records (the controller's ``frame_report`` for hardware trigger
lines, or the host for a software trigger) feeds them to :meth:`FrameMatcher.add_trigger`,
and the frames to :meth:`FrameMatcher.add_frame`; either may come first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dome_host.devices.camera import FrameStatus
from dome_host.session.plan import StepMeaning

# A camera's measured exposure must match the trigger width to this fraction
# (sensor exposure quantisation is one line time, ~30 us at 12 fps), plus 2 us
# for the tick rounding of both ends.
EXPOSURE_MATCH_TOL = 0.02
EXPOSURE_MATCH_ABS_US = 2


def frame_problem(frame, shape: tuple, saturation: int) -> str | None:
    """Why a frame's pixels cannot be stored, in plain words; None if they can."""
    if frame.status != FrameStatus.OK:
        return f"the camera marked it {frame.status.value}"
    data = frame.data
    if not isinstance(data, np.ndarray) or data.dtype != np.uint16:
        return f"pixels of type {getattr(data, 'dtype', type(data).__name__)}, not 16-bit counts"
    if data.shape != tuple(shape):
        return f"truncated or garbled: shape {data.shape}, expected {tuple(shape)}"
    if saturation and data.size and int(data.max()) > saturation:
        return f"garbage: values up to {int(data.max())} beyond the sensor's maximum {saturation}"
    return None


@dataclass(frozen=True)
class Match:
    """A frame paired with its step: store it if ``problem`` is None, else record the rejection."""

    camera: str
    meaning: StepMeaning
    frame: object
    start_tick: int
    end_tick: int
    problem: str | None


class FrameMatcher:
    """Pairs frames with trigger records, one pass of ``meanings`` (frame k <-> ``meanings[k]``).

    Parameters
    ----------
    meanings : list of StepMeaning
        The pass's steps in trigger order.
    needed : set of (camera, step index)
        The frames this pass is to store; matched frames of other pairs (a
        repair pass re-shoots a step for every camera) still calibrate the
        clock offset, but yield nothing.
    shapes, saturations : dict
        Per camera, the frame shape the store expects and the highest
        trustworthy raw value.
    frame_period_us : int
        The step period: an offset more than half of it from the pass's
        median means the frame belongs to another step.
    confirms : dict, optional
        Per camera, a rule of its own that replaces the exposure and timestamp
        checks (a software-triggered camera's ``confirm_against_report(frame,
        report)``: its exposure is not the trigger width, and its clock is
        checked against the moment the host fired).
    """

    def __init__(self, meanings: list[StepMeaning], needed: set, shapes: dict[str, tuple],
                 saturations: dict[str, int], frame_period_us: int, confirms: dict | None = None):
        self.meanings = meanings
        self.confirms = confirms or {}
        self.needed = needed
        self.shapes, self.saturations = shapes, saturations
        self.frame_period_us = frame_period_us
        self.triggers: dict[int, tuple[int, int]] = {}                 # k -> (start_tick, end_tick)
        self._pending: dict[str, dict[int, object]] = {name: {} for name in shapes}
        self._offsets: dict[str, list[int]] = {name: [] for name in shapes}

    @property
    def n_triggers(self) -> int:
        return len(self.triggers)

    def add_trigger(self, k: int, start_tick: int, end_tick: int) -> list[Match]:
        """Record step ``k``'s real trigger; returns the matches it completes."""
        self.triggers[k] = (start_tick, end_tick)
        out = []
        for name in self._pending:
            out += self._drain(name)
        return out

    def add_frame(self, camera: str, frame) -> list[Match]:
        """Take one frame of ``camera``; returns the matches now complete (in frame order)."""
        self._pending[camera][frame.frame_id] = frame
        return self._drain(camera)

    def _drain(self, name: str) -> list[Match]:
        out = []
        pending = self._pending[name]
        for fid in sorted(pending):
            if fid not in self.triggers:
                continue
            frame = pending.pop(fid)
            if fid >= len(self.meanings):
                continue                # a frame the camera invented: nothing to match it to
            match = self._check(name, fid, self.meanings[fid], frame, *self.triggers[fid])
            if match is not None:
                out.append(match)
        return out

    def _check(self, name: str, k: int, meaning: StepMeaning, frame, start: int,
               end: int) -> Match | None:
        width = end - start
        offset = frame.device_tick - start
        self._offsets[name].append(offset)
        if (name, meaning.index) not in self.needed:
            return None
        problem = frame_problem(frame, self.shapes[name], self.saturations[name])
        confirm = self.confirms.get(name)
        if confirm is not None:
            if problem is None:
                problem = confirm(frame, {"step": k, "start_tick": start, "end_tick": end})
            return Match(name, meaning, frame, start, end, problem)
        if problem is None and abs(frame.exposure_us - width) > EXPOSURE_MATCH_TOL * width + EXPOSURE_MATCH_ABS_US:
            problem = f"exposure {frame.exposure_us} us does not match the trigger's {width} us"
        if problem is None and len(self._offsets[name]) > 1:
            ref = float(np.median(self._offsets[name]))
            if abs(offset - ref) > self.frame_period_us / 2:
                problem = "its timestamp does not fit this step (frame counter out of step)"
        return Match(name, meaning, frame, start, end, problem)
