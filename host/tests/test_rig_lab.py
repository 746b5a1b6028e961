"""The lab rig's config file and ``dome rig check``: the docs' template, strictness, and what
rig check says about a wrong serial path, a wrong schema hash and a missing camera.

The schema-hash case needs a controller built from another ``commands.toml``;
instead a small controller at the far end of a real pty answers ``identify``
with another hash (the real McuLink, pyserial and rig check run on this side).
The HID controller link is tested at hidapi's boundary: ``hid.device`` is
replaced by :class:`HidBridge`, which does a USB HID interface's part (one
frame per 64-byte report) in front of the native firmware's link.
The QEMU + fake GigE end-to-end test is tests/test_lab_rig_qemu.py.
"""

from __future__ import annotations

import os
import pathlib
import re
import signal
import subprocess
import threading
import time
import tomllib

import pytest

from dome_host.cli import build_parser, main
from dome_host.errors import UsageError
from dome_host.protocol import FrameDecoder, decode_command, encode_frame, encode_message
from dome_host.protocol.dictionary import CONSTANTS, PROTOCOL_VERSION, SCHEMA_HASH
from dome_host.rigs.lab_config import parse_lab_config
from dome_host.rigs.providers import parse_options, rig_spec

DOCS = pathlib.Path(__file__).resolve().parents[2] / "docs" / "hardware-backends.md"


def template() -> str:
    section = DOCS.read_text().split("## The lab rig (`rigs/lab.py`", 1)[1]
    return re.search(r"```toml\n(.*?)```", section, re.S).group(1)


def parse(text: str):
    return parse_lab_config(tomllib.loads(text), pathlib.Path("lab.toml"))


MINIMAL = """name = "t"
[controller]
link = "serial"
device = "/dev/ttyACM0"
[leds]
channels = [0, 1]
geometry = "calibration"
[cameras.cam0]
backend = "v4l2"
device = "/dev/video0"
width_px = 64
height_px = 48
trigger_line = 0
trigger = "software"
trigger_latency_us = 20000
exposure_min_us = 100
exposure_max_us = 50000
"""


def test_the_template_in_the_docs_parses_and_validates():
    cfg = parse(template())
    assert list(cfg.cameras) == ["cam00", "cam01"]
    assert cfg.controller.link == "serial" and cfg.controller.baud == 1_000_000
    assert {n: c.entry.trigger_line for n, c in cfg.cameras.items()} == {"cam00": 0, "cam01": 1}
    assert cfg.cameras["cam00"].entry.option("address") == "192.168.10.100"
    assert not cfg.software_triggered and cfg.trigger_latency_us == 0
    assert cfg.interlocks.active_level == "low" and cfg.interlocks.estop_offset == 4
    assert cfg.leds.channels == (0, 1, 2, 3, 4, 5) and cfg.geometry_path() is None
    assert cfg.fiber.camera.trigger == "software" and cfg.fiber.setpoint_kpa == 5.0


@pytest.mark.parametrize("table, where", [
    ("", "top level"), ("[controller]", "controller"), ("[leds]", "leds"),
    ("[cameras.cam0]", "cameras.cam0"),
])
def test_an_unknown_key_names_the_key_and_its_table(table, where):
    lines = MINIMAL.splitlines()
    at = lines.index(table) + 1 if table else 1
    lines.insert(at, "bogus_us = 3")
    with pytest.raises(UsageError) as err:
        parse("\n".join(lines))
    assert "unknown key 'bogus_us'" in err.value.message
    assert (f"[{where}]" if table else "[]") in err.value.message


@pytest.mark.parametrize("change, message", [
    (("trigger = \"software\"", "trigger = \"line\""), "trigger_latency_us is only for trigger = \"software\""),
    (("trigger_latency_us = 20000\n", ""), "missing trigger_latency_us"),
    (("exposure_max_us = 50000", "exposure_max_us = 240000"), "exceeds the firmware's LED on-time cap"),
    (("exposure_min_us = 100", "exposure_min_us = 60000"), "exposure_min_us 60000 is above exposure_max_us"),
    (("channels = [0, 1]", "channels = [0, 150]"), "LED channel 150 is outside 0..149"),
    (("channels = [0, 1]", "channels = [1, 1]"), "an LED channel is listed twice"),
    (("link = \"serial\"", "link = \"usb\""), "link = 'usb' is not one of serial, hid, can"),
    (("width_px = 64", "width_px = \"64\""), "width_px = '64' is not a int"),
])
def test_values_are_typed_and_bounded(change, message):
    old, new = change
    assert old in MINIMAL
    with pytest.raises(UsageError, match=re.escape(message)):
        parse(MINIMAL.replace(old, new))


def test_a_rig_mixing_line_and_software_triggers_is_refused():
    mixed = MINIMAL + """[cameras.cam1]
backend = "v4l2"
device = "/dev/video1"
width_px = 64
height_px = 48
trigger_line = 1
trigger = "line"
exposure_min_us = 100
exposure_max_us = 50000
"""
    with pytest.raises(UsageError, match="mixes trigger"):
        parse(mixed)
    with pytest.raises(UsageError, match="trigger_line 0 is also given to camera cam0"):
        parse(mixed.replace("trigger_line = 1", "trigger_line = 0").replace('"line"', '"software"\n'
              'trigger_latency_us = 1000'))


def test_rig_config_selects_the_lab_provider_on_every_command_that_takes_sim():
    parser = build_parser()
    for argv in (["capture", "run", "--subject", "S0042"], ["doctor"], ["daemon", "serve"],
                 ["fiber", "measure", "--session", "SESSION", "--site", "cheek"], ["session", "resume", "3f2a91c0"]):
        try:
            args = parser.parse_args([*argv, "--rig-config", "/etc/facedome/lab.toml"])
        except SystemExit:
            pytest.fail(f"dome {' '.join(argv)} does not take --rig-config")
        assert rig_spec(args) == "lab"
        assert parse_options(args.rig_opt) == {"config": "/etc/facedome/lab.toml"}
    args = parser.parse_args(["capture", "run", "--subject", "S0042", "--sim", "--rig-config", "x.toml"])
    with pytest.raises(UsageError, match="cannot go with --sim"):
        rig_spec(args)
    for verb in ("daily", "lights", "cameras", "fiber"):      # the calibration's rigs are another group
        args = parser.parse_args(["calibrate", verb, "--rig-config", "/etc/facedome/lab.toml"])
        assert str(args.rig_config) == "/etc/facedome/lab.toml"


def test_dome_fiber_measure_refuses_a_lab_rig_without_a_head_before_opening_it(tmp_path, capsys):
    session = tmp_path / "ses"
    session.mkdir()
    (session / "session.json").write_text('{"subject": "S0001", "calibration": {"folder": null}}')
    rig = _rig(tmp_path, str(tmp_path / "ttyACM9"))         # nothing answers there: it is never opened
    rc = main(["fiber", "measure", "--site", "cheek", "--session", str(session), "--rig-config", str(rig),
               "--fiber-calibration", str(tmp_path / "fiber.json")])
    err = capsys.readouterr().err
    assert rc == 2 and "has no fiber sensor head; nothing was measured" in err and "[fiber.camera]" in err


def test_dome_calibrate_refuses_what_the_lab_rig_cannot_do_before_opening_it(tmp_path, capsys):
    rc = main(["calibrate", "fiber", "--store", str(tmp_path), "--rig-config", str(tmp_path / "none.toml")])
    assert rc == 2 and "calibrating the lab's fiber head is not built yet" in capsys.readouterr().err
    rc = main(["calibrate", "daily", "--sim", "--store", str(tmp_path), "--rig-config", "x.toml"])
    assert rc == 2 and "cannot go with --sim" in capsys.readouterr().err


def test_an_unreadable_rig_config_exits_2_naming_the_file(tmp_path, capsys):
    rc = main(["rig", "check", "--config", str(tmp_path / "nope.toml")])
    out = capsys.readouterr()
    assert rc == 2 and "NO  config" in out.out and "nope.toml" in out.out


def _rig(tmp_path, device: str) -> pathlib.Path:
    path = tmp_path / "lab.toml"
    path.write_text(MINIMAL.replace("/dev/ttyACM0", device).replace("/dev/video0", str(tmp_path / "video7")))
    return path


def _line(out: str, check: str) -> tuple[str, str]:
    lines = out.splitlines()
    i = next(i for i, ln in enumerate(lines) if re.match(rf"(ok |NO )\s*{re.escape(check)}\b", ln))
    return lines[i], lines[i + 1] if i + 1 < len(lines) else ""


def test_rig_check_names_a_wrong_serial_path_and_a_missing_camera(tmp_path, capsys):
    rc = main(["rig", "check", "--config", str(_rig(tmp_path, str(tmp_path / "ttyACM9")))])
    out = capsys.readouterr().out
    assert rc == 10
    line, todo = _line(out, "controller")
    assert line.startswith("NO ") and "ttyACM9" in line
    assert todo.strip().startswith("what to do: check the cable and power, and [controller] in")
    line, todo = _line(out, "camera cam0")
    assert line.startswith("NO ") and "video7" in line and "could not be opened" in line
    assert "what to do: check the device node exists" in todo
    assert _line(out, "config")[0].startswith("ok ")


class PtyController(threading.Thread):
    """The far end of a pty: answers identify with ``schema_hash``, everything else not at all."""

    def __init__(self, schema_hash: int):
        super().__init__(daemon=True)
        self.master, self.slave = os.openpty()
        self.path = os.ttyname(self.slave)
        self.schema_hash = schema_hash
        self.stopped = threading.Event()

    def run(self) -> None:
        decoder = FrameDecoder()
        while not self.stopped.is_set():
            try:
                data = os.read(self.master, 256)
            except OSError:
                return
            for frame in decoder.feed(data):
                name, _ = decode_command(frame.payload)
                if name != "identify":
                    continue
                reply = encode_message("identify_response", protocol_version=PROTOCOL_VERSION,
                                       schema_hash=self.schema_hash, reset_cause=0, tick_hz=1_000_000,
                                       max_steps=384, n_leds=150, n_triggers=16, max_led_on_us=250_000,
                                       min_period_us=33_334, heartbeat_timeout_ms=1000)
                os.write(self.master, encode_frame((frame.seq + 1) & 0xFF, reply))

    def close(self) -> None:
        self.stopped.set()
        os.close(self.slave)
        os.close(self.master)


def test_rig_check_names_a_wrong_schema_hash_and_offers_the_flash(tmp_path, capsys):
    controller = PtyController(SCHEMA_HASH ^ 0x00A5_5A00)
    controller.start()
    try:
        rc = main(["rig", "check", "--config", str(_rig(tmp_path, controller.path))])
    finally:
        controller.close()
    out = capsys.readouterr().out
    assert rc == 10
    assert _line(out, "controller")[0].startswith("ok ")
    line, todo = _line(out, "schema hash")
    assert line.startswith("NO ") and f"{SCHEMA_HASH ^ 0x00A55A00:#010x}" in line and f"{SCHEMA_HASH:#010x}" in line
    assert "make firmware, then dome firmware flash" in todo


@pytest.fixture
def native_controller(tmp_path):
    """The native firmware with its link on a pty and SLCAN on a second one (as test_transport_can)."""
    firmware = pathlib.Path(os.environ.get("FACEDOME_FIRMWARE", ""))
    if not firmware.is_file():
        pytest.skip("needs the native firmware: make firmware, then FACEDOME_FIRMWARE=.../facedome-fw")
    slcan = tmp_path / "can.pty"
    proc = subprocess.Popen([str(firmware), "--link", str(tmp_path / "mcu.link"), "--slcan", str(slcan)],
                            stdout=subprocess.PIPE, text=True)
    try:
        serial_line = proc.stdout.readline()
        assert serial_line.startswith("link: /dev/pts/") and proc.stdout.readline().startswith("slcan: ")
        yield {"serial": serial_line.split()[1], "slcan": str(slcan)}
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=5)


class HidBridge:
    """``hid.device`` as the cython hidapi binding has it, its far end the native firmware's link.

    What a controller's USB HID interface does with reports, done here: each
    65-byte output report (id 0, one frame, zero padding) gives its frame to
    the firmware's byte stream; the firmware's answers are cut into frames and
    each is sent back as one zero-padded 64-byte input report.  Only hidapi
    and the USB stack are replaced: the host's HidPort, McuLink and rig check
    and the firmware's protocol are the real ones.
    """

    def __init__(self, pty: str):
        import serial
        from dome_host.mcu._packets import FrameCutter

        self.pty, self.serial_cls, self.cutter = pty, serial.Serial, FrameCutter()
        self.port, self.pending, self.opened_with, self.reports = None, [], None, {"in": 0, "out": 0}

    def open(self, vendor_id, product_id, serial_number=None):
        self.opened_with = (vendor_id, product_id)
        if (vendor_id, product_id) != (CONSTANTS["usb_vid"], CONSTANTS["usb_pid"]):
            raise OSError("open failed")          # what hidapi says when no such device is plugged in
        self.port = self.serial_cls(self.pty, timeout=0)

    def write(self, report):
        report = bytes(report)
        assert len(report) == 65 and report[0] == 0, "report id 0 + 64 bytes"
        n = report[1]
        assert not any(report[1 + n:]), "one frame, then zero padding"
        self.port.write(report[1:1 + n])
        self.reports["out"] += 1
        return len(report)

    def read(self, max_length, timeout_ms=0):
        assert max_length == 64 and timeout_ms > 0, "HidPort never blocks in read"
        deadline = time.monotonic() + timeout_ms / 1000
        while not self.pending and time.monotonic() < deadline:
            self.pending += self.cutter.feed(self.port.read(256))
            if not self.pending:
                time.sleep(0.001)
        if not self.pending:
            return []
        frame = self.pending.pop(0)
        self.reports["in"] += 1
        return list(frame + bytes(64 - len(frame)))

    def close(self):
        self.port.close()


@pytest.mark.parametrize("link", ["serial", "can", "hid"])
def test_rig_check_reaches_the_controller_over_serial_can_and_hid(tmp_path, capsys, native_controller, link,
                                                                   monkeypatch):
    text = MINIMAL.replace("/dev/video0", str(tmp_path / "video7"))
    bridge = None
    if link == "serial":
        text = text.replace("/dev/ttyACM0", native_controller["serial"])
    elif link == "hid":
        import hid

        bridge = HidBridge(native_controller["serial"])
        monkeypatch.setattr(hid, "device", lambda: bridge)
        text = text.replace('device = "/dev/ttyACM0"', "")
        text = text.replace('link = "serial"', 'link = "hid"\nvendor_id = 0x1209\nproduct_id = 0x0001')
    else:
        text = text.replace('link = "serial"\ndevice = "/dev/ttyACM0"',
                            f'link = "can"\ncan_interface = "slcan"\ncan_channel = "{native_controller["slcan"]}"')
    path = tmp_path / "lab.toml"
    path.write_text(text)
    rc = main(["rig", "check", "--config", str(path)])
    out = capsys.readouterr().out
    assert rc == 10                                           # the camera is not there
    assert _line(out, "controller")[0].startswith("ok ") and f"{link} link" in _line(out, "controller")[0]
    assert _line(out, "schema hash")[0].startswith("ok ")
    assert _line(out, "camera cam0")[0].startswith("NO ")
    if bridge is not None:      # identify, the clock mapping's exchanges, status: each one report each way
        assert bridge.opened_with == (0x1209, 0x0001) and bridge.reports["out"] >= 10
        assert bridge.reports["in"] >= bridge.reports["out"] - 1


def test_rig_check_names_an_hid_controller_that_is_not_plugged_in(tmp_path, capsys, monkeypatch):
    import hid

    bridge = HidBridge("/nonexistent")
    monkeypatch.setattr(hid, "device", lambda: bridge)
    text = MINIMAL.replace("/dev/video0", str(tmp_path / "video7")).replace('device = "/dev/ttyACM0"', "")
    path = tmp_path / "lab.toml"
    path.write_text(text.replace('link = "serial"', 'link = "hid"\nproduct_id = 0x00ff'))
    rc = main(["rig", "check", "--config", str(path)])
    line, todo = _line(capsys.readouterr().out, "controller")
    assert rc == 10 and line.startswith("NO ") and "hid link USB 1209:00ff" in line and "USB HID" in line
    assert "[controller] in" in todo
