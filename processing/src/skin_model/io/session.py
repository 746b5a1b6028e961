"""A captured session as processing sees it: manifest, raw frames, ledger.

Processing reads the store's files directly, through the one reader of
:mod:`dome_formats.ledger` (documents declared in :mod:`dome_formats.session`,
tables in ``docs/data-formats.md``), and never talks to the acquisition
daemon.  A torn last ledger line is not part of the ledger: its frame counts
as missing, exactly as the validator and resume count it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import zarr
from dome_formats.ledger import Ledger, SessionFormatError, session_state
from dome_formats.session import RAW_DIR, LineStatus
from skin_model.errors import SessionDataError


@dataclass
class Session:
    """``manifest`` is the manifest with the final state folded in (status, capture counts, scan);
    ``ledger`` the ledger's whole lines; ``torn_ledger_bytes`` the length of a torn last line."""

    path: Path
    manifest: dict
    ledger: list
    torn_ledger_bytes: int = 0
    _measured: dict | None = None

    @classmethod
    def open(cls, path) -> "Session":
        path = Path(path)
        try:
            state = session_state(path)
        except SessionFormatError as exc:
            raise SessionDataError(str(exc)) from exc
        bad = state.ledger.bad_lines
        if bad:     # a whole line that does not parse: which frame it stood for is unknown
            raise SessionDataError(
                f"the session {path} cannot be processed: line{'s' if len(bad) > 1 else ''} "
                f"{', '.join(map(str, bad[:5]))} of its events.jsonl do{'' if len(bad) > 1 else 'es'} "
                "not parse (damaged after capture); check it with 'dome session validate'")
        return cls(path, state.view(), state.ledger.entries, state.ledger.torn_bytes)

    @property
    def cameras(self) -> list[str]:
        return list(self.manifest["cameras"])

    @property
    def steps(self) -> list[dict]:
        return self.manifest["steps"]

    def stored(self) -> set[tuple[str, int]]:
        """(camera, step) pairs whose frame the ledger says is in the store."""
        return Ledger(entries=self.ledger).stored()

    def missing(self) -> list[tuple[str, int]]:
        have = self.stored()
        return [(c, s["index"]) for c in self.cameras for s in self.steps if (c, s["index"]) not in have]

    def frames(self, camera: str) -> zarr.Array:
        return zarr.open_group(str(self.path / RAW_DIR), mode="r")[camera]

    def exposure_stack(self, camera: str, led: int) -> tuple[np.ndarray, np.ndarray]:
        """Raw frames (E, H, W, C) of one LED at every exposure, and exposures (E,) in s.

        Frames the ledger does not mark stored are left out; an LED with no
        stored frame at all raises :class:`SessionDataError`.  Motion probes
        (steps marked ``probe``) are not part of a bracket.
        """
        frames, exposures_s, _ = self.bracket(camera, led)
        return frames, exposures_s

    def bracket(self, camera: str, led: int) -> tuple[np.ndarray, np.ndarray, list[int]]:
        """:meth:`exposure_stack` and the plan step (E,) of each frame."""
        have = self.stored()
        arr = self.frames(camera)
        sel = [s for s in self.steps if s["led"] == led and (camera, s["index"]) in have and not s.get("probe")]
        if not sel:
            raise SessionDataError(f"camera {camera} has no stored frame of LED {led}")
        sel.sort(key=lambda s: s["exposure_us"])
        frames = np.stack([arr[s["index"]] for s in sel])
        measured = self.measured_exposures_us()
        return frames, np.array([measured.get((camera, s["index"]), s["exposure_us"]) * 1e-6
                                 for s in sel]), [int(s["index"]) for s in sel]

    def measured_exposures_us(self) -> dict[tuple[str, int], float]:
        """The exposure each stored frame really got: its trigger's width by the controller's clock.

        The plan's nominal exposure is what was asked for; the controller's frame
        report says when the trigger really rose and fell, and a camera in
        trigger-width mode integrates exactly that.  On a loaded host running the
        native firmware the edges can be milliseconds late, a large error on a
        4 ms exposure, so the merge uses the measured width wherever the ledger has it.
        A software-triggered frame (its event has ``software_trigger``) exposed for
        the camera's own time, inside a longer LED window: it keeps the plan's.
        """
        if getattr(self, "_measured", None) is None:
            self._measured = {}
            tick_hz = self.manifest.get("controller", {}).get("tick_hz", 1_000_000)
            for e in self.ledger:
                if (e.get("status") == LineStatus.OK.value and "mcu_end_tick" in e
                        and "mcu_start_tick" in e and "software_trigger" not in e):
                    width = (e["mcu_end_tick"] - e["mcu_start_tick"]) * 1e6 / tick_hz
                    self._measured[(e["camera"], e["step"])] = width
        return self._measured

    @property
    def leds(self) -> list[int]:
        return sorted({s["led"] for s in self.steps})
