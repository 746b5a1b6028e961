"""The lab's dome as the daily calibration's rig (``dome_calibration.rig.CalibrationRig``).

``dome calibrate daily|lights|cameras --rig-config FILE`` opens the same
hardware a capture does (:mod:`dome_host.rigs.lab`: the controller link, the
cameras through the host's backends, line- or software-triggered) and
serves the routine from it:

* ``design()``: the cameras as they report themselves (size, bit depth) and
  their trigger lines; the LEDs' nominal positions from the config's LED
  geometry file, or, with ``geometry = "calibration"``, from the set in force
  (a first calibration needs the file); the reference camera is the first
  camera of the file;
* ``place(target, where)``: asks the technician to put the target there and
  waits for the answer (the fixture is moved by hand); the lens caps and the
  diffuser caps likewise;
* ``capture(camera, exposures, light)``: a controller plan lighting LED
  ``light`` (``None``: no LED; the prompt asked for the work light where the
  step needs it) and triggering every camera at once, frames matched and
  repaired as in a session (:mod:`dome_host.session.calibration_frames`).  The
  routine asks camera by camera; the other cameras' frames of the same plan
  are kept until asked for or until the target moves;
* ``fiber_rig()``: None.  The lab's fiber head is not calibrated by this rig
  yet (it needs the head's design: fiber radii and spot positions); ``dome
  calibrate fiber --rig-config`` refuses, and ``daily`` says that it skips
  the head (:data:`FIBER_NOT_BUILT`).
"""

from __future__ import annotations

import contextlib

import numpy as np

from dome_calibration.rig import CameraUnavailable, RigDesign
from dome_host.errors import DomeError, UsageError
from dome_host.protocol.states import NO_LED
from dome_host.session.calibration_frames import capture_frames
from dome_host.session.resume import prepare_controller
from dome_host.rigs.lab import open_lab_rig
from dome_host.rigs.lab_config import load_lab_config

PROMPTS = {
    "cap": "put the lens cap on every camera and switch the work light off",
    "flat": "put the diffuser cap on every camera and switch the work light on",
    "charuco": "mount the ChArUco board {where}, markers to the cameras, work light on",
    "chart": "mount the colour chart {where}, patches to the cameras, work light on",
    "fluorilon": "put the Fluorilon target {where}, white face to the cameras; work light off, dome closed",
    "empty": "take every target off the fixture",
}


def _fixture(where) -> str:
    """A fixture position as the technician finds it on the fixture's drawing."""
    if where is None:
        return "at the head position"
    c, n = np.asarray(where.centre_mm, float), np.asarray(where.normal, float)
    return (f"on fixture position '{where.name}' (centre {c[0]:.0f}, {c[1]:.0f}, {c[2]:.0f} mm, facing "
            f"{n[0]:+.2f}, {n[1]:+.2f}, {n[2]:+.2f})")


class TechnicianAbsent(DomeError):
    """Nobody answered a placement prompt (the command's input is closed)."""


class LabCalibrationRig:
    """The open lab rig ``handle`` serving the daily routine; ``ask(text)`` returns when it is done."""

    def __init__(self, handle, ask, nominal_positions_mm: dict | None = None):
        self.handle, self.ask = handle, ask
        self._nominal = nominal_positions_mm
        self._placed = 0                     # bumped by every place(): kept frames are of one placement
        self._kept: dict = {}
        self.captures = 0                    # controller plans run

    def design(self) -> RigDesign:
        cfg = self.handle.config
        geometry = self.handle.led_geometry
        if geometry is not None:
            positions = {c: np.asarray(p, float) for c, p in geometry.positions_mm.items()}
        elif self._nominal is not None:
            positions = {c: np.asarray(self._nominal[c], float) for c in self.handle.led_channels
                         if c in self._nominal}
            absent = [c for c in self.handle.led_channels if c not in self._nominal]
            if absent:
                raise UsageError(f"the calibration set in force has no position for LED channel(s) {absent}",
                                 hint=f"give [leds] geometry = FILE in {cfg.path} with every fitted LED's "
                                      "position (docs/hardware-backends.md)")
        else:
            raise UsageError("the daily calibration needs the LEDs' nominal positions, and there is neither "
                             "a geometry file nor a calibration set to take them from",
                             hint=f"give [leds] geometry = FILE and dome_radius_mm in {cfg.path} "
                                  "(docs/hardware-backends.md, the LED geometry file)")
        cams = {name: {"width": cam.info.width, "height": cam.info.height, "bit_depth": cam.info.bit_depth,
                       "trigger_line": self.handle.trigger_lines[name]} for name, cam in self.handle.cameras.items()}
        return RigDesign(cameras=cams, led_positions_mm=positions, reference_camera=next(iter(cfg.cameras)),
                         fiber=False,                 # FIBER_NOT_BUILT
                         meta={"source": "dome_host.session.lab_calibration", "rig_config": str(cfg.path),
                               "rig": cfg.name, "led_geometry": str(geometry.path) if geometry else "calibration"})

    def place(self, target: str, where=None) -> None:
        if target not in PROMPTS:
            raise ValueError(f"unknown target {target!r}; known: {sorted(PROMPTS)}")
        self._placed += 1
        self._kept = {}
        self.ask(PROMPTS[target].format(where=_fixture(where)))

    def capture(self, camera: str, exposures_s, light: int | None) -> np.ndarray:
        if camera not in self.handle.cameras:
            raise CameraUnavailable(camera, "it is not in the rig config")
        exposures_us = tuple(max(1, int(round(float(e) * 1e6))) for e in exposures_s)
        key = (self._placed, exposures_us, NO_LED if light is None else int(light))
        served = key in self._kept and camera not in self._kept[key][0] and camera not in self._kept[key][1]
        if key not in self._kept or served:       # asked again for frames it was given: shoot anew
            got, short = capture_frames(self.handle, key[2], exposures_us)
            self.captures += 1
            self._kept = {key: (got, short)}
        got, short = self._kept[key]
        if camera in short:
            raise CameraUnavailable(camera, f"{short[camera]} of {len(exposures_us)} frames never arrived "
                                            "(repair passes included)")
        return got.pop(camera)

    def fiber_rig(self):
        return None


FIBER_NOT_BUILT = ("calibrating the lab's fiber head is not built yet: it needs the head's design (fiber "
                   "radii, spot positions on its camera), which the rig config does not hold")


def _ask_on_terminal(text: str) -> None:
    print(f"  -> {text}; press Enter when done", flush=True)
    try:
        input()
    except EOFError:
        raise TechnicianAbsent(f"no answer to: {text}",
                               hint="the lab's calibration needs a technician at the dome: run it from a "
                                    "terminal, answering each prompt with Enter") from None


def nominal_from_set(store) -> dict | None:
    """LED positions of the calibration set in force, or None when the store has none."""
    from dome_calibration.store import latest_calibration
    from dome_formats.calibration import LIGHTS
    from skin_model.io.calibration import LightCalibration

    last = latest_calibration(store) if store is not None else None
    if last is None:
        return None
    return LightCalibration.read(last / LIGHTS.name).positions_mm


@contextlib.contextmanager
def open_lab_calibration_rig(config, store=None, ask=_ask_on_terminal):
    """The calibration rig of the lab config file ``config``; its devices are closed on the way out."""
    cfg = load_lab_config(config)
    nominal = nominal_from_set(store) if cfg.geometry_path() is None else None
    with open_lab_rig(cfg) as handle:
        found = prepare_controller(handle.link)     # as a capture does: a leftover plan, a lapsed heartbeat
        if found["cleared_shutdown"] or found["aborted_plan"]:
            print(f"controller: {'aborted a leftover plan; ' if found['aborted_plan'] else ''}"
                  + (f"cleared its latched shutdown ({found['cleared_shutdown']})" if found["cleared_shutdown"]
                     else ""), flush=True)
        yield LabCalibrationRig(handle, ask, nominal)
