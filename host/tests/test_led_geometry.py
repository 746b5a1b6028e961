"""The LED geometry file a lab rig config names: read, checked, and reported by ``dome rig check``."""

from __future__ import annotations

import math
import pathlib
import re
import tomllib

import pytest

from dome_host.cli import main
from dome_host.errors import UsageError
from dome_host.rigs.lab_config import parse_lab_config
from dome_host.rigs.led_geometry import read_led_geometry

CHANNELS = (0, 5, 9)
RADIUS_MM = 1000.0


def survey(channels=CHANNELS, radius_mm=RADIUS_MM) -> list[tuple[int, float, float, float]]:
    """LEDs on a sphere by elevation and azimuth: an independent way to the points."""
    rows = []
    for k, ch in enumerate(channels):
        el, az = math.radians(10 + 20 * k), math.radians(-60 + 50 * k)
        rows.append((ch, radius_mm * math.cos(el) * math.sin(az), -radius_mm * math.cos(el) * math.cos(az),
                     radius_mm * math.sin(el)))
    return rows


def write(path, rows, header="channel,x_mm,y_mm,z_mm"):
    path.write_text("# surveyed, dome centre at the origin\n" + header + "\n"
                    + "".join(f"{c},{x:.3f},{y:.3f},{z:.3f}\n" for c, x, y, z in rows))
    return path


def test_a_surveyed_file_gives_every_channels_position(tmp_path):
    geo = read_led_geometry(write(tmp_path / "leds.csv", survey()), CHANNELS, RADIUS_MM, 5.0)
    assert sorted(geo.positions_mm) == list(CHANNELS)
    ch, x, y, z = survey()[1]
    assert geo.positions_mm[ch].tolist() == pytest.approx([x, y, z], abs=1e-3)   # written to 3 decimals
    assert geo.worst_radius_error_mm < 1e-2


@pytest.mark.parametrize("edit, message", [
    (lambda rows: rows[:2], r"2 LEDs for the config's 3 channels: no position for channel\(s\) \[9\]"),
    (lambda rows: [*rows, (7, 0.0, 0.0, RADIUS_MM)], r"channel\(s\) \[7\] are not in \[leds\] channels"),
    (lambda rows: [*rows, rows[0]], r"line 6: channel 0 is listed twice \(first on line 3\)"),
    (lambda rows: [*rows[:2], (9, *rows[0][1:])], r"line 5: channel 9 sits where channel 0 does"),
    (lambda rows: [*rows[:2], (9, 0.0, 0.0, 1020.0)], r"channel 9 is 1020.0 mm from the dome centre, 20.0 mm off"),
])
def test_a_wrong_file_is_refused_naming_the_line_and_the_fault(tmp_path, edit, message):
    path = write(tmp_path / "leds.csv", edit(survey()))
    with pytest.raises(UsageError, match=message) as err:
        read_led_geometry(path, CHANNELS, RADIUS_MM, 5.0)
    assert str(path) in err.value.message


def test_positions_in_metres_are_refused_not_scaled(tmp_path):
    rows = [(c, x / 1000, y / 1000, z / 1000) for c, x, y, z in survey()]
    path = write(tmp_path / "leds.csv", rows, header="channel,x_m,y_m,z_m")
    with pytest.raises(UsageError, match="its coordinates are in 'm', not mm") as err:
        read_led_geometry(path, CHANNELS, RADIUS_MM, 5.0)
    assert "millimetres" in err.value.hint


def test_a_row_that_is_not_numbers_is_named(tmp_path):
    path = tmp_path / "leds.csv"
    path.write_text("channel,x_mm,y_mm,z_mm\n0,1,2\n")
    with pytest.raises(UsageError, match="line 2: 3 fields, not 4"):
        read_led_geometry(path, (0,), RADIUS_MM, 5.0)
    path.write_text("channel,x_mm,y_mm,z_mm\n0,1,2,north\n")
    with pytest.raises(UsageError, match="line 2: '0,1,2,north' is not a channel and three numbers"):
        read_led_geometry(path, (0,), RADIUS_MM, 5.0)


RIG = """name = "t"
[controller]
link = "serial"
device = "{device}"
[leds]
channels = [0, 5, 9]
geometry = "leds.csv"
dome_radius_mm = 1000.0
radius_tolerance_mm = 5.0
[cameras.cam0]
backend = "v4l2"
device = "{video}"
width_px = 64
height_px = 48
trigger_line = 0
trigger = "software"
trigger_latency_us = 20000
exposure_min_us = 100
exposure_max_us = 50000
"""


def test_a_geometry_file_needs_the_domes_radius():
    text = RIG.format(device="/dev/ttyACM0", video="/dev/video0").replace("dome_radius_mm = 1000.0\n", "")
    with pytest.raises(UsageError, match=r"\[leds\] missing dome_radius_mm"):
        parse_lab_config(tomllib.loads(text), pathlib.Path("lab.toml"))


def _check_line(out: str, name: str) -> str:
    return next(ln for ln in out.splitlines() if re.match(rf"(ok |NO )\s*{re.escape(name)}\b", ln))


def test_rig_check_reports_the_geometry_file(tmp_path, capsys):
    cfg = tmp_path / "lab.toml"
    cfg.write_text(RIG.format(device=tmp_path / "ttyACM9", video=tmp_path / "video7"))
    write(tmp_path / "leds.csv", survey())
    main(["rig", "check", "--config", str(cfg)])
    line = _check_line(capsys.readouterr().out, "led geometry")
    assert line.startswith("ok ") and "3 LEDs on the 1000 mm sphere" in line

    write(tmp_path / "leds.csv", survey()[:2])
    rc = main(["rig", "check", "--config", str(cfg)])
    out = capsys.readouterr().out
    line = _check_line(out, "led geometry")
    assert rc == 10 and line.startswith("NO ") and "no position for channel(s) [9]" in line
    assert out.split(line, 1)[1].splitlines()[1].strip().startswith("what to do: give one row for each channel")
