"""Head motion through processing, on a session rendered here: measured, compensated, refused.

A textured Lambertian ellipsoid moves rigidly while four cameras capture it
under six LEDs (two exposures, two-pass order, a motion probe every third
step), rendered by ray casting in this file (not by the module under test).
Positive controls:

* the measured poses put the ellipsoid's front within a small fraction of its motion;
* at a moderate amplitude (about 1 mm, a pixel), compensation makes the
  lumitexels' Eq. 8 samples measurably closer to the true rho / pi than
  ignoring the motion does;
* above the refusal threshold the stage refuses with a sentence saying how
  much the head moved and what to do, after writing ``motion.json``; a
  motion ignored on request is said, never silent.
"""

import json
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from skin_model.errors import SessionDataError
from skin_model.geometry.camera import PinholeCamera
from skin_model.geometry.mesh import Mesh
from skin_model.geometry.subdivide import subdivide_to
from skin_model.io.calibration import LightCalibration
from skin_model.pipeline.head_motion import REFUSE_MM, measure_head_motion
from skin_model.pipeline.lumitexel_stage import motion_stage
from skin_model.pipeline.lumitexels import write_lumitexels

SIZE, FOCAL, PERIOD_S = 160, 400.0, 0.1
AXES = np.array([75.0, 95.0, 60.0])        # a head-sized ellipsoid: its shape moves when it turns
EXPOSURES_S = (0.004, 0.024)
LEDS = [0, 1, 2, 3, 4, 5]
BLACK, SAT = 64, 4095


def unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def albedo(p):
    """The sphere's texture at body points p (N, 3): about 12 mm features, 0.3-0.7."""
    return (0.5 + 0.12 * np.sin(0.55 * p[:, 0]) * np.sin(0.5 * p[:, 1])
            + 0.08 * np.sin(0.8 * p[:, 2] + 0.35 * p[:, 0]))


def look_at(name, centre):
    fwd = unit(-np.asarray(centre, float))
    right = unit(np.cross(fwd, [0.0, 1.0, 0.0]))
    R = np.stack([right, np.cross(fwd, right), fwd])
    K = np.array([[FOCAL, 0, SIZE / 2], [0, FOCAL, SIZE / 2], [0, 0, 1]])
    return PinholeCamera(name, K, R, -R @ np.asarray(centre, float), SIZE, SIZE)


def pose(t_s, amp):
    """The true motion: rotation vector (rad) and translation (mm) at t_s, identity at 0."""
    w = 2 * np.pi * t_s
    rv = amp * np.radians([0.1, 0.07, -0.05]) * np.array([np.sin(w / 3.1), np.sin(w / 5.3), np.sin(w / 2.3)])
    tr = amp * np.array([0.35, -0.25, 0.2]) * np.array([np.sin(w / 2.7), np.sin(w / 4.1), np.sin(w / 3.7)])
    return rv, tr


def render(cam, lights, led, t_s, amp, exposure_s, gain=1.0):
    """Raw counts (H, W, 3) uint16 of the moved ellipsoid: Lambert, E = I cos / d^2, no noise."""
    rv, tr = pose(t_s, amp)
    R = Rotation.from_rotvec(rv).as_matrix()
    d = cam.pixel_rays().reshape(-1, 3)
    o_b, d_b = R.T @ (cam.center_mm - tr) / AXES, (d @ R) / AXES           # body frame, unit sphere
    a, b, c = np.sum(d_b * d_b, axis=1), d_b @ o_b, o_b @ o_b - 1.0
    disc = b * b - a * c
    hit = disc > 0
    s = (-b - np.sqrt(np.where(hit, disc, 0))) / a
    body = (o_b + s[:, None] * d_b) * AXES
    p = body @ R.T + tr
    n = unit(body / AXES ** 2) @ R.T
    to = lights.positions_mm[led] - p
    d2 = np.sum(to * to, axis=1)
    cos_i = np.clip(np.sum(unit(to) * n, axis=1), 0, None)
    L = albedo(body)[:, None] / np.pi * (cos_i / d2)[:, None] * lights.intensity[led][None, :] * gain
    counts = np.where(hit[:, None], L * exposure_s, 0.0) + BLACK
    return np.clip(np.rint(counts), 0, SAT).astype(np.uint16).reshape(SIZE, SIZE, 3)


class RenderedSession:
    """The reading interface of ``skin_model.io.Session`` over frames rendered here."""

    def __init__(self, cams, lights, amp):
        main = [(led, e) for e in range(2) for led in LEDS]
        steps = []
        for k, (led, e) in enumerate(main):
            if k % 3 == 0:
                steps.append({"led": LEDS[0], "exposure_index": 1, "probe": True})
            steps.append({"led": led, "exposure_index": e})
        steps.append({"led": LEDS[0], "exposure_index": 1, "probe": True})
        for i, s in enumerate(steps):
            s["index"], s["exposure_us"] = i, int(EXPOSURES_S[s["exposure_index"]] * 1e6)
        self.steps, self.cameras = steps, list(cams)
        self.manifest = {"plan": {"frame_period_us": int(PERIOD_S * 1e6)}, "controller": {"tick_hz": 1_000_000}}
        self.ledger = [{"status": "ok", "camera": c, "step": s["index"], "pass": 0,
                        "mcu_start_tick": 5_000 + int(s["index"] * PERIOD_S * 1e6)} for c in cams for s in steps]
        self._frames = {c: np.stack([render(cams[c], lights, s["led"], s["index"] * PERIOD_S, amp,
                                            EXPOSURES_S[s["exposure_index"]]) for s in steps]) for c in cams}

    @property
    def leds(self):
        return LEDS

    def frames(self, camera):
        return self._frames[camera]

    def bracket(self, camera, led):
        sel = sorted((s for s in self.steps if s["led"] == led and not s.get("probe")),
                     key=lambda s: s["exposure_us"])
        return (np.stack([self._frames[camera][s["index"]] for s in sel]),
                np.array([s["exposure_us"] * 1e-6 for s in sel]), [s["index"] for s in sel])

    def exposure_stack(self, camera, led):
        return self.bracket(camera, led)[:2]


_SESSIONS = {}


def rendered(calib, amp):
    """The session of motion amplitude ``amp``, rendered once per test run."""
    if amp not in _SESSIONS:
        _SESSIONS[amp] = RenderedSession(calib.cameras, calib.lights, amp)
    return _SESSIONS[amp]


@pytest.fixture(scope="module")
def rig():
    cams = {f"c{i}": look_at(f"c{i}", 600.0 * unit(np.array([np.sin(a), 0.25 * np.cos(2 * a), np.cos(a)])))
            for i, a in enumerate(np.radians([-45, -15, 15, 45]))}
    rng = np.random.default_rng(5)
    pos = {l: unit(rng.normal(size=3) * [1, 1, 0.3] + [0, 0, 1.2]) * 600 for l in LEDS}
    pos[LEDS[0]] = np.array([0.0, 50.0, 600.0])            # the probe LED: frontal, lights every view
    lights = LightCalibration(pos, {l: np.full(3, 1.2e11) for l in LEDS}, {c: 1.0 for c in cams}, {})
    v = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    f = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    m = subdivide_to(Mesh(v, f), 6000)
    mesh = Mesh(AXES * unit(m.vertices), m.faces)
    calib = SimpleNamespace(cameras=cams, levels={c: (BLACK, SAT) for c in cams}, lights=lights)
    return calib, mesh


def true_displacement(session, mesh, step, amp):
    rv, tr = pose(step * PERIOD_S, amp)
    return Rotation.from_rotvec(rv).apply(mesh.vertices) + tr


def test_the_measured_poses_follow_the_true_motion(rig):
    calib, mesh = rig
    amp = 1.0
    session = rendered(calib, amp)
    motion = measure_head_motion(session, calib.cameras, calib.levels, mesh)
    front = mesh.vertices[:, 2] > 0.3 * AXES[2]                # what the cameras see
    worst_true, worst_err = 0.0, 0.0
    for step in motion.steps:
        want = true_displacement(session, mesh, step, amp)[front]
        got, _ = motion.apply(int(step), mesh.vertices, mesh.vertex_normals())
        worst_true = max(worst_true, float(np.max(np.linalg.norm(want - mesh.vertices[front], axis=1))))
        worst_err = max(worst_err, float(np.max(np.linalg.norm(got[front] - want, axis=1))))
    # the front moves by about 1 mm (a pixel is 1.3 mm here); the poses are good to a fraction of that
    assert 0.5 < worst_true < 2.0
    assert worst_err < 0.25 * worst_true, (worst_err, worst_true)


def _albedo_error(store, mesh):
    """Median relative error of the stored Eq. 8 samples against the true rho / pi."""
    r = store.read(0, len(mesh.vertices))
    vid = np.repeat(np.arange(len(mesh.vertices)), np.diff(r.offsets))
    want = albedo(mesh.vertices[vid]) / np.pi
    return float(np.median(np.abs(r.fr.mean(axis=1) - want) / want))


def test_compensation_measurably_reduces_the_error_of_a_moderate_motion(rig, tmp_path):
    calib, mesh = rig
    session = rendered(calib, 1.0)
    motion = measure_head_motion(session, calib.cameras, calib.levels, mesh)
    still = rendered(calib, 0.0)
    args = (calib.cameras, calib.levels, calib.lights, mesh)
    e_still = _albedo_error(write_lumitexels(still, *args, tmp_path / "still.zarr"), mesh)
    e_ignored = _albedo_error(write_lumitexels(session, *args, tmp_path / "ignored.zarr"), mesh)
    e_comp = _albedo_error(write_lumitexels(session, *args, tmp_path / "comp.zarr", motion=motion), mesh)
    # measured on this scene (0.60 mm peak): still 1.46 %, ignored 2.93 %, compensated 1.51 % (the
    # texture's gradient times the motion is what ignoring adds); compensation must take back at
    # least half of that to count as measurably better (it takes back 97 %)
    assert e_ignored > 2 * e_still
    assert e_comp - e_still < 0.5 * (e_ignored - e_still), (e_still, e_comp, e_ignored)


def test_motion_above_the_threshold_is_refused_with_how_much_and_what_to_do(rig, tmp_path):
    calib, mesh = rig
    amp = 2.5 * REFUSE_MM                         # about 3.5 mm peak, 3 px
    session = rendered(calib, amp)
    with pytest.raises(SessionDataError, match=r"moved by up to [0-9.]+ mm.*capture the subject again"):
        motion_stage(session, calib, mesh, tmp_path, "compensate")
    doc = json.loads((tmp_path / "motion.json").read_text())
    assert doc["status"] == "refused" and doc["peak_mm"] > REFUSE_MM, doc["peak_mm"]
    with pytest.raises(SessionDataError):          # ignoring it does not make it fit
        motion_stage(session, calib, mesh, tmp_path, "ignore")


def test_a_moderate_motion_ignored_on_request_is_said(rig, tmp_path):
    calib, mesh = rig
    session = rendered(calib, 1.0)
    head, note = motion_stage(session, calib, mesh, tmp_path, "ignore")
    assert head is None and "moved by up to" in note and "ignored" in note
    assert json.loads((tmp_path / "motion.json").read_text())["status"] == "ignored"
    head, note = motion_stage(session, calib, mesh, tmp_path, "compensate")
    assert head is not None and note is None
