"""The door and e-stop around a capture: no start while unsafe, every LED off at once when tripped."""

import datetime as dt
import threading
import time

import pytest

from dome_formats.ledger import session_state
from dome_host.catalog import Catalog
from dome_host.protocol.dictionary import SHUTDOWN_REASONS
from dome_host.session.validate import validate_session
from dome_host.session.job import CaptureJob, CaptureRequest
from dome_host.errors import SafetyShutdown
from dome_sim.rigs import provide

pytestmark = pytest.mark.slow
PERIOD_US = 50_000


def _job(store):
    Catalog(store).add_calibration("cal-test", dt.datetime.now(dt.timezone.utc).isoformat(), 24.0,
                                   "calibration/test")
    return CaptureJob(store, CaptureRequest(subject="S0001", frame_period_us=PERIOD_US))


def _options(tmp_path):
    return {"n_leds": 24, "n_cameras": 2, "size_px": 16, "noise": False, "workdir": str(tmp_path / "rig")}


def test_an_open_door_refuses_the_start(tmp_path):
    with provide(_options(tmp_path)) as handle:
        handle.interlocks.set(door_closed=False)
        with pytest.raises(SafetyShutdown, match="not started: the dome door is open"):
            _job(tmp_path / "store").run(handle)
        trace = handle.dome.controller.trace_path.read_text()
    assert " LED " not in trace and " TRIG " not in trace      # nothing lit, nothing triggered
    assert not list((tmp_path / "store").glob("sub-*"))


def test_the_e_stop_mid_sequence_turns_every_led_off_and_keeps_the_frames(tmp_path):
    store = tmp_path / "store"
    with provide(_options(tmp_path)) as handle:
        job = _job(store)
        trace = handle.dome.controller.trace_path

        def press_after_some_flashes():
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline and trace.read_text().count(" LED ") < 12:
                time.sleep(0.01)
            handle.interlocks.set(estop=True)

        presser = threading.Thread(target=press_after_some_flashes)
        presser.start()
        t_press = time.monotonic()
        with pytest.raises(SafetyShutdown, match="stopped: the e-stop is pressed"):
            job.run(handle)
        presser.join()
        status = handle.link.status()
    lines = trace.read_text().splitlines()
    shutdown_at = next(i for i, ln in enumerate(lines) if " SHUTDOWN " in ln)
    led_events = [ln.split() for ln in lines if " LED " in ln]
    assert led_events and led_events[-1][3] == "0"             # the last LED change turned it off
    lit_after = [ln for ln in lines[shutdown_at:] if " LED " in ln and ln.split()[3] != "0"]
    assert lit_after == []                                     # nothing lit once it shut down
    # the host's interlock guard latched the controller's emergency stop (the simulated chain is
    # not wired to the controller, so that is the path here), not some other shutdown
    assert SHUTDOWN_REASONS[status["shutdown_reason"]][0] == "host_request"
    # the frames stored before the press are kept, consistent, and the session says why it stopped
    [session] = list(store.glob("sub-S0001/ses-*"))
    report = validate_session(session)
    assert 0 < report["stored"] < report["expected"]
    assert report["corrupt"] == report["duplicated"] == report["bad_ledger_lines"] == 0
    state = session_state(session)
    assert state.status == "incomplete" and "e-stop is pressed" in state.ledger.stop()["reason"]
    assert state.capture["frames"] == report["stored"]
    assert time.monotonic() - t_press < 20
