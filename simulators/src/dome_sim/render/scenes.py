"""Analytic scenes the dome can look at: a skin-like sphere and a Fluorilon target.

Each scene intersects camera rays exactly and returns, per pixel, the surface
point, normal and BRDF; it also exports the mesh that a scanner would have
delivered, which is all that processing gets of its shape.

A scene declares the effects it needs (DESIGN: "model only what a scene
requires"); these convex scenes need no shadow rays, so none are traced.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dome_sim.brdf_truth import skin_brdf


@dataclass
class SphereSubject:
    """A homogeneous skin-like sphere: the foundation's test subject."""

    radius_mm: float = 80.0
    albedo: tuple[float, float, float] = (0.62, 0.45, 0.36)
    rho_s: float = 0.6
    m: float = 0.35
    eta: float = 1.38
    effects = ("specular", "beam_spread", "noise", "saturation")

    def intersect(self, origin: np.ndarray, dirs: np.ndarray):
        """Ray-sphere hits; ``dirs`` (..., 3) unit.  Returns (hit, point, normal)."""
        b = dirs @ origin
        c = origin @ origin - self.radius_mm**2
        disc = b * b - c
        hit = disc > 0
        t = -b - np.sqrt(np.where(hit, disc, 0.0))
        hit &= t > 0
        p = origin + t[..., None] * dirs
        n = p / self.radius_mm
        return hit, p, n

    def brdf(self, p, n, wi, wo):
        return skin_brdf(n, wi, wo, np.asarray(self.albedo), self.rho_s, self.m, self.eta)

    def truth(self) -> dict:
        return {"kind": "sphere", "radius_mm": self.radius_mm, "albedo": list(self.albedo),
                "rho_s": self.rho_s, "m": self.m, "eta": self.eta}

    def scanner_mesh(self, subdivisions: int = 4) -> tuple[np.ndarray, np.ndarray]:
        """An icosphere of the subject, as the structured-light scanner would deliver."""
        v, f = icosphere(subdivisions)
        return v * self.radius_mm, f


@dataclass
class FluorilonTarget:
    """A flat Lambertian reflectance standard at the head position, facing +z."""

    reflectance: float = 0.99
    radius_mm: float = 150.0
    effects = ("beam_spread", "noise", "saturation")

    def intersect(self, origin: np.ndarray, dirs: np.ndarray):
        dz = dirs[..., 2]
        t = np.where(np.abs(dz) > 1e-9, -origin[2] / np.where(np.abs(dz) > 1e-9, dz, 1.0), -1.0)
        p = origin + t[..., None] * dirs
        hit = (t > 0) & (np.hypot(p[..., 0], p[..., 1]) < self.radius_mm)
        n = np.broadcast_to(np.array([0.0, 0.0, 1.0]), p.shape)
        return hit, p, n

    def brdf(self, p, n, wi, wo):
        up = (np.sum(n * wi, axis=-1) > 0) & (np.sum(n * wo, axis=-1) > 0)
        return np.where(up[..., None], self.reflectance / np.pi, 0.0) * np.ones(3)

    def truth(self) -> dict:
        return {"kind": "fluorilon", "reflectance": self.reflectance, "radius_mm": self.radius_mm}


def icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit icosphere: vertices (V, 3) and triangles (F, 3), counter-clockwise from outside."""
    t = (1.0 + 5 ** 0.5) / 2.0
    verts = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
             (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
             (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
             (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    v = [np.array(p, float) / np.linalg.norm(p) for p in verts]
    f = faces
    for _ in range(subdivisions):
        cache: dict = {}

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                p = v[a] + v[b]
                v.append(p / np.linalg.norm(p))
                cache[key] = len(v) - 1
            return cache[key]

        nf = []
        for a, b, c in f:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            nf += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        f = nf
    return np.asarray(v), np.asarray(f, dtype=np.int64)
