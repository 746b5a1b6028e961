"""The paper-scale run: 800k vertices, 150 LEDs, 16 cameras, ~900 samples per lumitexel.

    uv run --frozen python bench/paper_scale.py --out /tmp/paper_scale

Weyrich 2006, Sec. 5: a ~40k-triangle scan Loop-subdivided to 700k-900k
vertices, 150 LEDs x 16 cameras, ~900 BRDF samples per lumitexel, maps at
2048 x 2048.  Rendering the 4,800 frames of such a session (two exposures of
2400 camera/LED pairs at 1300 px) and merging them would take hours on the
2-core development machine, so the lumitexels are synthesised directly (and
the script says so): for every vertex of the subdivided head of
``dome_sim.subjects.head`` and every (camera, LED) of ``dome_sim.geodesic``'s
paper rig, the sample of Eq. 8 is ``alpha / pi Ft Ft + f_sTS(rho_s, m)``
(Eqs. 10, 12) with the region's Torrance-Sparrow parameters
(``dome_sim.subjects.regions``), a per-vertex albedo, a normal perturbed by
micro-geometry (``--normal-noise-deg``, default 1.5 degrees per axis, 2.1 rms tilt), and
2 % multiplicative noise; a sample
exists where the LED and the camera are within 80 degrees of the surface
normal and the vertex faces them (no cast shadows are synthesised).

The samples are streamed into the chunked Zarr store, then every stage of
``dome process`` after the HDR merge runs on it, through the functions
``dome process`` calls (:func:`skin_model.pipeline.face_stage.process_face`
and :func:`skin_model.pipeline.output_stage.write_maps`; no copy of them
here): per-chunk photometric stereo per camera, blended and Nehab-corrected
normals, refined positions, the specular pass (albedo, Eq. 10,
Torrance-Sparrow and Blinn-Phong fits, micro-normals on the corrected
normals), the uniform fits, model choice per region, neighbour filling, the
atlas and the 2048 x 2048 EXR maps ``dome process`` writes (albedo, both
lobes, normals, blended and per-camera micro-normals).  The last line printed is a JSON object with
per-stage ``seconds``, ``process_s`` (every stage after the lumitexel store
is written), ``peak_rss_gb`` and the median ``errors`` against the synthetic
truth (relative ``albedo``, ``rho_s``, ``m``; ``normal_deg`` of the
corrected normals), so that speed and accuracy are read together.
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from dome_sim.geodesic import paper_rig
from dome_sim.subjects.head import R0_MM, head_geometry
from dome_sim.subjects.regions import REGION_NAMES, region_labels, region_means
from skin_model.brdf import fresnel_transmittance, torrance_sparrow
from skin_model.geometry.clean import clean_mesh
from skin_model.geometry.mesh import Mesh
from skin_model.geometry.subdivide import subdivide_to
from skin_model.pipeline import output_stage
from skin_model.pipeline.chunks import LumitexelStore
from skin_model.pipeline.face_stage import RHO_S_MAX, SPECULAR_NORMALS, FaceSettings, process_face
from skin_model.pipeline.process import PIPELINE
from skin_model.pipeline.results import ChunkResult
from skin_model.pipeline.scaleout import map_chunks
from skin_model.pipeline.stages import DEFAULTS

COS_80 = float(np.cos(np.radians(80.0)))
# everything after the lumitexel store is written: what `dome process` costs on a captured face
PROCESS_STAGES = ("chunk_stages_s", "normals_s", "specular_pass_s", "brdf_s", "maps_s")


def cpu_s() -> float:
    """User + system CPU seconds of this process so far (all threads): the load-independent cost."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def peak_rss_gb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2


def unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def face_coords(vertices: np.ndarray) -> np.ndarray:
    """Face coordinates (V, 2) mm of ``dome_sim.subjects.head`` for any point of the head."""
    d = unit(vertices)
    return np.stack([R0_MM * np.arctan2(d[:, 0], d[:, 2]), R0_MM * np.arcsin(d[:, 1])], axis=1)


def synthesise(store: LumitexelStore, mesh: Mesh, truth: dict, leds: np.ndarray, cams: np.ndarray,
               rng, block: int) -> None:
    """Stream synthetic samples (Eqs. 8, 10, 12) into the store, ``block`` vertices at a time.

    Only the samples that exist are evaluated, and they are written in the
    store's ragged layout directly.
    """
    V = len(mesh.vertices)
    L = len(leds)
    for s in range(0, V, block):
        e = min(s + block, V)
        p, n_mesh = mesh.vertices[s:e], truth["normals_mesh"][s:e]
        n_true = truth["normals"][s:e]
        wi = unit(leds[None] - p[:, None])                                   # (b, L, 3)
        wo = unit(cams[None] - p[:, None])                                   # (b, C, 3)
        ci_m = np.einsum("vj,vlj->vl", n_mesh, wi)[:, None, :]               # (b, 1, L)
        co_m = np.einsum("vj,vcj->vc", n_mesh, wo)[:, :, None]               # (b, C, 1)
        ci_t = np.einsum("vj,vlj->vl", n_true, wi)[:, None, :]
        co_t = np.einsum("vj,vcj->vc", n_true, wo)[:, :, None]
        seen = (ci_m > COS_80) & (co_m > COS_80) & (ci_t > 0) & (co_t > 0)    # (b, C, L)
        v, c, l = np.nonzero(seen)                                           # vertex-major, slot order
        ci, co = ci_t[v, 0, l], co_t[v, c, 0]
        ft = fresnel_transmittance(ci) * fresnel_transmittance(co)
        spec = torrance_sparrow(n_true[v], wi[v, l], wo[v, c], truth["rho_s"][s + v], truth["m"][s + v])
        f = truth["albedo"][s + v] / np.pi * ft[:, None] + spec[:, None]
        # Eq. 8 divides by the irradiance of the *mesh* normal: L = f (n_true . wi) E0
        f *= (ci / ci_m[v, 0, l])[:, None]
        # the noise is drawn for every slot, as the dense layout did, so that both layouts see the same data
        f *= 1.0 + 0.02 * rng.standard_normal((e - s, len(cams), L, 3))[v, c, l]
        offsets = np.zeros(e - s + 1, np.int64)
        np.cumsum(np.bincount(v, minlength=e - s), out=offsets[1:])
        store.write_ragged(s, offsets, c * L + l, f.astype(np.float32))


def compare_dask(store: LumitexelStore, local: ChunkResult, settings: dict, workers: int) -> dict:
    """The same chunks on a local Dask cluster: its wall time, and whether every array equals ``local``."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        t, cpu0 = time.perf_counter(), cpu_s()
        remote = map_chunks(store, settings, scheduler=cluster.scheduler_address).arrays()
        wall, cpu = time.perf_counter() - t, cpu_s() - cpu0
    mine = local.arrays()
    same = set(remote) == set(mine) and all(np.array_equal(remote[k], v, equal_nan=v.dtype.kind == "f")
                                            for k, v in mine.items())
    return {"workers": workers, "wall_s": wall, "identical": bool(same), "cpu_s": cpu}


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("/tmp/paper_scale"))
    ap.add_argument("--vertices", type=int, default=800_000)
    ap.add_argument("--chunk-vertices", type=int, default=2048)
    ap.add_argument("--uniform-lumitexels", type=int, default=4096)
    ap.add_argument("--map-size", type=int, default=2048)
    ap.add_argument("--keep", action="store_true", help="keep the lumitexel store afterwards")
    ap.add_argument("--dask-workers", type=int, default=0,
                    help="also run the chunk stages on a local Dask cluster of this many 1-thread worker "
                         "processes, and report its time and whether it gives the in-process arrays")
    ap.add_argument("--json", action="store_true",
                    help="progress to stderr; stdout is only the result's JSON line")
    ap.add_argument("--normal-noise-deg", type=float, default=1.5,
                    help="per-axis tilt of the true normals from the mesh's (micro-geometry), degrees")
    ap.add_argument("--specular-normals", choices=SPECULAR_NORMALS, default="diffuse",
                    help="normals of the specular pass after the corrected normals ('mesh': no pass)")
    ap.add_argument("--photometric-rounds", type=int, default=DEFAULTS["photometric_rounds"],
                    help="photometric stereo fits per camera (each re-takes Ft and the cones at the last)")
    return ap.parse_args(argv)


def subject(args, rng, times: dict, say):
    """The subdivided head, its regions and the synthetic truth (normals tilted by micro-geometry)."""
    t = time.perf_counter()
    g = head_geometry()
    mesh, report = clean_mesh(Mesh(g.vertices_mm, g.faces))
    times["clean_s"] = time.perf_counter() - t
    t = time.perf_counter()
    mesh = subdivide_to(mesh, args.vertices)
    times["subdivide_s"] = time.perf_counter() - t
    V = len(mesh.vertices)
    say(f"mesh: {report.faces_in} triangles -> {V} vertices in {times['subdivide_s']:.1f} s")
    labels = region_labels(face_coords(mesh.vertices)).astype(np.int64)
    means = region_means()
    n_mesh = mesh.vertex_normals()
    tilt = np.radians(args.normal_noise_deg) * rng.normal(size=(V, 3))     # per axis; rms tilt x sqrt(2)
    truth = {"normals_mesh": n_mesh, "normals": unit(n_mesh + tilt),
             "rho_s": means[labels, 0], "m": means[labels, 1],
             "albedo": np.array([0.62, 0.45, 0.36]) * rng.uniform(0.9, 1.1, (V, 1))}
    return mesh, labels, truth


def synthetic_store(args, mesh: Mesh, truth: dict, rig, rng, times: dict, say) -> tuple[LumitexelStore, float]:
    """The lumitexel store of the paper rig's samples (:func:`synthesise`); returns it and its GB on disk."""
    leds = np.array([l.position_mm for l in rig.leds], float)
    cams = np.array([c.position_mm for c in rig.cameras], float)
    args.out.mkdir(parents=True, exist_ok=True)
    store_path = args.out / "lumitexels.zarr"
    for old in (store_path, args.out / "pass_normals.zarr"):
        if old.exists():
            shutil.rmtree(old)
    t = time.perf_counter()
    store = LumitexelStore.create(store_path, mesh.vertices, truth["normals_mesh"], [c.name for c in rig.cameras],
                                  [l.channel for l in rig.leds], cams, leds, chunk_vertices=args.chunk_vertices)
    synthesise(store, mesh, truth, leds, cams, rng, args.chunk_vertices)
    times["synthesise_store_s"] = time.perf_counter() - t
    disk_gb = sum(f.stat().st_size for f in store_path.rglob("*") if f.is_file()) / 1e9
    say(f"store: {len(mesh.vertices)} lumitexels, median {np.median(store.samples()):.0f} samples, "
        f"{disk_gb:.1f} GB on disk, {times['synthesise_store_s']:.0f} s; peak RSS {peak_rss_gb():.2f} GB")
    return store, disk_gb


def run_stages(args, store: LumitexelStore, mesh: Mesh, labels: np.ndarray, times: dict, say):
    """Stages 3-5 of ``dome process`` as it runs them (:func:`process_face`, then its maps); returns the
    face's results, the maps' report and the CPU seconds of the stages."""
    cpu0 = cpu_s()
    settings = FaceSettings(max_uniform_lumitexels=args.uniform_lumitexels, refine=True,
                            specular_normals=args.specular_normals,
                            stage={"photometric_rounds": args.photometric_rounds})
    face = process_face(mesh, store, args.out, labels, REGION_NAMES, settings, progress=say)
    times["chunk_stages_s"] = face.timings.chunk_stage_wall_s
    times.update({f"in_chunks_{k}": v for k, v in face.chunks.timings.as_dict().items()})
    times.update({k: face.timings.as_dict()[k] for k in ("normals_s", "specular_pass_s", "brdf_s")})
    maps = output_stage.write_maps(args.out, mesh, face, store.cameras, args.map_size, PIPELINE)
    times["maps_s"] = maps["seconds"]
    return face, maps, cpu_s() - cpu0


def truth_errors(lobes, usable: np.ndarray, corrected: np.ndarray | None, truth: dict) -> dict:
    """Medians against the synthetic truth: relative albedo, rho_s and m (trusted fits), normal angle."""
    ok = lobes.ts.trusted(RHO_S_MAX["ts"])

    def rel(est, tru, mask):
        return float(np.nanmedian(np.abs(est[mask] / tru[mask] - 1)))

    out = {"albedo": rel(lobes.albedo, truth["albedo"], usable), "rho_s": rel(lobes.ts.rho_s, truth["rho_s"], ok),
           "m": rel(lobes.ts.shape, truth["m"], ok)}
    if corrected is not None:
        ang = np.degrees(np.arccos(np.clip(np.sum(corrected * truth["normals"], 1), -1, 1)))
        out["normal_deg"] = float(np.nanmedian(ang))
    return out


def main(argv=None) -> dict:
    args = parse_args(argv)
    out = sys.stderr if args.json else sys.stdout

    def say(text: str) -> None:
        print(text, file=out, flush=True)

    say("paper-scale run: lumitexels are SYNTHESISED directly (Eqs. 8, 10, 12), not rendered "
        "from 4,800 frames and HDR-merged")
    rng = np.random.default_rng(0)
    times = {}
    mesh, labels, truth = subject(args, rng, times, say)
    rig = paper_rig(seed=0)
    store, disk_gb = synthetic_store(args, mesh, truth, rig, rng, times, say)
    face, maps, process_cpu_s = run_stages(args, store, mesh, labels, times, say)
    dask_report = None
    if args.dask_workers > 0:
        dask_report = compare_dask(store, face.chunks, face.chunk_settings, args.dask_workers)
        say(f"dask: {args.dask_workers} workers {dask_report['wall_s']:.1f} s against in-process "
            f"{times['chunk_stages_s']:.1f} s; identical arrays: {dask_report['identical']}")
    samples = store.samples()
    first = face.first_pass                   # the first pass fits lobes only without the specular pass
    result = {
        "vertices": len(mesh.vertices), "leds": len(rig.leds), "cameras": len(rig.cameras),
        "samples_per_lumitexel_median": float(np.median(samples)),
        "samples_per_lumitexel_p95": float(np.percentile(samples, 95)),
        "store_gb_on_disk": disk_gb, "chunks": len(store.ranges()), "chunk_vertices": args.chunk_vertices,
        "seconds": times, "total_s": float(sum(v for k, v in times.items() if not k.startswith("in_chunks_"))),
        "process_s": float(sum(times[k] for k in PROCESS_STAGES)),
        "process_cpu_s": float(process_cpu_s),
        "peak_rss_gb": peak_rss_gb(),
        "errors": truth_errors(face.lobes, face.vertices.usable, face.normals.corrected, truth),
        "specular_normals": args.specular_normals,
        "errors_vs_truth_first_pass": (None if first is None
                                       else truth_errors(first, face.chunks.usable, None, truth)),
        "fitted_fraction": float(face.lobes.ts.trusted(RHO_S_MAX["ts"]).mean()),
        "uniform_ts": {"rho_s": float(face.uniform.rho_s), "m": float(face.uniform.m)},
        "model_choice": {c.region: c.chosen for _, c, _ in face.choices},
        "maps": {k: maps[k] for k in ("files", "size", "charts", "coverage")},
        "positions_cg_iterations": face.normals.refined.iterations,
        "settings": {"face": face.settings, "stage": face.chunk_settings},
        "dask": dask_report,
    }
    if not args.keep:
        shutil.rmtree(store.path)
        shutil.rmtree(args.out / "pass_normals.zarr", ignore_errors=True)
    print(json.dumps(result, default=float))
    return result


if __name__ == "__main__":
    main()
