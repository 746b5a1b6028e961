"""Calibration targets, as the daily routine knows them: pose, size and reflectance.

A target is flat.  Its pose is one of the fixture positions of the dome's
target mount (the technician puts the target on the numbered position the
routine asks for); a pose is the target's centre and a rotation whose
columns are the target's in-plane x axis, in-plane y axis and normal, in
world coordinates (millimetres, head centre at the origin, face along +z).

The Fluorilon plan covers the directions from every LED to the face region:
one flat target at the head centre sees only a narrow band of directions
from a grazing LED, so it is also placed forward and tilted four ways.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def rotation_towards(tilt_x_deg: float = 0.0, tilt_y_deg: float = 0.0) -> np.ndarray:
    """Rotation (3, 3), target to world, that turns the normal +z by ``tilt_x_deg`` towards +x,
    then by ``tilt_y_deg`` towards +y."""
    ax, ay = np.radians(tilt_x_deg), np.radians(tilt_y_deg)
    ry = np.array([[np.cos(ax), 0, np.sin(ax)], [0, 1, 0], [-np.sin(ax), 0, np.cos(ax)]])
    rx = np.array([[1, 0, 0], [0, np.cos(ay), np.sin(ay)], [0, -np.sin(ay), np.cos(ay)]])
    return rx @ ry


@dataclass(frozen=True)
class TargetPose:
    """Where a flat target sits: ``centre_mm`` (3,), ``rotation`` (3, 3) target-to-world."""

    name: str
    centre_mm: tuple[float, float, float]
    rotation: tuple = tuple(map(tuple, np.eye(3)))

    @property
    def R(self) -> np.ndarray:
        return np.asarray(self.rotation, float)

    @property
    def normal(self) -> np.ndarray:
        return self.R[:, 2]

    def to_world(self, points_target_mm: np.ndarray) -> np.ndarray:
        """World points (N, 3) of target-plane points (N, 2) or (N, 3)."""
        p = np.asarray(points_target_mm, float)
        if p.shape[1] == 2:
            p = np.column_stack([p, np.zeros(len(p))])
        return p @ self.R.T + np.asarray(self.centre_mm, float)

    def to_json(self) -> dict:
        return {"name": self.name, "centre_mm": list(self.centre_mm), "rotation": self.R.tolist()}


def pose(name: str, centre_mm=(0.0, 0.0, 0.0), tilt_x_deg: float = 0.0, tilt_y_deg: float = 0.0) -> TargetPose:
    return TargetPose(name, tuple(float(x) for x in centre_mm),
                      tuple(map(tuple, rotation_towards(tilt_x_deg, tilt_y_deg))))


# fixture positions of the Fluorilon target; the first is the head-centre reference pose
FLUORILON_POSES: tuple[TargetPose, ...] = (
    pose("centre"),
    pose("forward", (0.0, 0.0, 70.0)),
    pose("tilt+x", (0.0, 0.0, 35.0), tilt_x_deg=40.0),
    pose("tilt-x", (0.0, 0.0, 35.0), tilt_x_deg=-40.0),
    pose("tilt+y", (0.0, 0.0, 35.0), tilt_y_deg=40.0),
    pose("tilt-y", (0.0, 0.0, 35.0), tilt_y_deg=-40.0),
)


@dataclass(frozen=True)
class PlanarTarget:
    """A flat diffuse reflectance standard (Fluorilon) at a known pose."""

    center_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    radius_mm: float = 150.0
    reflectance: float = 0.99          # the certificate's hemispherical reflectance

    @classmethod
    def at(cls, where: TargetPose, radius_mm: float = 150.0, reflectance: float = 0.99) -> "PlanarTarget":
        return cls(tuple(where.centre_mm), tuple(float(x) for x in where.normal), radius_mm, reflectance)

    def intersect(self, origin: np.ndarray, dirs: np.ndarray):
        """Points (H, W, 3) where rays hit the plane, and a mask of hits inside the target."""
        n = np.asarray(self.normal, float)
        c = np.asarray(self.center_mm, float)
        denom = dirs @ n
        ok = np.abs(denom) > 1e-9
        t = np.where(ok, ((c - origin) @ n) / np.where(ok, denom, 1.0), -1.0)
        p = origin + t[..., None] * dirs
        inside = ok & (t > 0) & (np.linalg.norm(p - c, axis=-1) < self.radius_mm)
        return p, inside
