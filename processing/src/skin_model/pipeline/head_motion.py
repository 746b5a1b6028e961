"""The head's rigid motion during a capture, measured from the motion probes.

A seated subject sways and breathes against the head rest by a few tenths
of a millimetre over the 25-45 s sequence (docs/simulators.md, "Head
motion").  A plan with motion probes (``dome_host.session.plan``) lights
one LED again and again through the sequence; frames under the same LED
differ only by the motion (and noise), so registering each probe frame
against the first gives the motion:

1. each camera's probe frames are cut into tiles over the face (the scan
   projected into the camera says where it is), and each tile's image shift
   against the first probe is found by phase correlation (OpenCV
   ``phaseCorrelate``, Hanning window) [Kuglin and Hines 1975], then refined
   by Gauss-Newton steps on the windowed tile (Lucas and Kanade 1981), which
   removes the phase-correlation peak's sub-pixel bias (0.1-0.2 px on
   32 px tiles of a smooth texture, against 0.01-0.04 px after refining);
2. each tile's shift is the image of the small rigid motion of the surface
   under it (the mean of the scan's vertices in the tile, ``X``):
   ``d = J(X) (omega x (X - c) + tau)``, ``J`` the projection's Jacobian,
   ``c`` the scan's centroid; all tiles of all cameras give one weighted
   linear least-squares problem in ``(omega, tau)`` per probe, with one
   pass that drops tiles whose residual exceeds three times the median;
3. the pose of any frame is the probes' poses interpolated linearly at the
   frame's time (the controller's trigger ticks in the ledger).

The poses are relative to the first probe, the scan's pose: the scan is
taken with the subject seated for the capture, and the simulated scan is of
the head at t = 0.  :mod:`skin_model.pipeline.lumitexels` projects the scan
into every frame with its pose before the lumitexels are assembled.

References
----------
.. [Kuglin and Hines 1975] C. D. Kuglin, D. C. Hines, "The phase correlation
   image alignment method", Proc. IEEE Int. Conf. on Cybernetics and Society, 1975.
.. [Lucas and Kanade 1981] B. D. Lucas, T. Kanade, "An iterative image registration
   technique with an application to stereo vision", IJCAI 1981.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from skin_model.geometry.camera import PinholeCamera
from skin_model.geometry.mesh import Mesh
from skin_model.geometry.visibility import visible_from
from skin_model.io.session import Session

# Tiles are a quarter of the face's extent in the image: big enough for a clear correlation
# peak at the demo's 1 mm/px, small enough that 16 cameras give several hundred of them.
TILES_ACROSS = 4
MIN_RESPONSE = 0.15          # a phase-correlation peak below this is noise, not a match
MIN_VERTICES = 8             # a tile needs this many visible scan vertices for its 3-D point
# Refused above this peak displacement over the face (mm): docs/processing.md, "Head motion",
# gives the reasons (the trade table, the probes' 1 s spacing, visibility kept at the scan's pose).
REFUSE_MM = 2.0


def rotation_matrix(rv: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a rotation vector (3,) in radians (Rodrigues, via OpenCV)."""
    return cv2.Rodrigues(np.asarray(rv, np.float64).reshape(3, 1))[0]


@dataclass
class HeadMotion:
    """Poses of the head at the probe times: ``world = R (p - centre) + centre + t``.

    Attributes
    ----------
    times_s : ndarray of shape (P,), the probes' times from the sequence's start
    steps : ndarray of shape (P,), the probes' plan steps
    rotvec_rad, t_mm : ndarray of shape (P, 3)
    centre_mm : ndarray of shape (3,)
    displacement_mm : ndarray of shape (P,), the largest displacement of a scan vertex at each probe
    residual_px : ndarray of shape (P,), RMS residual of the tiles' shifts after the fit
    n_tiles : ndarray of shape (P,), tiles used
    step_times_s : dict of step index to its time (s)
    """

    times_s: np.ndarray
    steps: np.ndarray
    rotvec_rad: np.ndarray
    t_mm: np.ndarray
    centre_mm: np.ndarray
    displacement_mm: np.ndarray
    residual_px: np.ndarray
    n_tiles: np.ndarray
    step_times_s: dict = field(default_factory=dict)

    @property
    def peak_mm(self) -> float:
        return float(np.max(self.displacement_mm)) if len(self.displacement_mm) else 0.0

    def pose_at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(R (3, 3), t_mm (3,)) at ``t_s``, interpolated linearly between probes (held outside them)."""
        rv = np.array([np.interp(t_s, self.times_s, self.rotvec_rad[:, k]) for k in range(3)])
        t = np.array([np.interp(t_s, self.times_s, self.t_mm[:, k]) for k in range(3)])
        return rotation_matrix(rv), t

    def apply(self, step: int, points_mm: np.ndarray, normals: np.ndarray):
        """Scan points and normals (N, 3) moved to where the head was at plan step ``step``."""
        R, t = self.pose_at(self.step_times_s[step])
        return (points_mm - self.centre_mm) @ R.T + self.centre_mm + t, normals @ R.T

    def to_json(self, status: str, text: str) -> dict:
        """The ``motion.json`` document (declared in :mod:`dome_formats.motion`)."""
        return {"status": status, "text": text, "peak_mm": round(self.peak_mm, 4),
                "refuse_above_mm": REFUSE_MM, "centre_mm": self.centre_mm.tolist(),
                "model": "world = R(rotvec) (p - centre_mm) + centre_mm + t_mm; the scan is at probe 0",
                "probes": [{"step": int(s), "time_s": float(t), "rotvec_rad": r.tolist(), "t_mm": tt.tolist(),
                            "displacement_mm": float(d), "residual_px": float(e), "tiles": int(n)}
                           for s, t, r, tt, d, e, n in zip(self.steps, self.times_s, self.rotvec_rad, self.t_mm,
                                                           self.displacement_mm, self.residual_px, self.n_tiles)]}


def step_times(session: Session) -> dict[int, float]:
    """Each step's time (s) from the sequence's first trigger: the median over cameras of its
    trigger's rising edge in the ledger, else its index times the plan's frame period."""
    tick_hz = session.manifest.get("controller", {}).get("tick_hz", 1_000_000)
    ticks: dict[int, list] = {}
    for e in session.ledger:
        if e.get("status") == "ok" and "mcu_start_tick" in e and e.get("pass", 0) == 0:
            ticks.setdefault(int(e["step"]), []).append(e["mcu_start_tick"])
    period_s = session.manifest["plan"]["frame_period_us"] * 1e-6
    times = {int(s["index"]): int(s["index"]) * period_s for s in session.steps}
    if ticks:
        t0 = min(float(np.median(v)) for v in ticks.values())
        first = min(ticks)
        times = {i: (float(np.median(ticks[i])) - t0) / tick_hz if i in ticks else (i - first) * period_s
                 for i in times}
    return times


def _grey(frame: np.ndarray, black: float) -> tuple[np.ndarray, int]:
    """A float32 image to register and its pixel scale: a raw Bayer mosaic is binned 2 x 2 (so the
    colour pattern, the same in every frame, does not pull the correlation to zero)."""
    f = np.asarray(frame, np.float32) - black
    if f.ndim == 3 and f.shape[2] > 1:
        return f.sum(axis=2), 1
    f = f.reshape(f.shape[0], f.shape[1])
    h, w = (f.shape[0] // 2) * 2, (f.shape[1] // 2) * 2
    return f[:h, :w].reshape(h // 2, 2, w // 2, 2).sum(axis=(1, 3)), 2


def _tiles(uv: np.ndarray, shape: tuple[int, int]) -> list[tuple[int, int, int, np.ndarray]]:
    """Square tiles (row0, col0, size, vertex indices inside) over the projected face ``uv`` (N, 2)."""
    lo, hi = np.percentile(uv, 2, axis=0), np.percentile(uv, 98, axis=0)
    size = int(max(16, 2 * round(min(hi - lo) / TILES_ACROSS / 2)))
    out = []
    for r0 in range(int(max(lo[1], 0)), int(min(hi[1], shape[0] - size)) + 1, size // 2):
        for c0 in range(int(max(lo[0], 0)), int(min(hi[0], shape[1] - size)) + 1, size // 2):
            inside = np.nonzero((uv[:, 0] >= c0) & (uv[:, 0] < c0 + size) &
                                (uv[:, 1] >= r0) & (uv[:, 1] < r0 + size))[0]
            if len(inside) >= MIN_VERTICES:
                out.append((r0, c0, size, inside))
    return out


def _jacobian(cam: PinholeCamera, X: np.ndarray) -> np.ndarray:
    """d(u, v)/dX (N, 2, 3) of the camera's projection at ``X`` (N, 3), by central differences."""
    eps = 0.05
    J = np.empty((len(X), 2, 3))
    for k in range(3):
        dx = np.zeros(3)
        dx[k] = eps
        J[:, :, k] = (cam.project(X + dx)[0] - cam.project(X - dx)[0]) / (2 * eps)
    return J


@dataclass
class _CameraTiles:
    """One camera's tiles: reference crops, their 3-D points and the model's rows (2 per tile, 6 unknowns)."""

    crops: list
    boxes: list
    rows: np.ndarray          # (T, 2, 6)
    scale: int
    black: float


def _camera_tiles(session: Session, name: str, cam: PinholeCamera, black: float, mesh: Mesh,
                  normals: np.ndarray, centre: np.ndarray, ref_step: int) -> _CameraTiles | None:
    seen = np.nonzero(visible_from(mesh, normals, cam.center_mm, min_cos=0.3))[0]
    if len(seen) < MIN_VERTICES:
        return None
    ref, scale = _grey(session.frames(name)[ref_step], black)
    pts = mesh.vertices[seen]
    uv = (cam.project(pts)[0] - (scale - 1) / 2) / scale
    crops, boxes, X = [], [], []
    for r0, c0, size, inside in _tiles(uv, ref.shape):
        crop = ref[r0:r0 + size, c0:c0 + size]
        if np.median(crop) <= 0.0:
            continue
        crops.append(np.ascontiguousarray(crop))
        boxes.append((r0, c0, size))
        X.append(pts[inside].mean(axis=0))
    if not crops:
        return None
    return _CameraTiles(crops, boxes, motion_rows(cam, np.array(X), centre) / scale, scale, black)


def motion_rows(cam: PinholeCamera, X: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """The linear model (N, 2, 6) of the image shift (px) of points ``X`` (N, 3) under a small rigid
    motion ``(omega, tau)`` about ``centre``: ``d = J(X) (omega x (X - centre) + tau)``."""
    r = X - centre
    skew = np.zeros((len(X), 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -r[:, 2], r[:, 1], -r[:, 0]
    skew -= skew.transpose(0, 2, 1)                                   # skew @ w = r x w
    motion = np.concatenate([-skew, np.broadcast_to(np.eye(3), skew.shape)], axis=2)   # (N, 3, 6)
    return np.einsum("tij,tjk->tik", _jacobian(cam, X), motion)


def register_tile(ref: np.ndarray, image: np.ndarray, r0: int, c0: int, refine: int = 3):
    """Shift (dx, dy) (registration px) of ``image``'s content against ``ref`` (the tile at row
    ``r0``, column ``c0`` of the reference image), and the phase-correlation peak's response.

    ``image(x) = ref(x - d)``: phase correlation gives ``d`` to a fraction of a pixel; each of
    ``refine`` Gauss-Newton steps resamples the tile at ``x + d`` (bilinear) and solves
    ``grad(ref) . e = image(x + d) - ref`` in the window's weights (Lucas and Kanade 1981).
    """
    size = ref.shape[0]
    win = cv2.createHanningWindow((size, size), cv2.CV_32F)
    centre = np.array([c0 + (size - 1) / 2, r0 + (size - 1) / 2])
    (dx, dy), response = cv2.phaseCorrelate(ref, cv2.getRectSubPix(image, (size, size), tuple(centre)), win)
    d = np.array([dx, dy])
    gy, gx = np.gradient(ref)
    G = np.stack([gx.ravel(), gy.ravel()], 1) * win.ravel()[:, None]
    for _ in range(refine):
        moved = cv2.getRectSubPix(image, (size, size), tuple(map(float, centre + d)))
        d = d - np.linalg.lstsq(G, ((moved - ref) * win).ravel(), rcond=None)[0]
    return d, float(response)


def _shifts(session: Session, name: str, tiles: _CameraTiles, step: int):
    """The tiles' shifts (T, 2) in registration pixels against the reference, and peak responses (T,)."""
    img, _ = _grey(session.frames(name)[step], tiles.black)
    d, w = [], []
    for crop, (r0, c0, _) in zip(tiles.crops, tiles.boxes):
        di, resp = register_tile(crop, img, r0, c0)
        d.append(di)
        w.append(resp)
    return np.array(d), np.array(w)


def solve_motion(rows: np.ndarray, d: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, float, int]:
    """(omega, tau) (6,), RMS residual (registration px) and tiles used, from rows (T, 2, 6) and shifts (T, 2)."""
    use = w >= MIN_RESPONSE
    theta = np.zeros(6)
    for _ in range(2):
        if use.sum() < 4:
            return np.zeros(6), float("nan"), int(use.sum())
        sw = np.sqrt(w[use])[:, None, None]
        A = (rows[use] * sw).reshape(-1, 6)
        b = (d[use] * sw[:, :, 0]).reshape(-1)
        theta = np.linalg.lstsq(A, b, rcond=None)[0]
        res = np.linalg.norm(np.einsum("tij,j->ti", rows, theta) - d, axis=1)
        use = use & (res <= 3.0 * max(np.median(res[use]), 0.02))
    return theta, float(np.sqrt(np.mean(res[use] ** 2))), int(use.sum())


def measure_head_motion(session: Session, cameras: dict[str, PinholeCamera], levels: dict,
                        mesh: Mesh, normals: np.ndarray | None = None) -> HeadMotion | None:
    """The head's motion from the session's probe steps; None when the plan has no probes."""
    probes = sorted(int(s["index"]) for s in session.steps if s.get("probe"))
    if len(probes) < 2:
        return None
    normals = mesh.vertex_normals() if normals is None else normals
    centre = mesh.vertices.mean(axis=0)
    per_cam = {}
    for name in session.cameras:
        if name in cameras:
            t = _camera_tiles(session, name, cameras[name], float(levels[name][0]), mesh, normals, centre,
                              probes[0])
            if t is not None:
                per_cam[name] = t
    thetas, resid, used = [np.zeros(6)], [0.0], [sum(len(t.crops) for t in per_cam.values())]
    for step in probes[1:]:
        rows, d, w = [], [], []
        for name, tiles in per_cam.items():
            di, wi = _shifts(session, name, tiles, step)
            rows.append(tiles.rows)
            d.append(di)
            w.append(wi)
        theta, e, n = solve_motion(np.concatenate(rows), np.concatenate(d), np.concatenate(w))
        thetas.append(theta)
        resid.append(e)
        used.append(n)
    thetas = np.array(thetas)
    times = step_times(session)
    motion = HeadMotion(np.array([times[s] for s in probes]), np.array(probes), thetas[:, :3], thetas[:, 3:],
                        centre, np.zeros(len(probes)), np.array(resid), np.array(used), times)
    for k, s in enumerate(probes):
        moved, _ = motion.apply(s, mesh.vertices, normals)
        motion.displacement_mm[k] = float(np.max(np.linalg.norm(moved - mesh.vertices, axis=1)))
    return motion
