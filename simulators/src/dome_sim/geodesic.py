"""The paper's dome: 150 LEDs on a geodesic sphere and 16 cameras around the face.

Coordinates are millimetres with the head centre at the origin, the face
looking along +z and y up (as in :mod:`dome_sim.rig`).  The LEDs sit on the
vertices of a frequency-``nu`` class-I geodesic sphere (an icosahedron whose
faces are split into ``nu**2`` triangles, projected onto the sphere) of radius
about 1 m.  Only vertices in front of the face and above the floor are kept;
the dome's camera openings take the vertices nearest to each camera, and the
most grazing of the rest are pruned until exactly ``n_leds`` remain.

Mounting is never perfect: each LED is displaced by a seeded millimetre-scale
error and each camera aims a few millimetres off the head centre.  Those
errors are the truth that geometric calibration has to find.

References
----------
Weyrich et al. 2006, Section 5 (150 LEDs, 16 cameras on a geodesic dome, two
passes in about 25 s).  Kenner, Geodesic Math and How to Use It (1976), for
the class-I subdivision.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from dome_sim.lens import LENS_25MM, camera_lenses
from dome_sim.rig import CameraSpec, LedSpec, Rig

FULL_WIDTH_PX = 1300
FULL_HEIGHT_PX = 1030
# (elevation deg, azimuth deg) of the 16 cameras: four rows wrapped around the face
CAMERA_LAYOUT_DEG: tuple[tuple[float, float], ...] = (
    (-20.0, -55.0), (-20.0, -18.0), (-20.0, 18.0), (-20.0, 55.0),
    (4.0, -80.0), (4.0, -48.0), (4.0, -16.0), (4.0, 16.0), (4.0, 48.0), (4.0, 80.0),
    (30.0, -55.0), (30.0, -18.0), (30.0, 18.0), (30.0, 55.0),
    (55.0, -30.0), (55.0, 30.0),
)


def geodesic_vertices(nu: int) -> np.ndarray:
    """Unit vertices (V, 3) of a class-I geodesic sphere of frequency ``nu``; V = 10 nu^2 + 2."""
    t = (1.0 + 5.0 ** 0.5) / 2.0
    ico = np.array([(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
                    (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)], float)
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
             (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
             (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    pts = []
    for a, b, c in faces:
        for i in range(nu + 1):
            for j in range(nu + 1 - i):
                pts.append(ico[a] + i / nu * (ico[b] - ico[a]) + j / nu * (ico[c] - ico[a]))
    pts = np.asarray(pts)
    pts /= np.linalg.norm(pts, axis=1, keepdims=True)
    _, keep = np.unique(np.round(pts, 6), axis=0, return_index=True)
    return pts[np.sort(keep)]


def direction_from_angles(elevation_deg: float, azimuth_deg: float) -> np.ndarray:
    """Unit vector (3,) at ``elevation`` above the xz-plane, ``azimuth`` from +z towards +x."""
    el, az = math.radians(elevation_deg), math.radians(azimuth_deg)
    return np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])


def select_led_directions(n_leds: int = 150, nu: int = 7,
                          camera_dirs: np.ndarray | None = None,
                          min_z: float = -0.05, min_y: float = -0.6,
                          opening_deg: float = 4.5) -> np.ndarray:
    """Exactly ``n_leds`` unit directions (n_leds, 3) from a geodesic sphere's front part.

    Vertices behind the face (z < ``min_z``), below the floor (y < ``min_y``)
    or within ``opening_deg`` of a camera direction are removed; then the
    vertices with the largest polar angle from +z are pruned until
    ``n_leds`` remain.
    """
    v = geodesic_vertices(nu)
    keep = (v[:, 2] >= min_z) & (v[:, 1] >= min_y)
    if camera_dirs is not None and len(camera_dirs):
        cos_open = math.cos(math.radians(opening_deg))
        keep &= np.max(v @ np.asarray(camera_dirs).T, axis=1) < cos_open
    v = v[keep]
    if len(v) < n_leds:
        raise ValueError(f"a frequency-{nu} geodesic sphere leaves only {len(v)} usable vertices "
                         f"for {n_leds} LEDs: raise nu or relax min_z/min_y")
    order = np.lexsort((np.arctan2(v[:, 0], v[:, 1]), -v[:, 2]))   # most frontal first, stable
    chosen = v[order[:n_leds]]
    # number the LEDs row by row (top to bottom, left to right) as a wiring harness would
    rows = np.round(np.degrees(np.arcsin(np.clip(chosen[:, 1], -1, 1))) / 6.0)
    return chosen[np.lexsort((np.arctan2(chosen[:, 0], chosen[:, 2]), -rows))]


def paper_rig(seed: int = 0, size_px: int = FULL_WIDTH_PX, n_leds: int = 150,
              led_radius_mm: float = 1000.0, camera_radius_mm: float = 1050.0,
              field_of_view_mm: float = 330.0,
              camera_layout_deg: tuple[tuple[float, float], ...] = CAMERA_LAYOUT_DEG,
              led_mount_sigma_mm: float = 2.0, camera_aim_sigma_mm: float = 8.0,
              frame_rate_hz: float = 12.0, lens: bool = False) -> Rig:
    """The paper's dome: ``n_leds`` LEDs on a geodesic dome and 16 cameras at 12 fps.

    Parameters
    ----------
    seed : int
        Seeds every mounting error, LED radiance and camera gain.
    size_px : int
        Image width in pixels; the height keeps the 1300 x 1030 aspect and
        the focal length scales with the width, so a demo size sees the same
        field of view at lower resolution.
    field_of_view_mm : float
        Width of the field seen at the head centre.
    camera_layout_deg : tuple of (elevation_deg, azimuth_deg)
        One entry per camera; trigger line ``i`` drives camera ``i``.
    lens : bool
        Each camera behind its own unit of :data:`dome_sim.lens.LENS_25MM` (its
        own random stream: the rest of the rig is the same); False: ideal pinholes.

    Returns
    -------
    Rig
        LEDs numbered 0..n_leds-1, cameras ``cam00``.. on trigger lines 0..15.
        ``rig.meta`` records the layout and the scale.
    """
    rng = np.random.default_rng(seed)
    width = int(size_px)
    height = max(2, int(round(width * FULL_HEIGHT_PX / FULL_WIDTH_PX)))
    cam_dirs = np.array([direction_from_angles(el, az) for el, az in camera_layout_deg])
    dirs = select_led_directions(n_leds, camera_dirs=cam_dirs)
    leds = []
    for ch, d in enumerate(dirs):
        pos = d * led_radius_mm + rng.normal(0.0, led_mount_sigma_mm, 3)
        tint = np.array([1.0, 0.96, 0.90]) * rng.uniform(0.9, 1.1, 3) ** 0.3
        power = 1.0e6 * rng.uniform(0.85, 1.15)                  # each LED its own radiance
        leds.append(LedSpec(ch, tuple(float(x) for x in pos), tuple(float(x) for x in power * tint)))
    focal_px = width * camera_radius_mm / field_of_view_mm
    cams = []
    for i, d in enumerate(cam_dirs):
        pos = d * camera_radius_mm
        aim = rng.normal(0.0, camera_aim_sigma_mm, 3)
        cams.append(CameraSpec(name=f"cam{i:02d}", trigger_line=i,
                               position_mm=tuple(float(x) for x in pos),
                               look_at_mm=tuple(float(x) for x in aim),
                               focal_px=float(focal_px * rng.uniform(0.995, 1.005)),
                               width=width, height=height,
                               gain=float(1.3e6 * rng.uniform(0.9, 1.1)),
                               device_tick_offset=int(rng.integers(1000, 9000))))
    if lens:
        cams = [replace(c, dist=d) for c, d in zip(cams, camera_lenses(seed, len(cams)))]
    meta = {"kind": "paper", "size_px": width, "lens": LENS_25MM.name if lens else "pinhole", "scale": width / FULL_WIDTH_PX,
            "led_radius_mm": led_radius_mm, "camera_radius_mm": camera_radius_mm,
            "camera_layout_deg": [list(x) for x in camera_layout_deg]}
    return Rig(leds=leds, cameras=cams, frame_rate_hz=frame_rate_hz, seed=seed, meta=meta)


def session_duration_s(rig: Rig, n_exposures: int = 2) -> float:
    """Time for ``n_exposures`` passes through every LED at the rig's frame rate (paper: ~25 s)."""
    return n_exposures * len(rig.leds) / rig.frame_rate_hz
