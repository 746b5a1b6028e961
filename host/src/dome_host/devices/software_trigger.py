"""A camera without a trigger input, fired by the host when the controller says the LED is lit.

Many small domes use USB or GigE cameras with no trigger line.  This adapter
puts such a camera behind the same :class:`~dome_host.devices.camera.Camera`
protocol as a line-triggered one: armed, it arms the camera for SOFTWARE
triggers and listens for the controller's ``trigger_rise`` message (sent when
a step's LED is lit and settled and its trigger lines rise); when the step's
trigger mask holds this camera's line, it fires the camera's software
trigger at once.

Pairing frames with steps.  A camera that gets a second software trigger
before it has answered the first may merge the two (the fake GigE camera
does), and its frame counter would then name every later frame after the
wrong step.  So the adapter keeps one trigger outstanding at a time: it fires
for a step only when the previous trigger's frame is in, and names each
frame (``Frame.frame_id``) after the step whose trigger it answered.  A step
it could not fire for (its frame still outstanding) simply has no frame and
is re-shot in a repair pass; a trigger that never gets a frame within
``LOST_AFTER_S`` stops the firing for the rest of the pass, since a late
frame could no longer be told from the next one.

Time (STYLE habit 7): each fired trigger keeps the step, the controller's
rise tick, the host times the message came and the trigger went out, and the
fire tick, the rise tick plus the host's reaction.  That is measured from
the message, not through the clock mapping, so it holds when the controller's
clock wanders (qemu's does, by up to a percent on a loaded host); it is low
by the link's one-way latency (about half a round trip, 0.1-1 ms on USB
serial).

The controller keeps each step's LED lit for the exposure plus the rig's
trigger latency budget (the capture plan's ``trigger_latency_us``).
:meth:`confirm_against_report` is the capture engine's check of a frame
against the controller's ``frame_report`` of its step, in place of the
line-triggered rule (exposure equals trigger width):

* the frame answers the trigger fired for this step, at the reported rise;
* the camera applied the planned exposure;
* the host fired early enough for a whole exposure before the LED went off;
* the camera began exposing no later after the trigger than its fastest
  reaction seen so far plus what is left of the budget.  Without an
  exposure-active line the camera's absolute reaction time cannot be seen,
  only its spread; the budget is measured once per camera model
  (docs/hardware-backends.md).
"""

from __future__ import annotations

import dataclasses
import queue
import threading
import time

from dome_host.devices.camera import CameraInfo, Frame, TriggerInfo, TriggerMode
from dome_host.errors import CameraError

# The camera's applied exposure against the plan's (the backends read the
# value back; sensors quantise exposure to one line time, ~30 us at 12 fps).
EXPOSURE_MATCH_TOL = 0.02
# A trigger without a frame for this long is lost: 10 frame periods at the
# paper's 12 fps, far beyond any exposure, readout and GigE transfer.
LOST_AFTER_S = 0.8
WAIT_S = 0.02


class SoftwareTriggeredCamera:
    """``camera`` (with ``software_trigger()``) fired on ``link``'s trigger_rise for ``trigger_line``."""

    def __init__(self, camera, link, trigger_line: int, latency_budget_us: int):
        if not callable(getattr(camera, "software_trigger", None)):
            raise CameraError(f"camera {getattr(camera, 'name', '?')} has no software trigger",
                              hint="use trigger = \"line\" for it, or a backend with a software "
                                   "trigger (aravis, v4l2 with a trigger_software control)")
        self.camera, self.link = camera, link
        self.name = getattr(camera, "name", f"line{trigger_line}")
        self.trigger_line, self.latency_budget_us = trigger_line, latency_budget_us
        self._planned: tuple[int, ...] = ()
        self._fastest_us: int | None = None        # least device tick minus host fire time seen
        self._frames: queue.Queue = queue.Queue()
        self._lock = threading.Lock()
        self._outstanding: dict | None = None      # the fired trigger awaiting its frame
        self._threads: list[threading.Thread] = []
        self._queue = None
        self._stop = threading.Event()
        self.skipped: list[int] = []               # steps not fired for: a frame still outstanding
        self.error: Exception | None = None

    @property
    def info(self) -> CameraInfo:
        return self.camera.info

    def arm(self, trigger: TriggerInfo) -> None:
        """Arm the camera for software triggers and start listening for the controller's rises."""
        self.disarm()
        self.camera.arm(dataclasses.replace(trigger, mode=TriggerMode.SOFTWARE))
        self._planned, self._frames, self._outstanding = tuple(trigger.exposure_us), queue.Queue(), None
        self.skipped, self.error = [], None
        self._queue = self.link.subscribe("trigger_rise")
        self._stop.clear()
        self._threads = [threading.Thread(target=self._listen, args=(self._queue,), daemon=True,
                                          name=f"swtrigger-{self.name}"),
                         threading.Thread(target=self._pump, daemon=True, name=f"swframes-{self.name}")]
        for t in self._threads:
            t.start()

    def _listen(self, q: queue.Queue) -> None:
        bit = 1 << self.trigger_line
        lost = False
        while not self._stop.is_set():
            try:
                msg = q.get(timeout=WAIT_S)
            except queue.Empty:
                continue
            if not msg.fields["trigger_mask"] & bit:
                continue
            step = msg.fields["step"]
            with self._lock:
                pending = self._outstanding
                if pending is not None and msg.host_time - pending["fire_host_time"] > LOST_AFTER_S:
                    lost = True
                if lost or pending is not None:
                    self.skipped.append(step)
                    continue
                t_fire = time.monotonic()
                self._outstanding = {"step": step, "rise_tick": msg.fields["tick"],
                                     "report_host_time": msg.host_time, "fire_host_time": t_fire,
                                     "fire_tick": msg.fields["tick"] + int(round((t_fire - msg.host_time) * 1e6))}
            planned = self._planned[step] if step < len(self._planned) else None
            try:
                self.camera.software_trigger(exposure_us=planned)
            except CameraError as exc:          # this step's frame will be missing and re-shot
                self.error = exc
                with self._lock:
                    self._outstanding = None

    def _pump(self) -> None:
        while not self._stop.is_set():
            frame = self.camera.get_frame(WAIT_S)
            if frame is None:
                continue
            with self._lock:
                fired, self._outstanding = self._outstanding, None
            frame.meta["camera_frame_id"] = frame.frame_id
            if fired is None:
                continue                        # a frame no trigger of this pass asked for
            frame.meta["software_trigger"] = {**fired, "arrival_host_time": time.monotonic()}
            frame.frame_id = fired["step"]
            self._frames.put(frame)

    def get_frame(self, timeout_s: float) -> Frame | None:
        try:
            return self._frames.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def confirm_against_report(self, frame: Frame, report: dict) -> str | None:
        """Why ``frame`` does not fit the controller's ``report`` of its step; None if it does."""
        fired = frame.meta.get("software_trigger")
        if fired is None:
            return "no software trigger was fired for it"
        if fired["step"] != report["step"] or fired["rise_tick"] != report["start_tick"]:
            return f"it answers the trigger of step {fired['step']}, not step {report['step']}"
        planned = self._planned[frame.frame_id] if frame.frame_id < len(self._planned) else 0
        if planned and abs(frame.exposure_us - planned) > EXPOSURE_MATCH_TOL * planned + 2:
            return f"exposure {frame.exposure_us} us is not the planned {planned} us"
        slack_us = report["end_tick"] - report["start_tick"] - planned
        fired_after_us = fired["fire_tick"] - report["start_tick"]
        if fired_after_us > slack_us:
            return (f"the trigger went out {fired_after_us} us after the LED was lit, past the "
                    f"{slack_us} us budget: no whole exposure fits under the LED")
        # The camera's clock against the host's (both true time, ppm apart), kept
        # over every pass: the reaction is measured from the moment the host fired.
        offset_us = frame.device_tick - int(round(fired["fire_host_time"] * 1e6))
        if self._fastest_us is None or offset_us < self._fastest_us:
            self._fastest_us = offset_us
        late_us = offset_us - self._fastest_us
        if late_us > slack_us - max(fired_after_us, 0):
            return (f"the camera began exposing {late_us} us later than its fastest reaction, past "
                    f"what the {slack_us} us budget leaves: raise trigger_latency_us")
        return None

    def disarm(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=1.0)
        if self._queue is not None:
            self.link.unsubscribe("trigger_rise", self._queue)
        self._threads, self._queue = [], None
        self.camera.disarm()

    def close(self) -> None:
        self.disarm()
        self.camera.close()
