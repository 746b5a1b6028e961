"""Small rigid head motion during a capture, as a function of time.

The headrest keeps the head still, but not perfectly: breathing and
heartbeat move it by tenths of a millimetre and tenths of a degree over the
25 s sequence.  The motion is a rotation about a pivot in the neck plus a
translation, each a seeded sum of slow sinusoids that is exactly the
identity at t = 0.

References
----------
Weyrich et al. 2006, Section 5 (a chair with a headrest keeps the head still).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def rotation_from_vector(rv: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a rotation vector (3,) in radians (Rodrigues)."""
    angle = float(np.linalg.norm(rv))
    if angle < 1e-15:
        return np.eye(3)
    k = rv / angle
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * kx @ kx


@dataclass
class HeadMotion:
    """Seeded rigid motion; ``pose(t_s)`` maps subject points to world points at time ``t_s``."""

    seed: int = 0
    rotation_amplitude_deg: float = 0.3
    translation_amplitude_mm: float = 0.4
    pivot_mm: tuple[float, float, float] = (0.0, -110.0, -20.0)
    periods_s: tuple[float, float, float] = (4.1, 9.7, 23.0)

    def _coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        rng = np.random.default_rng([self.seed, 0x40710])
        amp = rng.normal(0.0, 1.0, (2, 3, len(self.periods_s))) / np.sqrt(len(self.periods_s))
        phase = rng.uniform(0.0, 2 * np.pi, (2, 3, len(self.periods_s)))
        return amp, phase

    def pose(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(R (3, 3), t_mm (3,)) at time ``t_s``: world = R (p - pivot) + pivot + t_mm."""
        amp, phase = self._coefficients()
        w = 2 * np.pi / np.asarray(self.periods_s)
        wave = np.sum(amp * (np.sin(w * t_s + phase) - np.sin(phase)), axis=-1)      # (2, 3), 0 at t = 0
        rv = np.radians(self.rotation_amplitude_deg) * wave[0]
        return rotation_from_vector(rv), self.translation_amplitude_mm * wave[1]

    def apply(self, points_mm: np.ndarray, t_s: float, normals: np.ndarray | None = None):
        """Moved points (N, 3) at ``t_s`` (and normals (N, 3) if given)."""
        R, t = self.pose(t_s)
        pivot = np.asarray(self.pivot_mm)
        moved = (points_mm - pivot) @ R.T + pivot + t
        return moved if normals is None else (moved, normals @ R.T)

    def truth_json(self, times_s: np.ndarray) -> dict:
        """Poses at ``times_s`` (K,) for the ground-truth record."""
        poses = [self.pose(float(t)) for t in times_s]
        return {"model": "world = R (p - pivot) + pivot + t", "pivot_mm": list(self.pivot_mm),
                "seed": self.seed, "times_s": [float(t) for t in times_s],
                "R": [p[0].tolist() for p in poses], "t_mm": [p[1].tolist() for p in poses]}
