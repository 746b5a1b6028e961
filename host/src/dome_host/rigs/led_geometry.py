"""The LED geometry file a lab rig config names: where each fitted LED sits on the dome.

A CSV file, one LED a row, ``#`` starting a comment line::

    # lab dome A, surveyed 2026-11-03; dome centre at the origin, +z up
    channel,x_mm,y_mm,z_mm
    0,0.0,-1000.0,0.0
    5,707.1,-707.1,0.0

The header names the units (``_mm``); a file in other units (``x_m``,
``x_in``) is refused, not converted.  :func:`read_led_geometry` checks, with
an error naming the file, the row and what to do, that

* every row is a channel and three finite coordinates;
* no channel is listed twice and no two channels sit at one point (closer
  than ``MIN_SEPARATION_MM``: a copied row);
* the channels are exactly the config's ``[leds] channels`` (the missing and
  the extra are named);
* every point lies on the sphere of the dome's radius about the origin (the
  dome centre, where the subject's head is) within the config's tolerance.

The daily calibration takes these as the LEDs' nominal positions
(:mod:`dome_host.session.lab_calibration`); it measures the real ones.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dome_host.errors import UsageError

HEADER = ("channel", "x_mm", "y_mm", "z_mm")
# Two LED mounts on a dome are centimetres apart; points this close are one LED listed twice.
MIN_SEPARATION_MM = 1.0


@dataclass(frozen=True)
class LedGeometry:
    path: Path
    positions_mm: dict[int, np.ndarray]        # channel -> (3,) in the dome frame
    radius_mm: float
    worst_radius_error_mm: float

    def describe(self) -> str:
        return (f"{self.path}: {len(self.positions_mm)} LEDs on the {self.radius_mm:g} mm sphere, "
                f"within {self.worst_radius_error_mm:.1f} mm")


def _error(path: Path, message: str, hint: str = "") -> UsageError:
    return UsageError(f"LED geometry {path}: {message}",
                      hint=hint or "fix the geometry file (or give [leds] geometry = \"calibration\"); "
                                   "no device was opened")


def _rows(path: Path):
    try:
        text = path.read_text()
    except OSError as exc:
        raise _error(path, f"cannot be read: {exc.strerror or exc}",
                     "give [leds] geometry the path of the LED geometry file (relative to the rig "
                     "config), or \"calibration\"") from exc
    numbered = [(i + 1, ln) for i, ln in enumerate(text.splitlines())
                if ln.strip() and not ln.lstrip().startswith("#")]
    if not numbered:
        raise _error(path, "holds no header and no LED", f"the first line is {','.join(HEADER)}")
    for (lineno, _), row in zip(numbered, csv.reader(ln for _, ln in numbered)):
        yield lineno, [cell.strip() for cell in row]


def read_led_geometry(path: Path | str, channels, radius_mm: float, tolerance_mm: float) -> LedGeometry:
    """The checked geometry of ``channels``; UsageError saying what is wrong otherwise."""
    path = Path(path)
    rows = _rows(path)
    lineno, header = next(rows)
    if tuple(header) != HEADER:
        units = [h for h in header if h[:1] in "xyz" and h[1:2] == "_" and h[2:] != "mm"]
        why = f"its coordinates are in {units[0][2:]!r}, not mm" if units else f"its header is {','.join(header)}"
        raise _error(path, f"line {lineno}: {why}",
                     f"the header must be {','.join(HEADER)}: positions in millimetres, "
                     "dome centre at the origin (convert the survey; nothing is scaled for you)")
    positions: dict[int, np.ndarray] = {}
    where: dict[int, int] = {}
    for lineno, row in rows:
        if len(row) != 4:
            raise _error(path, f"line {lineno}: {len(row)} fields, not 4 ({','.join(HEADER)})")
        try:
            channel = int(row[0])
            xyz = np.array([float(v) for v in row[1:]])
        except ValueError:
            raise _error(path, f"line {lineno}: {','.join(row)!r} is not a channel and three numbers") from None
        if not np.all(np.isfinite(xyz)):
            raise _error(path, f"line {lineno}: channel {channel} has a coordinate that is not finite")
        if channel in positions:
            raise _error(path, f"line {lineno}: channel {channel} is listed twice (first on line {where[channel]})")
        for other, p in positions.items():
            if np.linalg.norm(p - xyz) < MIN_SEPARATION_MM:
                raise _error(path, f"line {lineno}: channel {channel} sits where channel {other} does "
                                   f"(line {where[other]}): a copied row?")
        positions[channel], where[channel] = xyz, lineno
    wanted = set(int(c) for c in channels)
    missing, extra = sorted(wanted - set(positions)), sorted(set(positions) - wanted)
    if missing or extra:
        said = "; ".join(part for part in (f"no position for channel(s) {missing}" if missing else "",
                                            f"channel(s) {extra} are not in [leds] channels" if extra else "")
                         if part)
        raise _error(path, f"{len(positions)} LEDs for the config's {len(wanted)} channels: {said}",
                     "give one row for each channel of [leds] channels and no other")
    errors = {c: abs(float(np.linalg.norm(p)) - radius_mm) for c, p in positions.items()}
    worst = max(errors, key=errors.get)
    if errors[worst] > tolerance_mm:
        r = float(np.linalg.norm(positions[worst]))
        raise _error(path, f"line {where[worst]}: channel {worst} is {r:.1f} mm from the dome centre, "
                           f"{errors[worst]:.1f} mm off the {radius_mm:g} mm sphere (tolerance "
                           f"{tolerance_mm:g} mm)",
                     "check that row, that the positions are in mm about the dome centre, and "
                     "[leds] dome_radius_mm")
    return LedGeometry(path, positions, radius_mm, errors[worst] if math.isfinite(errors[worst]) else 0.0)
