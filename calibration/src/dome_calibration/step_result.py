"""What a calibration step returns: a verdict, its reasons, what to do, and numbers for qc.json.

Every step of the daily routine (:mod:`dome_calibration.daily`,
:mod:`dome_calibration.fiber_step`) returns a :class:`StepResult`; the
routine prints :meth:`StepResult.line` and writes :meth:`StepResult.to_json`
into ``qc.json``.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class StepResult:
    """One step's verdict.

    ``reasons`` say why it failed, or what it checked; ``fix`` what the
    technician should do; ``figures`` the numbers that go into qc.json.
    """

    name: str
    ok: bool
    reasons: list[str] = field(default_factory=list)
    fix: str = ""
    warnings: list[str] = field(default_factory=list)
    figures: dict = field(default_factory=dict)
    wall_s: float = 0.0

    def line(self) -> str:
        mark = "PASS" if self.ok else "FAIL"
        text = f"[{mark}] {self.name} ({self.wall_s:.1f} s): " + "; ".join(self.reasons)
        for w in self.warnings:
            text += f"\n       warning: {w}"
        if not self.ok and self.fix:
            text += f"\n       what to do: {self.fix}"
        return text

    def to_json(self) -> dict:
        return {"name": self.name, "ok": self.ok, "reasons": self.reasons, "fix": self.fix,
                "warnings": self.warnings, "figures": self.figures, "wall_s": self.wall_s}
