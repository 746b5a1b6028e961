"""The capture engine: run a plan on the controller, match every frame, repair gaps.

Time is explicit (STYLE habit 7): the controller reports each trigger's real
start and end tick; each camera stamps its frames with its own frame id and
device tick.  A frame is matched to a step by the camera's frame id (the k-th
frame of a camera belongs to the k-th step that triggered it) and the match is
checked against the controller's report: the exposure the camera measured
must equal the trigger width, and the offset between device tick and
controller tick must stay constant.  A frame that fails either check, that is
garbage (wrong shape or pixel type, values beyond the sensor's bit depth), or
never arrives, is not guessed at: it is recorded as missing and re-shot in a
repair pass that lights just those LEDs again.

A run can be limited to the frames a session still misses (``only``: how a
resumed session re-shoots its gaps), stopped by the technician (``abort``),
and watched (``on_frame``, ``on_pass``).  Whatever stops it, the frames
already stored stay stored and the ledger says which they are.
"""

from __future__ import annotations

import queue
import threading
import time
import zlib
from dataclasses import dataclass, field

import numpy as np

from dome_host.devices.camera import Camera, FrameStatus, TriggerInfo
from dome_host.errors import CameraError, DomeError, EXIT_SAFETY, HardwareError, SafetyShutdown
from dome_host.mcu.link import shutdown_text
from dome_host.session.plan import CapturePlan, StepMeaning
from dome_host.store.session_store import SessionWriter

# A camera's measured exposure must match the trigger width to this fraction
# (sensor exposure quantisation is one line time, ~30 us at 12 fps).
EXPOSURE_MATCH_TOL = 0.02
LEAD_TIME_US = 150_000          # start the plan this far in the controller's future
# With no frame report for this long past the expected one, ask the
# controller whether its sequence still runs (a reset loses the plan).
STALL_S = 1.0


class CaptureAborted(DomeError):
    """The technician stopped the capture; every LED is off and stored frames are kept."""

    code = EXIT_SAFETY


class ControllerReset(HardwareError):
    """The controller lost its sequence mid-session (a reset, or a power dip)."""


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
        self._halt = threading.Event()

    def run(self) -> None:
        got = 0
        while got < self.expected and not self._halt.is_set() and time.monotonic() < self.deadline_s:
            frame = self.camera.get_frame(timeout_s=0.1)
            if frame is not None:
                self.frames.put(frame)
                got += 1

    def stop(self) -> None:
        self._halt.set()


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


def _check_controller(link, started_identity) -> None:
    """Raise ControllerReset if the controller no longer answers or no longer runs the sequence."""
    try:
        status = link.status()
    except HardwareError as err:
        raise ControllerReset(f"the controller stopped answering mid-session ({err.message})",
                              hint="frames already stored are kept; the controller turns every LED off "
                                   "when its heartbeat lapses. Check its power and cable, then resume "
                                   "the session") from err
    if status["state"] == 1:        # still running: only slow
        return
    ident = link.identify()
    cause = ident.reset_cause
    was = getattr(started_identity, "reset_cause", None)
    how = (f"it reset (reset cause: {cause})" if cause != was or not status["heartbeat_armed"]
           else f"its sequencer is in state {status['state']}")
    raise ControllerReset(f"the controller stopped the sequence mid-session: {how}",
                          hint="every LED is off; frames already stored are kept. Check the "
                               "controller's power and cable, then resume the session")


def _run_pass(link, cameras: dict[str, Camera], plan: CapturePlan, meanings: list[StepMeaning],
              writer: SessionWriter, pass_index: int, progress, needed: set, stored_before: int,
              total: int, abort, on_frame) -> list:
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
    started_identity = link.identity
    readers = {}
    reports: dict[int, dict] = {}
    pending: dict[str, dict[int, object]] = {name: {} for name in cameras}   # frame_id -> frame
    stored: set = set()
    offsets: dict[str, list] = {name: [] for name in cameras}
    levels = {name: cam.info.saturation for name, cam in cameras.items()}
    done = False
    running = False

    def try_store(name: str) -> None:
        for fid in sorted(pending[name]):
            if fid not in reports:
                continue
            frame = pending[name].pop(fid)
            if fid >= len(meanings):
                continue                # a frame the camera invented: nothing to match it to
            rep = reports[fid]
            meaning = meanings[fid]
            width = rep["end_tick"] - rep["start_tick"]
            offset = frame.device_tick - rep["start_tick"]
            offsets[name].append(offset)
            if (name, meaning.index) not in needed:
                continue
            problem = frame_problem(frame, writer.frame_shape(name), levels[name])
            confirm = getattr(cameras[name], "confirm_against_report", None)   # a software trigger's rule
            if problem is None and confirm is not None:
                problem = confirm(frame, rep)
            elif problem is None and abs(frame.exposure_us - width) > EXPOSURE_MATCH_TOL * width + 2:
                problem = f"exposure {frame.exposure_us} us does not match the trigger's {width} us"
            if problem is None and confirm is None and len(offsets[name]) > 1:
                ref = float(np.median(offsets[name]))
                if abs(offset - ref) > plan.frame_period_us / 2:
                    problem = "its timestamp does not fit this step (frame counter out of step)"
            event = {"pass": pass_index, "led": meaning.led, "exposure_index": meaning.exposure_index,
                     "exposure_us": meaning.exposure_us, "frame_id": frame.frame_id,
                     "device_tick": frame.device_tick, "mcu_start_tick": rep["start_tick"],
                     "mcu_end_tick": rep["end_tick"], "host_time": time.time(),
                     **({"software_trigger": frame.meta["software_trigger"]}
                        if "software_trigger" in frame.meta else {})}
            if problem is not None:
                writer.record({"camera": name, "step": meaning.index, **event,
                               "status": "rejected", "frame_status": frame.status.value,
                               "frame_exposure_us": frame.exposure_us, "reason": problem})
                continue
            crc = zlib.crc32(memoryview(np.ascontiguousarray(frame.data, dtype="<u2")).cast("B"))
            writer.write_frame(name, meaning.index, frame.data, {**event, "status": "ok", "crc32": crc})
            stored.add((name, meaning.index))
            if on_frame:
                on_frame(name, meaning.index, frame.data)
            if progress:
                progress(stored_before + len(stored), total)

    try:
        link.upload_plan(steps)
        deadline = time.monotonic() + LEAD_TIME_US / 1e6 + duration_s + 5.0
        for name, cam in cameras.items():
            cam.arm(TriggerInfo(number_of_events=len(steps),
                                exposure_us=tuple(m.exposure_us for m in meanings)))
            readers[name] = _FrameReader(name, cam, len(steps), deadline)
            readers[name].start()
        t_start = last_check = time.monotonic() + LEAD_TIME_US / 1e6
        link.start_plan(link.clock.now_tick() + LEAD_TIME_US)
        running = True
        while time.monotonic() < deadline:
            if abort is not None and abort.is_set():
                link.abort_plan()
                running = False
                raise CaptureAborted(
                    f"the capture was aborted; every LED is off and "
                    f"{stored_before + len(stored)} frames are stored",
                    hint="resume the session to shoot the rest (dome session resume)")
            try:
                msg = shutdown_q.get_nowait()
                running = False
                raise SafetyShutdown(
                    f"the controller shut down: {shutdown_text(msg.fields.get('reason', -1))}",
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
                    done, running = True, False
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
            if done and len(stored) == len(needed):
                break
            expected_reports = (time.monotonic() - t_start) / (plan.frame_period_us / 1e6)
            stalled = expected_reports - len(reports) > STALL_S / (plan.frame_period_us / 1e6)
            beat_failed = getattr(link, "heartbeat_error", None) is not None
            if not done and (stalled or beat_failed and time.monotonic() - last_check > 0.5):
                _check_controller(link, started_identity)
                last_check = time.monotonic()
                t_start = last_check - len(reports) * plan.frame_period_us / 1e6
            time.sleep(0.005)
        if not done:
            raise HardwareError("the controller never reported the end of the sequence",
                                hint="check the controller link; frames already stored are kept")
    except DomeError:
        if running:
            _stop_lights(link)
        raise
    except OSError as exc:          # the serial port itself failed (cable pulled, controller gone)
        raise ControllerReset(f"the controller stopped answering mid-session (its link failed: {exc})",
                              hint="frames already stored are kept; the controller turns every LED off "
                                   "when its heartbeat lapses. Reconnect it, then resume the session") from exc
    finally:
        for reader in readers.values():
            reader.stop()
        for cam in cameras.values():
            cam.disarm()
        for name, q in (("frame_report", reports_q), ("plan_done", done_q), ("shutdown", shutdown_q)):
            link.unsubscribe(name, q)
    missing = sorted(needed - stored)
    for name, step in missing:
        writer.record({"camera": name, "step": step, "pass": pass_index, "status": "missing"})
    return missing


def _stop_lights(link) -> None:
    """Best effort: stop a running sequence (the firmware's heartbeat watchdog is the backstop)."""
    try:
        link.abort_plan()
    except (DomeError, OSError):
        pass


def run_capture(link, cameras: dict[str, Camera], plan: CapturePlan, writer: SessionWriter,
                progress=None, max_repair_passes: int = 2, only: set | None = None,
                abort: threading.Event | None = None, on_frame=None, on_pass=None) -> CaptureResult:
    """Run ``plan``; re-shoot missing frames up to ``max_repair_passes`` times.

    ``only`` limits the run to those (camera, step) pairs (a resumed session's
    gaps); ``progress(done, total)`` counts frames stored by this run;
    ``on_frame(camera, step, data)`` sees every stored frame;
    ``on_pass(pass_index, n_steps)`` is told when a controller pass starts.
    """
    plan.validate()
    if not cameras:
        raise CameraError("no camera is connected", hint="run 'dome doctor' to see which cameras answer")
    t0 = time.monotonic()
    result = CaptureResult()
    meanings = plan.meanings()
    needed = {(name, m.index) for name in cameras for m in meanings}
    if only is not None:
        needed &= set(only)
    needed = {pair for pair in needed if not writer.is_stored(*pair)}
    total = len(needed)
    missing: list = sorted(needed)
    for pass_index in range(1 + max_repair_passes):
        if not needed:
            break
        if abort is not None and abort.is_set():
            raise CaptureAborted(f"the capture was aborted before pass {pass_index}; every LED is off "
                                 f"and {writer.frames_stored} frames are stored",
                                 hint="resume the session to shoot the rest (dome session resume)")
        todo = [meanings[s] for s in sorted({step for _, step in needed})]
        if on_pass:
            on_pass(pass_index, len(todo))
        missing = _run_pass(link, cameras, plan, todo, writer, pass_index, progress, needed,
                            total - len(needed), total, abort, on_frame)
        result.passes += 1
        if pass_index:
            result.repaired += len(needed) - len(missing)
        needed = set(missing)
    result.missing = missing
    result.frames_written = total - len(missing)
    result.wall_s = time.monotonic() - t0
    return result
