"""The session manifest (``session.json``): what processing needs to know of a capture."""

from __future__ import annotations

import platform
from importlib.metadata import version

from dome_host.session.plan import CapturePlan


def session_manifest(plan: CapturePlan, cameras: dict, identity, calibration: dict,
                     operator: str = "", purpose: str = "subject", subject_at_capture=None) -> dict:
    """``cameras`` maps name -> CameraInfo; ``identity`` is the controller's identify reply;
    ``subject_at_capture`` (a :class:`~dome_host.session.subject_at_capture.SubjectAtCapture`),
    when given, is kept as the manifest's ``subject_at_capture``."""
    extra = {} if subject_at_capture is None else {"subject_at_capture": subject_at_capture.to_json()}
    return {
        "purpose": purpose,
        "operator": operator,
        "plan": plan.to_json(),
        "steps": [{"index": m.index, "led": m.led, "exposure_index": m.exposure_index,
                   "exposure_us": m.exposure_us, **({"probe": True} if m.probe else {})}
                  for m in plan.meanings()],
        "cameras": {name: {"serial": info.serial, "width": info.width, "height": info.height,
                           "channels": info.channels, "bit_depth": info.bit_depth,
                           "black_level": info.black_level, "saturation": info.saturation}
                    for name, info in cameras.items()},
        "controller": {"protocol_version": identity.protocol_version,
                       "tick_hz": identity.tick_hz, "reset_cause": identity.reset_cause,
                       "schema_hash": f"{identity.schema_hash:08x}"},
        "calibration": calibration,
        "versions": {"dome_host": version("dome-host"), "python": platform.python_version()},
        **extra,
    }
