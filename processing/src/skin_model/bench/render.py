"""``dome bench render``: a 1024 x 1024 render of a face with subsurface, and what its samples buy.

The face is synthetic (no simulator may be imported by runtime code): an
ellipsoidal head of 320 x 320 vertices (204k triangles) with a nose that
casts shadows, on a grid that is its own uv layout, with 1024^2 maps of a
freckled albedo (:func:`skin_model.bench.edit.synthetic_albedo`), Torrance-
Sparrow parameters (and Blinn-Phong ones of the same lobe widths, n = 2/m^2 - 2), a normal map and a micro-normal map with pores, and the
subsurface coefficients of its average albedo at the population sigma_tr.
One camera 1 m in front of it, as the dome's, and LEDs on a 1 m sphere.

Timed in the same run: a render without the subsurface pass (the peer), then
renders with the dipole integral at several sample counts, each with its
image error (relative RMS over the face's pixels) against the render with
the most samples.  The issue's budget: under 60 s for 1024 x 1024 with
subsurface on this 2-core machine (the paper: about 5 minutes on a 3.06 GHz
Xeon).  ``--write-example DIR`` writes the face model package and its
calibration set (``cameras.json``, ``lights.json``) for ``dome render``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter

from dome_formats.calibration import CAMERAS
from skin_model.bench.edit import synthetic_albedo
from skin_model.geometry.atlas import Atlas
from skin_model.geometry.camera import PinholeCamera
from skin_model.io.calibration import BeamSpread, LightCalibration, led_frame
from skin_model.maps.bake import bake_vertex_values, rasterize_atlas
from skin_model.model import FaceModel, average_albedo, subsurface_from_albedo, write_face_model
from skin_model.model.face_mesh import FaceMesh

BUDGET_S = 60.0
CAMERA = "cam00"
LED_DIRECTIONS_DEG = {0: (0.0, 0.0), 1: (25.0, 10.0), 2: (-30.0, 5.0), 3: (5.0, 45.0), 4: (70.0, 0.0)}


def add_arguments(parser) -> None:
    parser.add_argument("--size", type=int, default=1024, help="render width and height in pixels (default 1024)")
    parser.add_argument("--map-size", type=int, default=1024, help="texture map side in texels (default 1024)")
    parser.add_argument("--grid", type=int, default=320, help="head mesh vertices per side (default 320)")
    parser.add_argument("--samples", default="1,4,16,32,64,256",
                        help="dipole sample counts, comma separated; the largest is the reference "
                             "(default 1,4,16,32,64,256; 32 is dome render's default)")
    parser.add_argument("--led", type=int, default=1, help="LED of the example dome (0..4, default 1)")
    parser.add_argument("--write-example", metavar="DIR", default=None,
                        help="also write the synthetic package (DIR/face_model) and calibration set "
                             "(DIR/calibration) for `dome render`")


def _head_mesh(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    theta = np.radians(np.linspace(-100, 100, n))                   # around the head
    phi = np.radians(np.linspace(75, -75, n))                       # top row first: v down
    th, ph = np.meshgrid(theta, phi)
    a, b, c = 75.0, 105.0, 95.0
    p = np.stack([a * np.cos(ph) * np.sin(th), b * np.sin(ph), c * np.cos(ph) * np.cos(th)], -1)
    radial = p / np.linalg.norm(p, axis=-1, keepdims=True)
    nose = 16.0 * np.exp(-((th / 0.16) ** 2 + ((ph + 0.02) / 0.22) ** 2))
    brow = 5.0 * np.exp(-((th / 0.5) ** 2 + ((ph - 0.28) / 0.06) ** 2))
    p = p + (nose + brow)[..., None] * radial
    u, v = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    idx = np.arange(n * n).reshape(n, n)
    a0, b0, c0, d0 = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    faces = np.concatenate([np.stack([a0, c0, b0], 1), np.stack([b0, c0, d0], 1)])
    verts = p.reshape(-1, 3)
    fn = np.cross(verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]])
    if np.sum(fn * verts[faces].mean(axis=1)) < 0:                  # outward, counter-clockwise
        faces = faces[:, ::-1].copy()
    return verts, faces, np.stack([u.ravel(), v.ravel()], 1)


def synthetic_head(grid: int = 320, map_px: int = 1024, seed: int = 0) -> FaceModel:
    """The benchmark's face model package (see the module docstring)."""
    from skin_model.geometry.mesh import Mesh
    verts, faces, uv = _head_mesh(grid)
    mesh = FaceMesh(verts, faces, uv, np.arange(len(verts)), np.zeros(len(verts), np.int64))
    raster = rasterize_atlas(Atlas(uv[faces], np.zeros(len(faces), np.int64), 1, 0.0, map_px))
    vn = Mesh(verts, faces).vertex_normals()
    normal = bake_vertex_values(faces, raster, vn)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    rng = np.random.default_rng(seed)
    slopes = np.stack([gaussian_filter(rng.standard_normal((map_px, map_px)), 1.5) for _ in range(2)], -1) * 0.25
    t_u = np.cross(np.array([0.0, 1.0, 0.0]), normal)
    t_u /= np.maximum(np.linalg.norm(t_u, axis=-1, keepdims=True), 1e-9)
    t_v = np.cross(normal, t_u)
    micro = normal - slopes[..., :1] * t_u - slopes[..., 1:] * t_v
    micro /= np.linalg.norm(micro, axis=-1, keepdims=True)
    albedo = synthetic_albedo(map_px, 0.0015, seed)
    rho_s = gaussian_filter(rng.uniform(0.05, 0.25, (map_px, map_px)), 8)
    m = gaussian_filter(rng.uniform(0.2, 0.45, (map_px, map_px)), 8)
    sub = subsurface_from_albedo(average_albedo(albedo))
    return FaceModel(albedo, normal, micro, {"rho_s": rho_s, "m": m}, "torrance_sparrow", sub,
                     {"source": "skin_model.bench.render synthetic head", "seed": seed}, mesh=mesh,
                     other_brdfs={"blinn_phong": {"rho_s": rho_s, "exponent": 2.0 / (m * m) - 2.0}},
                     uniform_brdf={"torrance_sparrow": {"rho_s": float(np.median(rho_s)), "m": float(np.median(m))}})


def example_camera(size: int) -> PinholeCamera:
    """The dome camera straight in front, 1 m away, seeing 300 mm across."""
    f = size * 1000.0 / 300.0
    K = np.array([[f, 0, (size - 1) / 2], [0, f, (size - 1) / 2], [0, 0, 1.0]])
    R = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])   # rows right, down, forward (-z)
    return PinholeCamera(CAMERA, K, R, -R @ np.array([0.0, 0.0, 1000.0]), size, size)


def example_lights() -> LightCalibration:
    """Five LEDs on the 1 m sphere, aimed at the head, with a mild beam polynomial."""
    pos, inten, beam = {}, {}, {}
    for ch, (az, el) in LED_DIRECTIONS_DEG.items():
        a, e = np.radians(az), np.radians(el)
        p = 1000.0 * np.array([np.cos(e) * np.sin(a), np.sin(e), np.cos(e) * np.cos(a)])
        aim = -p / np.linalg.norm(p)
        u, _ = led_frame(aim)
        pos[ch], inten[ch] = p, np.array([1.0e6, 0.95e6, 0.9e6])
        beam[ch] = BeamSpread(aim, u, np.tile([1.0, 0.0, 0.0, -1.5, 0.0, -1.5], (3, 1)))
    return LightCalibration(pos, inten, {CAMERA: 1.0}, {"source": "skin_model.bench.render"}, beam)


def write_example(folder, model: FaceModel, size: int) -> tuple[Path, Path]:
    """``folder/face_model`` and ``folder/calibration/{cameras,lights}.json``."""
    folder = Path(folder)
    package = write_face_model(folder / "face_model", model)
    calib = folder / "calibration"
    calib.mkdir(parents=True)
    cam = example_camera(size)
    (calib / "cameras.json").write_text(json.dumps({"schema": CAMERAS.schema, "cameras": [{
        "name": cam.name, "K": cam.K.tolist(), "R": cam.R.tolist(), "t_mm": cam.t_mm.tolist(),
        "width": cam.width, "height": cam.height, "black_level": 64, "saturation": 4095}]}, indent=1))
    (calib / "lights.json").write_text(json.dumps(example_lights().to_json(), indent=1))
    return package, calib


def run(args) -> dict:
    from skin_model.render import RenderScene, render_face
    from skin_model.render.lights import point_light_of_led
    from skin_model.render.scene import DEFAULT_SUBSURFACE_SAMPLES

    counts = sorted({int(s) for s in str(args.samples).split(",") if s.strip()})
    if not counts or counts[0] < 1:
        raise ValueError(f"--samples {args.samples!r}: give positive sample counts, e.g. 1,4,16,64,256")
    t = time.perf_counter()
    model = synthetic_head(args.grid, args.map_size)
    build_s = time.perf_counter() - t
    if args.write_example:
        package, calib = write_example(args.write_example, model, args.size)
        print(f"example package {package}, calibration set {calib} (camera {CAMERA}, LEDs 0..4)")
    scene = RenderScene(example_camera(args.size), (point_light_of_led(example_lights(), args.led),))
    small = RenderScene(example_camera(64), scene.lights, subsurface_samples=2)
    render_face(model, small)                                       # numba compilation, not timed
    render_face(model, small.with_(subsurface=False))
    t = time.perf_counter()
    plain = render_face(model, scene.with_(subsurface=False))
    plain_s = time.perf_counter() - t
    renders = {}
    for k in counts:
        t = time.perf_counter()
        renders[k] = (render_face(model, scene.with_(subsurface_samples=k)), time.perf_counter() - t)
    ref = renders[counts[-1]][0].image[plain.covered].astype(np.float64)
    rows = []
    print(f"face {args.grid}^2 vertices, maps {args.map_size}^2 (built in {build_s:.1f} s), render {args.size}^2, "
          f"LED {args.led}: {int(plain.covered.sum())} face pixels")
    print(f"  no subsurface: {plain_s:6.2f} s")
    for k in counts:
        r, s = renders[k]
        err = float(np.sqrt(np.mean((r.image[plain.covered] - ref) ** 2)) / np.mean(ref))
        rows.append({"samples": k, "seconds": s, "ratio_vs_no_subsurface": s / plain_s,
                     "rel_rms_vs_reference": err, "subsurface_s": r.seconds["subsurface_s"],
                     "texels": r.stats["subsurface_texels"]})
        print(f"  subsurface, {k:4d} samples: {s:6.2f} s ({s / plain_s:4.1f} x no subsurface; dipole pass "
              f"{r.seconds['subsurface_s']:.2f} s over {r.stats['subsurface_texels']} texels), "
              f"error vs {counts[-1]} samples {100 * err:.3f} %")
    default = min(rows, key=lambda r: abs(r["samples"] - DEFAULT_SUBSURFACE_SAMPLES))
    print(f"  budget {BUDGET_S:.0f} s for {args.size}^2 with subsurface at {default['samples']} samples "
          f"(dome render's default is {DEFAULT_SUBSURFACE_SAMPLES}): {default['seconds']:.1f} s, "
          f"{'within' if default['seconds'] < BUDGET_S else 'OVER'} budget")
    return {"size": args.size, "map_size": args.map_size, "grid": args.grid, "led": args.led,
            "face_pixels": int(plain.covered.sum()), "no_subsurface_s": plain_s, "rows": rows,
            "budget_s": BUDGET_S, "default_samples": default["samples"],
            "within_budget": default["seconds"] < BUDGET_S}
