"""A session written from docs/data-formats.md alone, validated and processed by the ``dome`` command.

An outside producer (another renderer, another rig's software) writes a store
with NumPy, zarr and json only: a calibration set (cameras.json, lights.json
with each LED's beam polynomial, radiometry.json with colour matrices and a
usable maximum below the ADC's), and a session of a sphere (session.json,
events.jsonl, raw.zarr, scan/mesh.obj).  The pixels are its own: a ray-traced
sphere with the paper's diffuse term (Weyrich 2006, Eq. 10) and the
Torrance-Sparrow lobe of Eqs. 12-13, lit by point LEDs with the documented
beam, through a sensor with per-camera gain and colour crosstalk, shot and
read noise, and a compressive knee above the usable maximum.  Nothing of
``dome_host`` or ``dome_sim`` is imported: the commands run as subprocesses,
and the hand-written documents are held to the published JSON Schema
(``formats/schema/session.schema.json``) by the declaration's own checker.

Every question this file had to ask the code is answered in
docs/data-formats.md ("Writing a session from outside").
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import uuid
import zlib
from pathlib import Path

import numpy as np
import pytest
import zarr

from dome_formats.declare import check

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
W, H = 128, 102
BLACK, ADC_MAX, USABLE_MAX = 64, 4095, 3800
EXPOSURES_US = (2000, 8000)
ELECTRONS_PER_COUNT, READ_NOISE = 4.0, 1.5
RADIUS_MM, ETA = 80.0, 1.38
ALBEDO, RHO_S, M = np.array([0.55, 0.42, 0.33]), 0.3, 0.15
I_TRUE = np.array([1.15e12, 1.25e12, 1.35e12])        # radiant intensity on axis, per colour
BEAM = np.array([[1.0, 0.30, -0.20, -0.9, 0.10, -0.8],  # per channel: 1, a, b, a^2, a b, b^2
                 [1.0, 0.28, -0.22, -0.8, 0.12, -0.8],
                 [1.0, 0.26, -0.24, -0.7, 0.14, -0.9]])
CAM_EL_AZ = ((0.0, -35.0), (12.0, 0.0), (0.0, 35.0), (-15.0, 0.0))
GAINS = (1.0, 1.12, 0.91, 1.05)


def direction(el_deg, az_deg):
    """Unit vector at elevation (towards +y) and azimuth (towards +x) from the face direction +z."""
    el, az = np.radians(el_deg), np.radians(az_deg)
    return np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])


def cameras():
    """Per camera: name, K, R (world to camera: rows right, down, forward), t_mm, gain, crosstalk."""
    rng = np.random.default_rng(11)
    out = []
    for i, ((el, az), gain) in enumerate(zip(CAM_EL_AZ, GAINS)):
        centre = 650.0 * direction(el, az)
        fwd = -centre / np.linalg.norm(centre)
        right = np.cross(fwd, [0.0, 1.0, 0.0])
        right /= np.linalg.norm(right)
        R = np.stack([right, np.cross(fwd, right), fwd])
        K = np.array([[330.0, 0.0, (W - 1) / 2 + 1.3], [0.0, 330.0, (H - 1) / 2 - 0.8], [0.0, 0.0, 1.0]])
        crosstalk = np.eye(3) + rng.uniform(0.01, 0.05, (3, 3)) * (1 - np.eye(3))
        out.append({"name": f"cam{i:02d}", "K": K, "R": R, "t_mm": -R @ centre, "gain": gain,
                    "crosstalk": crosstalk})
    return out


def leds():
    """Per LED: channel, position (mm), aim and u of its beam frame."""
    dirs = [direction(el, az) for el in (-25.0, 5.0, 35.0) for az in (-60.0, -30.0, 0.0, 30.0, 60.0)]
    out = []
    for ch, d in enumerate(dirs + [direction(65.0, 0.0)]):
        pos = 750.0 * d
        aim = -d
        u = np.cross([0.0, 1.0, 0.0], aim)
        out.append({"channel": ch, "position_mm": pos, "aim": aim, "u": u / np.linalg.norm(u)})
    return out


# ---- the renderer: a sphere, the paper's BRDF, the documented beam

def fresnel(cos_i):
    """Unpolarised Fresnel reflectance of a dielectric of index ETA seen from air."""
    c = np.clip(cos_i, 0.0, 1.0)
    ct = np.sqrt(np.clip(1.0 - (1.0 - c * c) / ETA**2, 0.0, None))
    return 0.5 * (((c - ETA * ct) / (c + ETA * ct)) ** 2 + ((ct - ETA * c) / (ct + ETA * c)) ** 2)


def brdf(n, wi, wo):
    """f_r (N, 3): alpha/pi Ft(wi) Ft(wo) (Eq. 10) plus the Torrance-Sparrow lobe (Eqs. 12-13)."""
    ci, co = np.sum(n * wi, 1), np.sum(n * wo, 1)
    h = wi + wo
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    cd, oh = np.clip(np.sum(n * h, 1), 1e-6, 1.0), np.clip(np.sum(wo * h, 1), 1e-6, 1.0)
    beckmann = np.exp((cd * cd - 1.0) / (cd * cd * M * M)) / (M * M * cd**4)
    shadowing = np.minimum(1.0, 2.0 * cd * np.minimum(ci, co) / oh)
    lobe = RHO_S / np.pi * beckmann * shadowing / np.maximum(ci * co, 1e-12) * fresnel(oh)
    body = ALBEDO[None, :] / np.pi * ((1.0 - fresnel(ci)) * (1.0 - fresnel(co)))[:, None]
    return np.where(((ci > 0) & (co > 0))[:, None], body + lobe[:, None], 0.0)


def beam(led, emit):
    """The documented beam polynomial (N, 3) towards unit emission directions ``emit``, clipped at 0."""
    v = np.cross(led["aim"], led["u"])
    z = emit @ led["aim"]
    a, b = emit @ led["u"] / z, emit @ v / z
    terms = np.stack([np.ones_like(a), a, b, a * a, a * b, b * b], 1)
    return np.where((z > 0)[:, None], np.clip(terms @ BEAM.T, 0.0, None), 0.0)


def radiance(cam, led):
    """True radiance (H, W, 3) of the sphere seen by ``cam`` under ``led``, at pixel centres (u, v) integer."""
    uu, vv = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    K = cam["K"]
    rays = np.stack([(uu - K[0, 2]) / K[0, 0], (vv - K[1, 2]) / K[1, 1], np.ones_like(uu)], -1).reshape(-1, 3)
    rays = rays @ cam["R"]                                   # camera to world
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    origin = -cam["R"].T @ cam["t_mm"]
    half_b = rays @ origin
    disc = half_b**2 - (origin @ origin - RADIUS_MM**2)
    hit = disc > 0
    p = origin + (-half_b - np.sqrt(np.where(hit, disc, 0.0)))[:, None] * rays
    n = p / RADIUS_MM
    to = led["position_mm"] - p
    d2 = np.sum(to * to, 1)
    wi = to / np.sqrt(d2)[:, None]
    E = beam(led, -wi) * I_TRUE * (np.clip(np.sum(n * wi, 1), 0.0, None) / d2)[:, None]
    L = brdf(n, wi, -rays) * E
    return np.where(hit[:, None], L, 0.0).reshape(H, W, 3)


def raw_frame(cam, L, exposure_s, rng):
    """Raw DN (H, W, 3) uint16: gain and crosstalk, shot and read noise, black level, a knee above
    USABLE_MAX (compressed 4:1, so those codes are not linear), the 12-bit ADC."""
    counts = cam["gain"] * (L @ cam["crosstalk"].T) * exposure_s
    counts = rng.poisson(counts * ELECTRONS_PER_COUNT) / ELECTRONS_PER_COUNT
    raw = BLACK + counts + rng.normal(0.0, READ_NOISE, counts.shape)
    raw = np.where(raw > USABLE_MAX, USABLE_MAX + (raw - USABLE_MAX) / 4.0, raw)
    return np.clip(np.rint(raw), 0, ADC_MAX).astype(np.uint16)


# ---- the documents

def write_calibration(folder: Path, cams, lights) -> None:
    """cameras.json, lights.json, radiometry.json of a set measured on this rig."""
    folder.mkdir(parents=True)
    (folder / "cameras.json").write_text(json.dumps({"schema": "facedome.cameras/1", "uid": str(uuid.uuid4()),
                                                     "time": "2026-01-01T00:00:00+00:00", "cameras": [
        {"name": c["name"], "width": W, "height": H, "K": c["K"].tolist(), "R": c["R"].tolist(),
         "t_mm": c["t_mm"].tolist(), "black_level": BLACK, "saturation": ADC_MAX, "trigger_line": i}
        for i, c in enumerate(cams)]}))
    ref = cams[0]
    # the lights are measured through the reference camera's raw channels: g_ref C_ref I
    measured = ref["gain"] * (ref["crosstalk"] @ I_TRUE)
    (folder / "lights.json").write_text(json.dumps({
        "schema": "facedome.lights/1",
        "leds": [{"channel": l["channel"], "position_mm": l["position_mm"].tolist(), "intensity": measured.tolist(),
                  "beam": {"aim": l["aim"].tolist(), "u": l["u"].tolist(), "coeffs": BEAM.tolist(),
                           "terms": ["1", "a", "b", "a^2", "a b", "b^2"]}} for l in lights],
        "camera_gain": {c["name"]: c["gain"] / ref["gain"] for c in cams},
        "meta": {"target": "outside", "reflectance": 0.99, "reference_camera": ref["name"],
                 "uid": str(uuid.uuid4()), "time": "2026-01-01T00:00:00+00:00", "valid_hours": 24}}))
    # M_c maps camera c's linear RGB to one common space: M_c g_c C_c is the same for every camera
    radiometry = {c["name"]: {"black_level": [BLACK] * 3, "response_b": [1.0], "usable_max_dn": USABLE_MAX,
                              "vignetting_k": [0.0, 0.0], "vignetting_centre_rc": [(H - 1) / 2, (W - 1) / 2],
                              "shape_hw": [H, W], "bit_depth": 12,
                              "colour_matrix": (np.linalg.inv(c["crosstalk"]) / c["gain"]).tolist()}
                  for c in cams}
    (folder / "radiometry.json").write_text(json.dumps({"schema": "facedome.radiometry/1",
                                                        "reference_camera": ref["name"],
                                                        "source": "outside producer", "cameras": radiometry}))


def manifest(cams, lights, steps, calibration_folder: str) -> dict:
    return {"uid": str(uuid.uuid4()), "time": "2026-01-01T01:00:00+00:00", "subject": "OUT1",
            "status": "capturing", "purpose": "subject", "operator": "ext",
            "plan": {"leds": [l["channel"] for l in lights], "exposures_us": list(EXPOSURES_US),
                     "trigger_lines": {c["name"]: i for i, c in enumerate(cams)}, "order": "interleaved",
                     "settle_us": 500, "frame_period_us": 20000, "level": 255},
            "steps": steps,
            "cameras": {c["name"]: {"serial": c["name"], "width": W, "height": H, "channels": 3, "bit_depth": 12,
                                    "black_level": BLACK, "saturation": ADC_MAX} for c in cams},
            "controller": {"protocol_version": 1, "tick_hz": 1_000_000, "reset_cause": "power_on",
                           "schema_hash": "00000000"},
            "calibration": {"uid": None, "folder": calibration_folder, "age_hours": 1.0, "valid_hours": 24.0},
            "versions": {"outside_producer": "1"}}


def sphere_obj(path: Path, rings: int = 24, segments: int = 48) -> None:
    """A latitude-longitude sphere of RADIUS_MM, triangles counter-clockwise seen from outside."""
    theta = np.pi * np.arange(1, rings) / rings
    phi = 2 * np.pi * np.arange(segments) / segments
    ring = np.stack([np.sin(theta)[:, None] * np.sin(phi), np.repeat(np.cos(theta)[:, None], segments, 1),
                     np.sin(theta)[:, None] * np.cos(phi)], -1).reshape(-1, 3)
    verts = np.vstack([[0.0, 1.0, 0.0], ring, [0.0, -1.0, 0.0]]) * RADIUS_MM
    idx = lambda r, s: 1 + r * segments + s % segments               # noqa: E731
    faces = [(0, idx(0, s), idx(0, s + 1)) for s in range(segments)]
    for r in range(rings - 2):
        for s in range(segments):
            faces += [(idx(r, s), idx(r + 1, s), idx(r + 1, s + 1)), (idx(r, s), idx(r + 1, s + 1), idx(r, s + 1))]
    last = len(verts) - 1
    faces += [(idx(rings - 2, s), last, idx(rings - 2, s + 1)) for s in range(segments)]
    faces = np.asarray(faces)
    normal = np.cross(verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]])
    inward = np.sum(normal * verts[faces].mean(1), 1) < 0
    faces[inward] = faces[inward][:, ::-1]
    path.parent.mkdir(parents=True)
    path.write_text("".join(f"v {x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in verts)
                    + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces))


def write_session(folder: Path, cams, lights, calibration_folder: str) -> dict:
    """session.json, raw.zarr and events.jsonl (run start, a frame per camera and step, the scan, run stop)."""
    folder.mkdir(parents=True)
    steps = [{"index": 2 * k + e, "led": l["channel"], "exposure_index": e, "exposure_us": t}
             for k, l in enumerate(lights) for e, t in enumerate(EXPOSURES_US)]
    doc = manifest(cams, lights, steps, calibration_folder)
    (folder / "session.json").write_text(json.dumps(doc, indent=1))
    sphere_obj(folder / "scan" / "mesh.obj")
    root = zarr.open_group(str(folder / "raw.zarr"), mode="w", zarr_format=3)
    run, tick, lines = str(uuid.uuid4()), 1000, []
    lines.append({"status": "started", "run": run, "host_time": 1.7e9})
    rng = np.random.default_rng(5)
    for c in cams:
        arr = root.create_array(c["name"], shape=(len(steps), H, W, 3), chunks=(1, H, W, 3), dtype="uint16",
                                compressors=None, fill_value=0)
        images = {l["channel"]: radiance(c, l) for l in lights}
        for s in steps:
            frame = raw_frame(c, images[s["led"]], s["exposure_us"] * 1e-6, rng)
            arr[s["index"]] = frame
            chunk = folder / "raw.zarr" / c["name"] / "c" / str(s["index"]) / "0" / "0" / "0"
            assert chunk.read_bytes() == frame.astype("<u2").tobytes()          # the documented chunk
            lines.append({"camera": c["name"], "step": s["index"], "pass": 0, "led": s["led"],
                          "exposure_index": s["exposure_index"], "exposure_us": s["exposure_us"],
                          "frame_id": s["index"], "device_tick": tick, "mcu_start_tick": tick,
                          "mcu_end_tick": tick + s["exposure_us"], "host_time": 1.7e9 + tick * 1e-6,
                          "status": "ok", "crc32": zlib.crc32(frame.astype("<u2").tobytes())})
            tick += 20000
    lines.append({"status": "scan", "host_time": 1.7e9 + 60, "scan": "scan/mesh.obj"})
    lines.append({"status": "stopped", "run": run, "host_time": 1.7e9 + 61, "exit_status": "complete",
                  "reason": "", "capture": {"frames": len(cams) * len(steps), "missing": 0, "passes": 1,
                                            "wall_s": 61.0}})
    (folder / "events.jsonl").write_text("".join(json.dumps(x) + "\n" for x in lines))
    return {"manifest": doc, "ledger": lines}


def held_to_the_schema(docs: dict) -> list[str]:
    schema = json.loads((REPO / "formats" / "schema" / "session.schema.json").read_text())
    problems = check(docs["manifest"], {"$ref": schema["x-files"]["session.json"]}, schema)
    for i, line in enumerate(docs["ledger"]):
        problems += check(line, {"$ref": schema["x-files"]["events.jsonl"]}, schema, f"line {i + 1}")
    return problems


def dome(*words) -> dict:
    """Run the ``dome`` command (a subprocess: nothing of it is imported here); its JSON result."""
    proc = subprocess.run([sys.executable, "-m", "dome_host.cli", "--json", *words], capture_output=True,
                          text=True, env=os.environ.copy(), timeout=2400)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def processed(tmp_path_factory):
    store = tmp_path_factory.mktemp("outside") / "store"
    cams, lights = cameras(), leds()
    write_calibration(store / "calibration" / "20260101T000000Z", cams, lights)
    session = store / "sub-OUT1" / "ses-20260101T010000Z"
    docs = write_session(session, cams, lights, "../../calibration/20260101T000000Z")
    return session, docs, dome("session", "validate", str(session)), \
        dome("process", str(session), "--map-size", "256", "--preset", "fast")


def test_the_hand_written_documents_fit_the_published_schema(processed):
    _, docs, _, _ = processed
    assert held_to_the_schema(docs) == []


def test_dome_session_validate_finds_the_session_complete_and_consistent(processed):
    _, _, report, _ = processed
    assert report["ok"] and report["stored"] == report["expected"] > 0, report
    assert report["corrupt"] == report["missing"] == report["unrecorded_chunks"] == 0


def test_dome_process_recovers_the_sphere_albedo(processed):
    session, _, _, summary = processed
    params = np.load(Path(summary["output"]) / "vertex_params.npz")
    v = params["vertices"]
    front = (v[:, 2] > 0.5 * RADIUS_MM) & np.all(np.isfinite(params["albedo"]), axis=1)
    assert front.sum() > 100
    err = np.median(params["albedo"][front], axis=0) / ALBEDO - 1
    print("median albedo error per channel over the front:", err)
    # Measured +0.51 / +0.51 / +0.47 %.  The same documents with rho_s = 0 give -0.02 / -0.10 /
    # -0.16 % (the noise-biased stable minimum of Eq. 9): the format chain itself is exact, and
    # what remains is the lobe that the 6th-lowest of ~20 samples (16 LEDs x 4 cameras) still
    # holds (+1.7 % for a wide lobe, m = 0.3, rho_s = 0.4).  The bound is 1 %: a beam left out
    # of the lights, the simulator's old fault, cost 1.4-1.9 % (docs/simulators.md).
    assert np.all(np.abs(err) < 0.01), err
