"""``dome fiber measure --site forehead|cheek|chin``: one subsurface measurement site.

The sequence (Weyrich 2006, Sec. 5.4): the controller's pump loop brings the
membrane to its set vacuum and reports it settled; the source fiber's LED is
lit; 23 brackets 2/3 stop apart are captured; the LED goes off and the pump
vents.  Then HDR, spot integration, R(r) and the profile fits
(``fiber_sensor.measure``).  Results go to ``<session>/fiber/<site>/``, a
folder that is never overwritten; the suction trace of the site is kept
beside them.  A leak or a lost vacuum mid-bracket stops the site with the
pump off and the vent open (the firmware latches that itself) and says so.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

from dome_host.rigs.providers import add_rig_arguments, open_rig, parse_options, rig_spec
from dome_host.errors import DomeError, SafetyShutdown, UsageError
from dome_host.mcu.sensor_head import McuSensorHead

SITES = ("forehead", "cheek", "chin")
FIBER_CALIBRATION_FILE = "fiber-sensor.json"     # written by the daily calibration's fiber step


def register(nouns) -> None:
    parser = nouns.add_parser("fiber", help="subsurface measurements with the fiber sensor head")
    verbs = parser.add_subparsers(dest="verb", metavar="VERB")
    verbs.required = True
    m = verbs.add_parser("measure", help="measure one site into a session")
    m.add_argument("--site", required=True, choices=SITES)
    m.add_argument("--session", required=True, type=Path, help="the subject's session folder")
    m.add_argument("--fiber-calibration", type=Path,
                   help="fiber-sensor.json (default: the one of the session's calibration set)")
    m.add_argument("--adaptive", action="store_true",
                   help="stop bracketing once every fiber is well exposed (faster, see docs/fiber-sensor.md)")
    m.add_argument("--temperature-c", type=float, default=20.0, help="fiber camera sensor temperature")
    m.add_argument("--setpoint-kpa", type=float, default=5.0, help="membrane suction (firmware caps it)")
    add_rig_arguments(m)
    m.set_defaults(handler=fiber_measure)


def _calibration_path(args) -> Path:
    if args.fiber_calibration:
        return args.fiber_calibration
    manifest = json.loads((args.session / "session.json").read_text())
    folder = (manifest.get("calibration") or {}).get("folder")
    if not folder:
        raise UsageError("the session names no calibration set, so no fiber calibration is known",
                         hint="give --fiber-calibration FILE or run 'dome calibrate fiber'")
    path = args.session / folder / FIBER_CALIBRATION_FILE
    if not path.exists():
        raise UsageError(f"the session's calibration set has no fiber calibration ({path})",
                         hint="run 'dome calibrate fiber' before measuring")
    return path


class _SuctionTrace(threading.Thread):
    """Samples the firmware's vacuum reading at 20 Hz while a site is measured."""

    def __init__(self, head: McuSensorHead):
        super().__init__(daemon=True, name="suction-trace")
        self.head, self.rows, self._halt = head, [], threading.Event()

    def run(self) -> None:
        t0 = time.monotonic()
        while not self._halt.wait(0.05):
            try:
                s = self.head.status()
            except DomeError:
                continue
            self.rows.append((time.monotonic() - t0, s.vacuum_kpa, s.state, int(s.vent_open)))

    def stop(self) -> list:
        self._halt.set()
        self.join()
        return self.rows


def measure_with(handle, session: Path, site: str, calibration_path: Path, adaptive: bool = False,
                 temperature_c: float = 20.0, setpoint_kpa: float = 5.0, progress=print) -> dict:
    """Measure ``site`` on an open rig handle; returns the per-model sigma_tr."""
    from fiber_sensor import read_fiber_calibration
    from fiber_sensor.measure import measure_site
    from fiber_sensor.sequence import VacuumError, VacuumLostError

    manifest = json.loads((session / "session.json").read_text())
    try:
        calibration = read_fiber_calibration(calibration_path)
    except (OSError, ValueError) as exc:
        raise UsageError(f"the fiber calibration {calibration_path} cannot be used: {exc}",
                         hint="run 'dome calibrate fiber' for a new one; nothing was measured") from exc
    head = handle.sensor_head
    head.setpoint_kpa = setpoint_kpa
    site_dir = session / "fiber" / site
    if site_dir.exists():
        raise UsageError(f"{site} was already measured in this session ({site_dir}); it is kept",
                         hint="measure it in a new session, or choose another site")
    place = getattr(handle, "place_fiber_head", None)
    if place is not None:           # a simulated rig is told where the head sits (a real one is placed by hand)
        place(site)
    trace = _SuctionTrace(head)
    trace.start()
    progress(f"  {site}: waiting for the membrane to settle at {setpoint_kpa:.1f} kPa, then 23 brackets")
    try:
        result = measure_site(handle.fiber_camera, head, calibration, site_dir, site=site,
                              subject=manifest.get("subject", ""), temperature_c=temperature_c,
                              adaptive=adaptive)
    except (VacuumLostError, VacuumError, SafetyShutdown) as exc:
        rows = trace.stop()
        status = _make_safe(head)
        kept = session / "fiber" / f"{site}-aborted-suction.csv"
        _write_trace(kept, rows)
        raise SafetyShutdown(
            f"{site}: {exc}; the source LED is off, the pump off, the vent "
            f"{'open' if status.vent_open else 'NOT open: check the head'}",
            hint=f"re-seat the sensor head, clear the shutdown ('dome doctor') and measure {site} again; "
                 f"nothing of this site was stored, its suction trace is in {kept}") from exc
    except BaseException:
        trace.stop()
        _make_safe(head)
        raise
    rows = trace.stop()
    _make_safe(head)
    _write_trace(site_dir / "suction.csv", rows)
    out = {m: [float(x) for x in v] for m, v in result.sigma_tr.items()}
    progress(f"  {site}: sigma_tr (mm^-1, r/g/b) " +
             "; ".join(f"{m}: " + ", ".join(f"{x:.3f}" for x in v) for m, v in out.items()))
    return {"site": site, "folder": str(site_dir), "sigma_tr": out,
            "brackets": int(len(result.brackets.exposures_s))}


def _make_safe(head: McuSensorHead):
    """Source off, pump off, vent open (a latched controller already is); the resulting status."""
    head.source_off()
    head.pump_off()
    return head.status()


def _write_trace(path: Path, rows: list) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "x") as fh:
        fh.write("t_s,vacuum_kpa,state,vent_open\n")
        for t, v, state, vent in rows:
            fh.write(f"{t:.3f},{v:.3f},{state},{vent}\n")


def fiber_measure(args) -> dict:
    spec = rig_spec(args)
    calibration_path = _calibration_path(args)
    with open_rig(spec, parse_options(args.rig_opt)) as handle:
        if not hasattr(handle, "fiber_camera"):
            raise UsageError(f"the rig {spec!r} has no fiber sensor head")
        return measure_with(handle, args.session, args.site, calibration_path, args.adaptive,
                            args.temperature_c, args.setpoint_kpa)
