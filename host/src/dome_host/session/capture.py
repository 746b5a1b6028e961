"""The capture engine: run a plan on the controller, match every frame, repair gaps.

Time is explicit (STYLE habit 7): the controller reports each trigger's real
start and end tick; each camera stamps its frames with its own frame id and
device tick.  A frame is matched to a step by the camera's frame id (the k-th
frame of a camera belongs to the k-th step that triggered it) and the match is
checked against the controller's report: the exposure the camera measured
must equal the trigger width, and the offset between device tick and
controller tick must stay constant.  A frame that fails either check, or
never arrives, is not guessed at: it is recorded as missing and re-shot in a
repair pass that lights just those LEDs again.
"""

from __future__ import annotations

import queue
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from dome_host.devices.camera import Camera, FrameStatus, TriggerInfo
from dome_host.errors import CameraError, HardwareError, SafetyShutdown
from dome_host.session.plan import CapturePlan, StepMeaning
from dome_host.store.session_store import SessionWriter

# A camera's measured exposure must match the trigger width to this fraction
# (sensor exposure quantisation is one line time, ~30 us at 12 fps).
EXPOSURE_MATCH_TOL = 0.02
LEAD_TIME_US = 150_000          # start the plan this far in the controller's future


@dataclass
class CaptureResult:
    frames_written: int = 0
    missing: list = field(default_factory=list)      # (camera, step) never stored
    repaired: int = 0
    passes: int = 0
    wall_s: float = 0.0


class _FrameReader(threading.Thread):
    """Drains one camera into a queue so a slow store never stalls the camera."""

    def __init__(self, name: str, camera: Camera, expected: int, deadline_s: float):
        super().__init__(daemon=True, name=f"frames-{name}")
        self.camera, self.expected, self.deadline_s = camera, expected, deadline_s
        self.frames: queue.Queue = queue.Queue()
        self._stop = threading.Event()

    def run(self) -> None:
        got = 0
        while got < self.expected and not self._stop.is_set() and time.monotonic() < self.deadline_s:
            frame = self.camera.get_frame(timeout_s=0.1)
            if frame is not None:
                self.frames.put(frame)
                got += 1

    def stop(self) -> None:
        self._stop.set()


def _run_pass(link, cameras: dict[str, Camera], plan: CapturePlan, meanings: list[StepMeaning],
              writer: SessionWriter, pass_index: int, progress, needed: set) -> list:
    """One controller run of ``meanings``; returns the (camera, step) pairs of ``needed`` not stored.

    A repair pass re-shoots a step for every camera (they share the trigger),
    but only the frames in ``needed`` are stored: a frame already in the store
    is never overwritten.
    """
    steps = plan.controller_steps(meanings)
    reports_q = link.subscribe("frame_report")
    done_q = link.subscribe("plan_done")
    shutdown_q = link.subscribe("shutdown")
    duration_s = sum(s.period_us for s in steps) / 1e6
    deadline = time.monotonic() + LEAD_TIME_US / 1e6 + duration_s + 5.0
    readers = {}
    for name, cam in cameras.items():
        cam.arm(TriggerInfo(number_of_events=len(steps),
                            exposure_us=tuple(s.exposure_us for s in steps)))
        readers[name] = _FrameReader(name, cam, len(steps), deadline)
        readers[name].start()
    link.upload_plan(steps)
    link.start_plan(link.clock.now_tick() + LEAD_TIME_US)

    reports: dict[int, dict] = {}
    pending: dict[str, dict[int, object]] = {name: {} for name in cameras}   # frame_id -> frame
    stored: set = set()
    offsets: dict[str, list] = {name: [] for name in cameras}
    done = False
    total = len(needed)

    def try_store(name: str) -> None:
        for fid in sorted(pending[name]):
            if fid not in reports:
                continue
            frame = pending[name].pop(fid)
            rep = reports[fid]
            meaning = meanings[fid]
            width = rep["end_tick"] - rep["start_tick"]
            offset = frame.device_tick - rep["start_tick"]
            offsets[name].append(offset)
            if (name, meaning.index) not in needed:
                continue
            ok = frame.status == FrameStatus.OK
            if ok and abs(frame.exposure_us - width) > EXPOSURE_MATCH_TOL * width + 2:
                ok = False
            if ok and len(offsets[name]) > 1:
                ref = float(np.median(offsets[name]))
                if abs(offset - ref) > plan.frame_period_us / 2:
                    ok = False
            event = {"pass": pass_index, "led": meaning.led, "exposure_index": meaning.exposure_index,
                     "exposure_us": meaning.exposure_us, "frame_id": frame.frame_id,
                     "device_tick": frame.device_tick, "mcu_start_tick": rep["start_tick"],
                     "mcu_end_tick": rep["end_tick"], "host_time": time.time()}
            if not ok:
                writer.record({"camera": name, "step": meaning.index, **event,
                               "status": "rejected", "frame_status": frame.status.value,
                               "frame_exposure_us": frame.exposure_us})
                continue
            writer.write_frame(name, meaning.index, frame.data, {**event, "status": "ok"})
            stored.add((name, meaning.index))
            if progress:
                progress(len(stored), total)

    while time.monotonic() < deadline:
        try:
            msg = shutdown_q.get_nowait()
            raise SafetyShutdown(f"the controller shut down: {msg.fields.get('reason_text', msg.fields)}",
                                 hint="every LED is off; read the reason, fix it, then resume the session")
        except queue.Empty:
            pass
        while True:
            try:
                msg = reports_q.get_nowait()
            except queue.Empty:
                break
            reports[msg.fields["step"]] = msg.fields
        if not done:
            try:
                done_q.get_nowait()
                done = True
            except queue.Empty:
                pass
        for name, reader in readers.items():
            while True:
                try:
                    frame = reader.frames.get_nowait()
                except queue.Empty:
                    break
                pending[name][frame.frame_id] = frame
            try_store(name)
        if done and len(stored) == total:
            break
        time.sleep(0.005)
    for reader in readers.values():
        reader.stop()
    for name, cam in cameras.items():
        cam.disarm()
    if not done:
        raise HardwareError("the controller never reported the end of the sequence",
                            hint="check the controller link; frames already stored are kept")
    missing = sorted(needed - stored)
    for name, step in missing:
        writer.record({"camera": name, "step": step, "pass": pass_index, "status": "missing"})
    return missing


def run_capture(link, cameras: dict[str, Camera], plan: CapturePlan, writer: SessionWriter,
                progress=None, max_repair_passes: int = 2) -> CaptureResult:
    """Run ``plan``; re-shoot missing frames up to ``max_repair_passes`` times."""
    plan.validate()
    if not cameras:
        raise CameraError("no camera is connected", hint="run 'dome doctor' to see which cameras answer")
    t0 = time.monotonic()
    result = CaptureResult()
    meanings = plan.meanings()
    todo = meanings
    needed = {(name, m.index) for name in cameras for m in meanings}
    missing: list = []
    for pass_index in range(1 + max_repair_passes):
        missing = _run_pass(link, cameras, plan, todo, writer, pass_index, progress, needed)
        result.passes += 1
        if pass_index:
            result.repaired += len(needed) - len(missing)
        if not missing:
            break
        needed = set(missing)
        todo = [meanings[s] for s in sorted({step for _, step in missing})]
    result.missing = missing
    result.frames_written = len(meanings) * len(cameras) - len(missing)
    result.wall_s = time.monotonic() - t0
    return result
