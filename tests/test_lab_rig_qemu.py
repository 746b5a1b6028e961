"""The lab rig with real parts in software: the STM32F4 image in qemu, GigE Vision fake cameras.

The controller is ``build/stm32/stm32f4/facedome-fw-qemu.elf`` booted in
``qemu-system-arm -M netduinoplus2``, its USART1 on a pty; the cameras are
``arv-fake-gv-camera-0.8`` processes, one 127.0.0.x address each, inside a
private network namespace (``host/tests/netns.py``).  A rig config names
them, software-triggered (the fake cameras have no trigger input), and the
test drives ``dome rig check --config`` and ``dome capture run --rig-config``
through the whole session, then ``dome session validate``.

What this cannot check, because qemu emulates no GPIO on this board: the
LED driver and trigger outputs (the pin writes go nowhere), the cameras'
exposure-active lines (every ``exposure_report`` says no_exposure, which the
capture does not rely on), the e-stop input and the gpiod interlock lines
(the config has no ``[interlocks]``), and the pump's pressure sensor (the
emulation build reads the ADC as 0).  The LED is "lit" only in the
controller's own account: its ``trigger_rise`` and ``frame_report``
messages, which are what the host's software trigger and frame confirmation
use.  The fake cameras' pixel values are not radiometric.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import math
import os
import pathlib
import re
import shutil
import subprocess
import sys
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
ELF = pathlib.Path(os.environ.get("FACEDOME_STM32_ELF", ROOT / "build" / "stm32" / "stm32f4" / "facedome-fw-qemu.elf"))
QEMU = shutil.which("qemu-system-arm")
FAKE = "arv-fake-gv-camera-0.8"
ADDRESSES = ["127.0.0.2", "127.0.0.3", "127.0.0.4"]
FIBER_ADDRESS = "127.0.0.5"       # the fiber head's camera
LEDS = (0, 5, 9)
EXPOSURES_US = (4_000, 12_000)
# The fake camera polls its software trigger at 25 Hz: a trigger waits up to
# 40 ms before the "exposure" starts; 65 ms leaves 25 ms for a loaded host and
# still fits the 83 ms frame period (2 ms settle + 12 ms + 65 ms + 1 ms gap).
LATENCY_US = 65_000
# A step whose camera has not yet answered the previous trigger is skipped and
# re-shot; on a loaded machine the fakes lag, so allow more repair passes.
REPAIR_PASSES = 4
DOME_RADIUS_MM = 1000.0
CAL_EXPOSURE_MIN_US = 50          # the daily bracket starts at 50 us

pytestmark = pytest.mark.slow


def _netns():
    spec = importlib.util.spec_from_file_location("dome_tests_netns", ROOT / "host" / "tests" / "netns.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def rig_toml(pty: str, addresses: list[str], latency_us: int = LATENCY_US) -> str:
    cams = "".join(f"""
[cameras.cam{i}]
backend = "aravis"
address = "{a}"
serial = "LAB{i:02d}"
trigger_line = {i}
trigger = "software"
trigger_latency_us = {latency_us}
pixel_format = "Mono16"
roi_px = [0, 0, 64, 48]
exposure_min_us = 100
exposure_max_us = 100000
""" for i, a in enumerate(addresses))
    fiber = f"""
[fiber]
setpoint_kpa = 5.0
settle_ms = 500

[fiber.camera]
backend = "aravis"
address = "{FIBER_ADDRESS}"
serial = "LABF0"
pixel_format = "Mono16"
roi_px = [0, 0, 64, 48]
trigger = "software"
trigger_latency_us = {latency_us}
exposure_min_us = 1000
exposure_max_us = 40000000
"""
    return f"""name = "qemu and fake GigE cameras"

[controller]
link = "serial"
device = "{pty}"
baud = 1000000

[leds]
channels = [{", ".join(map(str, LEDS))}]
geometry = "calibration"
{cams}{fiber}"""


def _dome(*argv: str) -> subprocess.CompletedProcess:
    """``dome --json ARGV`` through the command line's own entry point, in this process
    (one interpreter start for the whole test instead of one per command)."""
    from dome_host.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(["--json", *argv])
    return subprocess.CompletedProcess(argv, rc, out.getvalue(), err.getvalue())


def _last_json(run: subprocess.CompletedProcess) -> dict:
    lines = [ln for ln in run.stdout.strip().splitlines() if ln.startswith("{")]
    return json.loads(lines[-1]) if lines else {}


# -- inside the namespace -------------------------------------------------------------------

def _boot_qemu(netns) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([QEMU, "-M", "netduinoplus2", "-nographic", "-monitor", "none",
                             "-serial", "pty", "-kernel", str(ELF)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                            text=True, preexec_fn=netns._die_with_parent)
    line = proc.stdout.readline()        # "char device redirected to /dev/pts/N (label serial0)"
    m = re.search(r"/dev/pts/\d+", line)
    assert m, f"qemu did not print its pty: {line!r}"
    return proc, m.group(0)


def _inner(workdir: pathlib.Path) -> dict:
    netns = _netns()
    out: dict = {}
    for i, address in enumerate(ADDRESSES):
        netns.spawn_tied([FAKE, "-i", address, "-s", f"LAB{i:02d}"])
    netns.spawn_tied([FAKE, "-i", FIBER_ADDRESS, "-s", "LABF0"])
    unbound = netns.wait_udp_bound([(a, 3956) for a in [*ADDRESSES, FIBER_ADDRESS]], timeout_s=10)
    assert not unbound, f"fake cameras did not start: {unbound}"
    qemu, pty = _boot_qemu(netns)
    try:
        good = workdir / "lab.toml"
        good.write_text(rig_toml(pty, ADDRESSES))
        t0 = time.monotonic()
        run = _dome("rig", "check", "--config", str(good))
        out["check"] = {"rc": run.returncode, "stdout": run.stdout, "stderr": run.stderr, "s": time.monotonic() - t0}

        missing = workdir / "missing-camera.toml"
        missing.write_text(rig_toml(pty, [*ADDRESSES[:2], "127.0.0.9"]))
        run = _dome("rig", "check", "--config", str(missing))
        out["check_missing"] = {"rc": run.returncode, "stdout": run.stdout, "stderr": run.stderr}

        store = workdir / "store"
        run = _dome("doctor", "--store", str(store), "--rig-config", str(good))
        out["doctor"] = {"rc": run.returncode, "stdout": run.stdout}
        t0 = time.monotonic()
        run = _dome("capture", "run", "--store", str(store), "--rig-config", str(good), "--subject", "S0042",
                    "--exposures-us", ",".join(map(str, EXPOSURES_US)), "--max-repair-passes", str(REPAIR_PASSES),
                    "--allow-stale-calibration", "lab rig test: no calibration on a fake dome")
        out["capture"] = {"rc": run.returncode, "json": _last_json(run), "stderr": run.stderr[-3000:],
                          "s": time.monotonic() - t0}
        session = out["capture"]["json"].get("session")
        if session:
            run = _dome("session", "validate", session)
            out["validate"] = {"rc": run.returncode, "json": _last_json(run), "stdout": run.stdout[-2000:],
                               "stderr": run.stderr[-2000:]}
            ledger = pathlib.Path(session) / "events.jsonl"
            out["events"] = [json.loads(ln) for ln in ledger.read_text().splitlines() if ln.strip()]
            out["manifest"] = json.loads((pathlib.Path(session) / "session.json").read_text())
        out.update(_calibrate(workdir, pty))
        if session:
            out["fiber"] = _fiber(workdir, good, pathlib.Path(session))
    finally:
        qemu.terminate()
        qemu.wait(timeout=5)
    return out


def led_geometry_csv(radius_mm: float = DOME_RADIUS_MM) -> str:
    """The three LEDs on the dome's sphere, by elevation and azimuth."""
    rows = []
    for k, ch in enumerate(LEDS):
        el, az = math.radians(20 + 15 * k), math.radians(-40 + 40 * k)
        rows.append(f"{ch},{radius_mm * math.cos(el) * math.sin(az):.2f},"
                    f"{-radius_mm * math.cos(el) * math.cos(az):.2f},{radius_mm * math.sin(el):.2f}\n")
    return "channel,x_mm,y_mm,z_mm\n" + "".join(rows)


def _calibrate_run(store: pathlib.Path, config: pathlib.Path, answers: str | None, verb: str = "daily"):
    """``dome calibrate VERB --rig-config``, the technician's Enter presses read from ``answers``
    (None: the input is closed, nobody is there)."""
    saved = sys.stdin
    sys.stdin = io.StringIO(answers or "")
    try:
        t0 = time.monotonic()
        run = _dome("calibrate", verb, "--store", str(store), "--rig-config", str(config))
    finally:
        sys.stdin = saved
    return {"rc": run.returncode, "stdout": run.stdout[-4000:], "stderr": run.stderr[-4000:],
            "s": time.monotonic() - t0}


def _calibrate(workdir: pathlib.Path, pty: str) -> dict:
    out = {}
    (workdir / "leds.csv").write_text(led_geometry_csv())
    text = rig_toml(pty, ADDRESSES).replace("exposure_min_us = 100\n", f"exposure_min_us = {CAL_EXPOSURE_MIN_US}\n")
    with_file = workdir / "cal.toml"
    with_file.write_text(text.replace('geometry = "calibration"',
                                      f'geometry = "leds.csv"\ndome_radius_mm = {DOME_RADIUS_MM}'))
    out["calibrate"] = _calibrate_run(workdir / "cal-store", with_file, "\n" * 20)
    out["calibrate_nobody"] = _calibrate_run(workdir / "cal-store-2", with_file, None)
    no_file = workdir / "cal-no-geometry.toml"
    no_file.write_text(text)
    out["calibrate_no_geometry"] = _calibrate_run(workdir / "cal-store-3", no_file, "\n" * 20)
    failed = sorted((workdir / "cal-store" / "calibration").glob("*-failed"))
    out["calibrate_record"] = json.loads((failed[-1] / "qc.json").read_text()) if failed else None
    out["lit"] = _lit_capture(with_file)
    return out


def _fiber(workdir: pathlib.Path, config: pathlib.Path, session: pathlib.Path) -> dict:
    """``dome fiber measure --rig-config``: the head's pump loop runs in the STM32 image."""
    t0 = time.monotonic()
    run = _dome("fiber", "measure", "--site", "forehead", "--session", str(session), "--rig-config", str(config),
                "--fiber-calibration", str(workdir / "fiber-calibration.json"))
    trace = session / "fiber" / "forehead-aborted-suction.csv"
    return {"rc": run.returncode, "stdout": run.stdout[-3000:], "stderr": run.stderr[-3000:],
            "s": time.monotonic() - t0, "trace": trace.read_text() if trace.is_file() else None,
            "site_folder": (session / "fiber" / "forehead").exists()}


def _lit_capture(config: pathlib.Path) -> dict:
    """Two cameras' frames under one LED through the lab calibration rig: one controller plan."""
    from dome_calibration.targets import FLUORILON_POSES
    from dome_host.session.lab_calibration import open_lab_calibration_rig

    asked = []
    with open_lab_calibration_rig(config, ask=asked.append) as rig:
        design = rig.design()
        rig.place("fluorilon", FLUORILON_POSES[0])
        frames = {c: rig.capture(c, [1.5e-3, 6e-3], LEDS[1]).shape for c in ("cam1", "cam0")}
        captures = [rig.captures]
        rig.capture("cam1", [1.5e-3, 6e-3], LEDS[1])          # asked again: shot anew
        captures.append(rig.captures)
        return {"shapes": frames, "captures": captures, "asked": asked,
                "design": {"cameras": design.cameras, "leds": sorted(design.led_positions_mm),
                           "reference": design.reference_camera,
                           "radius_mm": [float(math.dist(p, (0, 0, 0))) for p in design.led_positions_mm.values()]}}


# -- the tests, outside ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def report(tmp_path_factory) -> dict:
    if QEMU is None or not ELF.is_file():
        pytest.skip("needs qemu-system-arm and the STM32 image (make firmware)")
    netns = _netns()
    reason = netns.unavailable_reason(FAKE)
    if reason:
        pytest.skip(reason)
    pytest.importorskip("gi")
    workdir = tmp_path_factory.mktemp("lab")
    # the fiber head's factory calibration (layout and throughput as delivered), for `dome fiber measure`
    from dome_sim.sensor_head.head import SensorHeadSim
    from dome_sim.sim_rig import FIBER_HEAD
    SensorHeadSim(rng=1, n_photons=2000, **FIBER_HEAD).write_calibration(workdir / "fiber-calibration.json")
    t0 = time.monotonic()
    run = netns.run_in_netns([sys.executable, str(pathlib.Path(__file__).resolve()), "--inner", str(workdir)],
                             [*ADDRESSES, FIBER_ADDRESS], timeout_s=300)
    assert run.returncode == 0, f"namespace run failed:\n{run.stdout[-3000:]}\n{run.stderr[-4000:]}"
    out = json.loads(run.stdout.strip().splitlines()[-1])
    out["total_s"] = time.monotonic() - t0
    return out


def _failed_checks(stdout: str) -> list[str]:
    return [ln for ln in stdout.splitlines() if ln.startswith("NO ")]


def _clock_only(failed: list[str]) -> bool:
    """qemu's SysTick loses interrupts on a loaded host, so its clock mapping's
    rms can exceed the 200 us a real controller keeps: that check may fail here
    and only that one."""
    return all(re.match(r"NO\s+clock\b", ln) for ln in failed)


def test_dome_calibrate_runs_the_radiometry_step_on_the_lab_rig(report):
    cal = report["calibrate"]
    # The caps and the diffusers were asked for, every camera's dark frames and 33-exposure
    # flat bracket came through the controller, and the radiometry judged them: the fake
    # cameras' pixels do not grow with exposure, which is what it must refuse.
    assert "put the lens cap on every camera" in cal["stdout"] and "diffuser cap" in cal["stdout"]
    assert cal["rc"] == 3 and "calibration FAILED at step radiometry" in cal["stderr"], cal
    assert "note: calibrating the lab's fiber head is not built yet" in cal["stdout"]
    for cam in ("cam0", "cam1", "cam2"):
        assert f"{cam}: only 0 exposures of the flat-field bracket are between black and saturation" in cal["stderr"]
    assert "check that lens caps and diffusers are on as asked" in cal["stderr"]
    assert report["calibrate_record"]["failed_step"] == "radiometry"
    step = next(ln for ln in cal["stdout"].splitlines() if ln.startswith("[FAIL] radiometry"))
    print(f"lab calibration: {step.split(':', 1)[0]} for 3 cameras x 39 frames through the controller; "
          f"command {cal['s']:.1f} s; fiber measure command {report['fiber']['s']:.1f} s")


def test_dome_calibrate_on_the_lab_rig_says_what_it_lacks(report):
    nobody = report["calibrate_nobody"]
    assert nobody["rc"] == 3 and "no answer to: put the lens cap" in nobody["stderr"]
    assert "needs a technician at the dome" in nobody["stderr"]
    bare = report["calibrate_no_geometry"]
    assert bare["rc"] == 2 and "needs the LEDs' nominal positions" in bare["stderr"]
    assert "give [leds] geometry = FILE and dome_radius_mm" in bare["stderr"]


def test_the_lab_calibration_rig_lights_one_led_for_every_camera_at_once(report):
    lit = report["lit"]
    assert lit["asked"] == ["put the Fluorilon target on fixture position 'centre' (centre 0, 0, 0 mm, facing "
                            "+0.00, +0.00, +1.00), white face to the cameras; work light off, dome closed"]
    assert lit["shapes"] == {"cam1": [2, 48, 64, 1], "cam0": [2, 48, 64, 1]}
    assert lit["captures"] == [1, 2]            # cam0's frames came from the plan cam1 asked for
    design = lit["design"]
    assert design["leds"] == list(LEDS) and design["reference"] == "cam0"
    assert design["cameras"]["cam2"] == {"width": 64, "height": 48, "bit_depth": 16, "trigger_line": 2}
    # written to 2 decimals: 0.01 mm per coordinate
    assert all(abs(r - DOME_RADIUS_MM) < 0.05 for r in design["radius_mm"])


def test_rig_check_passes_on_the_emulated_rig(report):
    check = report["check"]
    failed = _failed_checks(check["stdout"])
    assert check["rc"] == (10 if failed else 0) and _clock_only(failed), check
    for name in ("config", "controller", "schema hash", "camera cam0", "camera cam1", "camera cam2",
                 "camera cam2 trigger", "leds", "fiber head", "fiber camera"):
        assert re.search(rf"^ok\s+{re.escape(name)}\b", check["stdout"], re.M), (name, check["stdout"])


def test_dome_fiber_measure_runs_the_heads_pump_loop_in_the_stm32_image(report):
    # qemu's ADC reads 0 kPa, so the membrane never seals: the firmware's pump loop pumps,
    # reports a leak after its reach timeout (4 s + settle), latches the shutdown with the
    # vent open; the host says so, stores nothing of the site and keeps the suction trace.
    fiber = report["fiber"]
    assert fiber["rc"] == 13, fiber
    assert "forehead: vacuum did not settle" in fiber["stderr"]
    assert "the controller reported leak" in fiber["stderr"] and "the vent open" in fiber["stderr"]
    assert "re-seat the sensor head" in fiber["stderr"]
    assert not fiber["site_folder"]
    rows = [ln.split(",") for ln in fiber["trace"].splitlines()[1:]]
    assert rows and {r[2] for r in rows} <= {"pumping", "leak", "idle"} and rows[0][2] == "pumping"
    assert all(float(r[1]) == 0.0 for r in rows)        # what qemu's ADC gives
    # the leak came from the firmware's reach timeout, before the host's own 10 s wait ran out
    assert 4.0 < float(rows[-1][0]) < 9.0, rows[-1]


def test_rig_check_names_a_missing_camera_with_what_to_do(report):
    check = report["check_missing"]
    assert check["rc"] == 10, check
    failed = _failed_checks(check["stdout"])
    [line] = [ln for ln in failed if "camera cam2" in ln]
    assert "127.0.0.9" in line and "did not answer" in line
    assert _clock_only([ln for ln in failed if ln != line]), failed
    after = check["stdout"].split(line, 1)[1].splitlines()[1]
    assert after.strip().startswith("what to do: check its power and cable"), after
    assert re.search(r"^ok\s+camera cam1\b", check["stdout"], re.M)


def test_dome_doctor_opens_the_lab_rig_from_its_config(report):
    out = report["doctor"]["stdout"]
    for name in ("controller", "safety", "camera cam0", "camera cam1", "camera cam2"):
        assert re.search(rf"^ok\s+{re.escape(name)}\b", out, re.M), (name, out)
    assert re.search(r"^NO\s+calibration\b", out, re.M)      # the fake dome was never calibrated


def test_a_software_triggered_session_is_complete_and_consistent(report):
    cap = report["capture"]
    assert cap["rc"] == 0, cap
    n_steps = len(LEDS) * len(EXPOSURES_US)
    assert cap["json"]["status"] == "complete" and cap["json"]["frames"] == n_steps * len(ADDRESSES), cap
    assert report["validate"]["rc"] == 0, report["validate"]
    assert report["manifest"]["plan"]["trigger_latency_us"] == LATENCY_US


def test_every_stored_frame_was_fired_on_the_controllers_report_and_fits_its_window(report):
    ok = [e for e in report["events"] if e.get("status") == "ok"]
    assert ok
    for e in ok:
        st = e["software_trigger"]
        assert st["rise_tick"] == e["mcu_start_tick"]
        # The LED window the controller reported is the exposure plus the budget; the
        # fall may come late by up to the main loop's 1 ms SysTick wake-up (main.c), plus
        # QEMU's own scheduling of the emulated core on a loaded host (seen: 55 us at load 16).
        window_us = e["mcu_end_tick"] - e["mcu_start_tick"]
        assert 0 <= window_us - (e["exposure_us"] + LATENCY_US) <= 2_000, e
        # Fired after the controller said the LED was lit (host time, same clock) ...
        assert st["fire_host_time"] >= st["report_host_time"]
        # ... and early enough for the whole exposure under the LED.
        assert st["fire_tick"] + e["exposure_us"] <= e["mcu_end_tick"]


def test_processing_reads_the_cameras_exposures_not_the_longer_led_window(report):
    from skin_model.io.session import Session

    session = Session.open(report["capture"]["json"]["session"])
    frames, exposures_s = session.exposure_stack("cam1", LEDS[1])
    assert frames.shape[:2] == (2, 48) and list(exposures_s) == [e * 1e-6 for e in EXPOSURES_US]


def test_the_capture_itself_takes_seconds(report):
    # A pass is the 150 ms lead plus its steps at 83 ms and the cameras' arming; a
    # pass that misses a frame waits the engine's 5 s for it before the repair pass.
    # The commands' wall time around it (imports, opening the rig) depends on the
    # machine's load and is printed.
    passes = report["capture"]["json"]["passes"]
    assert report["capture"]["json"]["wall_s"] < 1.5 + 6.0 * passes, report["capture"]
    ok = [e for e in report["events"] if e.get("status") == "ok"]
    fire_ms = sorted((e["software_trigger"]["fire_host_time"] - e["software_trigger"]["report_host_time"]) * 1e3
                     for e in ok)
    arrive_ms = sorted((e["software_trigger"]["arrival_host_time"] - e["software_trigger"]["fire_host_time"]) * 1e3
                       for e in ok)
    spread_ms = []
    for cam in {e["camera"] for e in ok}:
        offsets = [e["device_tick"] - e["software_trigger"]["fire_host_time"] * 1e6 for e in ok if e["camera"] == cam]
        spread_ms.append((max(offsets) - min(offsets)) / 1e3)
    print(f"software trigger: host fires {fire_ms[len(fire_ms) // 2]:.2f} ms (median, max {fire_ms[-1]:.2f}) after "
          f"trigger_rise; frames arrive {arrive_ms[0]:.0f}-{arrive_ms[-1]:.0f} ms after the trigger (median "
          f"{arrive_ms[len(arrive_ms) // 2]:.0f}); exposure-start spread per camera up to {max(spread_ms):.0f} ms; "
          f"{report['capture']['json']['passes']} pass(es)")
    print(f"lab rig timings: check {report['check']['s']:.1f} s, capture command {report['capture']['s']:.1f} s "
          f"(engine {report['capture']['json']['wall_s']:.1f} s), total {report['total_s']:.1f} s")


if __name__ == "__main__" and sys.argv[1:2] == ["--inner"]:
    print(json.dumps(_inner(pathlib.Path(sys.argv[2]))))
