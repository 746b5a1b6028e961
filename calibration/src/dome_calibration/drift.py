"""Drift of the LEDs against the previous calibration set.

Each LED's on-axis intensity (mean over colour channels) is divided by the
previous set's; the median ratio over all LEDs is the global change (a
camera gain or supply voltage moving every LED at once), and each LED's
ratio over that median is its own drift.  An LED whose own drift exceeds
``DRIFT_THRESHOLD`` is flagged: a 5% overnight loss is clearly over it, the
day-to-day wander of healthy LEDs (a few tenths of a percent) and the
calibration's repeatability (~0.2%) are clearly under.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skin_model.io.calibration import LightCalibration

DRIFT_THRESHOLD = 0.02
GLOBAL_THRESHOLD = 0.05     # every LED moved together by more than this: check the reference camera


@dataclass
class DriftReport:
    ratio: dict = field(default_factory=dict)        # led -> own drift (ratio over the median ratio)
    global_change: float = 0.0                       # median ratio - 1
    flagged: list = field(default_factory=list)      # (led, why)
    previous_time: str | None = None

    def to_json(self) -> dict:
        return {"ratio": {str(k): v for k, v in self.ratio.items()}, "global_change": self.global_change,
                "flagged": [[l, w] for l, w in self.flagged], "previous_time": self.previous_time,
                "threshold": DRIFT_THRESHOLD}


def compare_lights(new: LightCalibration, old: LightCalibration,
                   threshold: float = DRIFT_THRESHOLD) -> DriftReport:
    """Per-LED drift of ``new`` against ``old`` (LEDs in both)."""
    common = sorted(set(new.intensity) & set(old.intensity))
    report = DriftReport(previous_time=old.meta.get("time"))
    if not common:
        return report
    raw = {l: float(np.mean(new.intensity[l]) / np.mean(old.intensity[l])) for l in common}
    med = float(np.median(list(raw.values())))
    report.global_change = med - 1.0
    for l in common:
        report.ratio[l] = raw[l] / med
        change = report.ratio[l] - 1.0
        if abs(change) > threshold:
            report.flagged.append((l, f"drift: {change:+.1%} since {report.previous_time or 'the last set'} "
                                      f"(threshold {threshold:.0%}); check or replace the LED"))
    if abs(report.global_change) > GLOBAL_THRESHOLD:
        report.flagged.append((-1, f"every LED changed by {report.global_change:+.1%}: check the reference "
                                   "camera's gain and the LED supply"))
    for l in sorted(set(old.intensity) - set(new.intensity)):
        report.flagged.append((l, "calibrated in the last set but not in this one"))
    return report


def drift_history(sets: list[LightCalibration]) -> tuple[list[str], dict[int, list[float]]]:
    """Times and, per LED, mean intensity relative to its first appearance (for the report's plot)."""
    times = [s.meta.get("time", "?") for s in sets]
    first: dict[int, float] = {}
    for s in sets:
        for l in s.intensity:
            first.setdefault(l, float(np.mean(s.intensity[l])))
    series = {l: [float(np.mean(s.intensity[l]) / first[l]) if l in s.intensity else float("nan") for s in sets]
              for l in first}
    return times, series
