"""How fast the dome simulator makes frames: ``python -m dome_sim.bench_render``.

Prints frames per second at the full 1300 x 1030 and at a demo size, and the
wall time of a whole session (2 exposures x 150 LEDs x 16 cameras = 4,800
frames) at the demo size.  A static scene's radiance per (camera, LED) is
rendered once and exposed twice (only the sensor's noise is per frame); LEDs
are the outer loop so that each shadow map is rasterised once and each
camera's G-buffer is reused for all 150 LEDs.

Figures are recorded in ``docs/simulators.md``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from dome_sim.geodesic import FULL_WIDTH_PX, paper_rig
from dome_sim.leds import LedModel
from dome_sim.render.mesh_renderer import MeshRenderer
from dome_sim.sensor import SensorModel
from dome_sim.subjects import make_face

EFFECTS = ("specular", "micro_normals", "shadows", "beam_spread")
EXPOSURES_S = (0.002, 0.016)


def _setup(size_px: int, seed: int, effects=EFFECTS, texture_px: int = 512):
    rig = paper_rig(seed, size_px=size_px)
    leds = LedModel.from_rig(rig, seed)
    face = make_face(seed, texture_px=texture_px)
    renderer = MeshRenderer(face.mesh, rig, leds, effects)
    sensors = [SensorModel.from_camera(c, seed) for c in rig.cameras]
    return rig, renderer, sensors


def frame_rate(size_px: int, n_frames: int = 8, seed: int = 0) -> dict:
    """Frames per second at ``size_px`` for one camera cycling through LEDs (G-buffer warm).

    Returns render-only, sensor-only and render + sensor rates, and the G-buffer time.
    """
    rig, renderer, sensors = _setup(size_px, seed)
    rng = np.random.default_rng(seed)
    cam = 6
    t0 = time.perf_counter()
    renderer.gbuffer(cam)
    t_gbuf = time.perf_counter() - t0
    channels = np.linspace(0, len(rig.leds) - 1, n_frames).astype(int)
    vig = sensors[cam].vignetting_map()
    t_render = t_expose = 0.0
    for ch in channels:
        t0 = time.perf_counter()
        img = renderer.render(cam, int(ch))
        t1 = time.perf_counter()
        sensors[cam].expose(img, EXPOSURES_S[1], rng, vignette=vig)
        t_render += t1 - t0
        t_expose += time.perf_counter() - t1
    return {"size": f"{rig.cameras[cam].width}x{rig.cameras[cam].height}", "gbuffer_s": t_gbuf,
            "render_fps": n_frames / t_render, "sensor_fps": n_frames / t_expose,
            "frame_fps": n_frames / (t_render + t_expose)}


def session_time(size_px: int, seed: int = 0, n_leds: int | None = None) -> dict:
    """Wall time of a full two-exposure session at ``size_px``; ``n_leds`` limits it for tests."""
    rig, renderer, sensors = _setup(size_px, seed)
    rng = np.random.default_rng(seed)
    vig = [s.vignetting_map() for s in sensors]
    leds = range(len(rig.leds) if n_leds is None else n_leds)
    frames = 0
    checksum = 0
    t0 = time.perf_counter()
    for ch in leds:
        for cam in range(len(rig.cameras)):
            img = renderer.render(cam, ch)                       # once per (camera, LED)
            for exposure_s in EXPOSURES_S:                       # both passes reuse it
                raw = sensors[cam].expose(img, exposure_s, rng, vignette=vig[cam])
                checksum += int(raw[::37, ::41].sum())
                frames += 1
    wall = time.perf_counter() - t0
    return {"size": f"{rig.cameras[0].width}x{rig.cameras[0].height}", "frames": frames,
            "wall_s": wall, "fps": frames / wall, "stats": dict(renderer.stats), "checksum": checksum}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demo-size-px", type=int, default=325, help="demo image width (default 325)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip-session", action="store_true", help="only the frame rates")
    args = ap.parse_args(argv)
    _setup(64, args.seed)[1].render(6, 0)                        # compile the kernels before timing
    for size in (FULL_WIDTH_PX, args.demo_size_px):
        r = frame_rate(size, seed=args.seed)
        print(f"{r['size']:>10}: render {r['render_fps']:7.1f} fps, sensor {r['sensor_fps']:7.1f} fps, "
              f"render+sensor {r['frame_fps']:7.1f} fps (G-buffer {r['gbuffer_s']:.2f} s per camera)")
    if not args.skip_session:
        s = session_time(args.demo_size_px, seed=args.seed)
        print(f"session at {s['size']}: {s['frames']} frames in {s['wall_s']:.1f} s "
              f"({s['fps']:.1f} fps; {s['stats'].get('shadow_maps', 0)} shadow maps)")


if __name__ == "__main__":
    main()
