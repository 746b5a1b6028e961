"""Resuming a session: what the ledger says is stored, what is left, and a safe controller.

A session stopped part-way (the daemon killed, the controller reset, the
disk full, an abort) keeps every frame its ledger marks ``ok``.  Resuming it
re-shoots exactly the other (camera, step) pairs, with the plan and cameras
of its manifest, into the same folder; nothing stored is written again.

Before anything lights, the controller is brought to a known state: a
sequence still running from the lost host is aborted, and a shutdown it
latched by itself (its heartbeat lapsed when the host died) is reported and
cleared.  A shutdown whose cause is still present (an e-stop held down) is
not cleared, and the resume stops with the controller's own reason.
"""

from __future__ import annotations

from pathlib import Path

from dome_formats.ledger import SessionFormatError, read_ledger, read_manifest
from dome_host.errors import CameraError, HardwareError, ProtocolMismatch, UsageError
from dome_host.mcu.link import shutdown_text
from dome_host.protocol.states import ControllerState
from dome_host.session.plan import CapturePlan
from dome_host.store.session_store import repair_ledger_tail


def load_manifest(session: Path) -> dict:
    try:
        return read_manifest(session)
    except SessionFormatError as exc:
        raise UsageError(str(exc), hint="give a folder sub-<id>/ses-<time> of the store "
                                        "(dome session list)") from exc


def plan_from_manifest(manifest: dict) -> CapturePlan:
    p = manifest["plan"]
    return CapturePlan(leds=tuple(p["leds"]), exposures_us=tuple(p["exposures_us"]),
                       trigger_lines=dict(p["trigger_lines"]), order=p["order"],
                       settle_us=p["settle_us"], frame_period_us=p["frame_period_us"],
                       level=p["level"], trigger_latency_us=p.get("trigger_latency_us", 0),
                       probe_every=p.get("probe_every", 0), probe_led=p.get("probe_led"))


def stored_frames(session: Path) -> set:
    """The (camera, step) pairs the ledger marks stored (a torn last line: see dome_formats.ledger)."""
    return read_ledger(session).stored()


def missing_frames(session: Path) -> set:
    """The (camera, step) pairs of the manifest that the ledger does not mark stored."""
    manifest = load_manifest(session)
    expected = {(name, s["index"]) for name in manifest.get("cameras", {})
                for s in manifest.get("steps", [])}
    return expected - stored_frames(session)


def check_rig(manifest: dict, handle) -> None:
    """Refuse to resume on a rig that would not give the same kind of frames."""
    want = set(manifest.get("cameras", {}))
    have = set(handle.cameras)
    if want - have:
        raise CameraError(f"cameras {', '.join(sorted(want - have))} of this session are not connected; "
                          "nothing was re-shot", hint="connect them (dome doctor lists what answers), "
                                                      "then resume again")
    for name in want:
        info, was = handle.cameras[name].info, manifest["cameras"][name]
        if (info.height, info.width, info.channels) != (was["height"], was["width"], was["channels"]):
            raise CameraError(f"camera {name} now gives {info.width}x{info.height}x{info.channels} "
                              f"frames, the session holds {was['width']}x{was['height']}x{was['channels']}",
                              hint="restore the camera's settings, then resume")
    lines = manifest["plan"]["trigger_lines"]
    if any(handle.trigger_lines.get(n) != lines[n] for n in want):
        raise UsageError("the cameras' trigger lines differ from the session's plan; nothing was re-shot",
                         hint="rewire the trigger lines as they were, then resume")
    was_hash = manifest.get("controller", {}).get("schema_hash")
    now_hash = f"{handle.identity.schema_hash:08x}"
    if was_hash and was_hash != now_hash:
        raise ProtocolMismatch(f"the session was captured with controller schema {was_hash}; the "
                               f"controller now runs {now_hash}", hint="flash the firmware the session "
                               "started with, or start a new session")


def prepare_controller(link) -> dict:
    """Abort a leftover sequence and clear a latched shutdown; returns what was found."""
    try:
        status = link.status()
    except OSError as exc:
        raise HardwareError(f"the controller link failed: {exc}; nothing was captured",
                            hint="check the controller's cable and power (dome doctor)") from exc
    found = {"state": status["state"], "cleared_shutdown": None, "aborted_plan": False}
    if status["state"] == ControllerState.RUNNING:
        link.abort_plan()
        found["aborted_plan"] = True
        status = link.status()
    if status["state"] == ControllerState.SHUTDOWN:
        found["cleared_shutdown"] = shutdown_text(status["shutdown_reason"])
        link.clear_shutdown()        # raises SafetyShutdown if the cause is still there
    return found


def prepare_session(session: Path) -> tuple[dict, set, int]:
    """(manifest, missing pairs, torn ledger bytes removed) of a session about to resume."""
    torn = repair_ledger_tail(session)
    manifest = load_manifest(session)
    return manifest, missing_frames(session), torn
