"""Lumitexel assembly from rendered frames at the paper's rig: time per vertex, and its scaling.

    uv run --frozen python bench/assembly_scale.py --size-px 64 --vertices 20000 40000 80000

A session of the paper rig (``dome_sim.geodesic.paper_rig``: 150 LEDs x 16
cameras, two exposures) is rendered by the simulated dome's mesh renderer
(``dome_sim.render.mesh_renderer``, specular, micro-normals, shadows, beam
spread) and exposed by its sensor model, at a reduced frame size (the
assembly's per-vertex work does not depend on it; the HDR merge does, and is
timed separately).  Then the product's
:func:`skin_model.pipeline.lumitexels.write_lumitexels` assembles it on the
face's mesh Loop-subdivided to each ``--vertices``: shadow-map visibility
from every camera and LED, projection into every camera, the HDR merge of
every (camera, LED), Eq. 8 at every vertex, and the ragged store.  The time
is fitted as ``b + a V`` (wall and CPU seconds; ``--leds`` can limit the
LEDs for a quicker run, and the per-vertex cost, which is per (camera, LED)
pair, is then scaled to the paper's 2,400 pairs) and extrapolated to the
paper's 800k vertices.
The last line printed is a JSON object.

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Sec. 5.
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from dome_sim.geodesic import paper_rig
from dome_sim.leds import LedModel
from dome_sim.render.mesh_renderer import MeshRenderer
from dome_sim.sensor import SensorModel
from dome_sim.subjects import make_face
from skin_model.geometry.camera import PinholeCamera
from skin_model.geometry.clean import clean_mesh
from skin_model.geometry.mesh import Mesh
from skin_model.geometry.subdivide import subdivide_to
from skin_model.geometry.visibility import visible_from
from skin_model.hdr import merge_hdr
from skin_model.io.calibration import LightCalibration
from skin_model.pipeline.lumitexels import write_lumitexels

EFFECTS = ("specular", "micro_normals", "shadows", "beam_spread")
EXPOSURES_S = np.array([0.002, 0.016])


def cpu_s() -> float:
    """User + system CPU seconds of this process (all threads): the cost independent of the machine's load."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


class RenderedSession:
    """The frames of one rendered session in memory, with the reading interface of ``skin_model.io.Session``."""

    def __init__(self, frames: dict, cameras: list, leds: list):
        self.frames, self.cameras, self.leds = frames, cameras, leds

    def exposure_stack(self, camera: str, led: int):
        return self.frames[(camera, led)], EXPOSURES_S


def render_session(size_px: int, seed: int = 0, n_leds: int | None = None):
    """Render and expose every (camera, LED) of the paper rig twice; returns rig, face and session."""
    rig = paper_rig(seed, size_px=size_px)
    if n_leds is not None:
        rig.leds = rig.leds[:n_leds]
    face = make_face(seed, texture_px=256)
    renderer = MeshRenderer(face.mesh, rig, LedModel.from_rig(rig, seed), EFFECTS)
    sensors = [SensorModel.from_camera(c, seed, bayer=False) for c in rig.cameras]   # (H, W, 3) raw, as stored
    rng = np.random.default_rng(seed)
    frames = {}
    for led in rig.leds:
        for ci, cam in enumerate(rig.cameras):
            img = renderer.render(ci, led.channel)
            vig = sensors[ci].vignetting_map()
            frames[(cam.name, led.channel)] = np.stack([sensors[ci].expose(img, t, rng, vignette=vig)
                                                        for t in EXPOSURES_S])
    return rig, face, RenderedSession(frames, [c.name for c in rig.cameras], [l.channel for l in rig.leds])


def main() -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size-px", type=int, default=64, help="frame width of the rendered session")
    ap.add_argument("--vertices", type=int, nargs="+", default=[20000, 40000, 80000])
    ap.add_argument("--target-vertices", type=int, default=800_000)
    ap.add_argument("--leds", type=int, default=None, help="only the first LEDs (a quick check; default all 150)")
    args = ap.parse_args()
    t = time.perf_counter()
    rig, face, session = render_session(args.size_px, n_leds=args.leds)
    render_s = time.perf_counter() - t
    print(f"rendered {2 * len(session.frames)} frames at {args.size_px} px in {render_s:.0f} s", file=sys.stderr)
    cameras = {c.name: PinholeCamera.from_json(c.geometry_json()) for c in rig.cameras}
    levels = {c.name: (c.black_level, c.saturation) for c in rig.cameras}
    lights = LightCalibration({l.channel: np.asarray(l.position_mm, float) for l in rig.leds},
                              {l.channel: np.ones(3) for l in rig.leds}, {c.name: 1.0 for c in rig.cameras}, {})
    t = time.perf_counter()
    for (c, l), f in session.frames.items():
        merge_hdr(f, EXPOSURES_S, levels[c][0], levels[c][1])
    merge_s = time.perf_counter() - t
    base, _ = clean_mesh(Mesh(face.mesh.vertices_mm, face.mesh.faces))
    rows = []
    work = Path(tempfile.mkdtemp(prefix="assembly_scale_"))
    try:
        for target in args.vertices:
            mesh = subdivide_to(base, target)
            normals = mesh.vertex_normals()
            t = time.perf_counter()
            for p in [c.center_mm for c in cameras.values()] + list(lights.positions_mm.values()):
                visible_from(mesh, normals, p)
            vis_s = time.perf_counter() - t
            t, c0 = time.perf_counter(), cpu_s()
            store = write_lumitexels(session, cameras, levels, lights, mesh, work / f"lt{target}.zarr",
                                     normals, chunk_vertices=2048)
            total_s, total_cpu_s = time.perf_counter() - t, cpu_s() - c0
            samples = store.samples()
            rows.append({"vertices": len(mesh.vertices), "assembly_s": total_s, "assembly_cpu_s": total_cpu_s,
                         "visibility_s": vis_s,
                         "samples_median": float(np.median(samples)), "samples_total": int(samples.sum())})
            print(f"{len(mesh.vertices)} vertices: assembly {total_s:.1f} s (visibility alone {vis_s:.1f} s), "
                  f"median {np.median(samples):.0f} samples", file=sys.stderr)
            shutil.rmtree(work / f"lt{target}.zarr")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    V = np.array([r["vertices"] for r in rows], float)
    T = np.array([r["assembly_s"] for r in rows])
    per_vertex, fixed = np.polyfit(V, T, 1) if len(rows) > 1 else (T[0] / V[0], 0.0)
    Tc = np.array([r["assembly_cpu_s"] for r in rows])
    cpu_per_vertex, cpu_fixed = np.polyfit(V, Tc, 1) if len(rows) > 1 else (Tc[0] / V[0], 0.0)
    pairs = len(rig.leds) * len(rig.cameras)
    full_pairs = 150 * 16
    result = {"leds": len(rig.leds), "cameras": len(rig.cameras), "size_px": args.size_px,
              "render_s": render_s, "merge_all_pairs_s": merge_s, "rows": rows,
              "fit": {"fixed_s": float(fixed), "per_vertex_us": float(per_vertex * 1e6)},
              "extrapolated_s": {str(args.target_vertices): float(fixed + per_vertex * args.target_vertices)},
              "cpu_fit": {"fixed_s": float(cpu_fixed), "per_vertex_us": float(cpu_per_vertex * 1e6),
                          "per_vertex_and_pair_us": float(cpu_per_vertex * 1e6 / pairs)},
              # the per-vertex work is per (camera, LED) pair: scale to the paper's 2,400 pairs
              "extrapolated_cpu_s_paper": float(cpu_fixed * full_pairs / pairs
                                                + cpu_per_vertex / pairs * full_pairs * args.target_vertices)}
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
