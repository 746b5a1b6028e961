"""The face-wide stages of the paper-scale run, timed against a peer source tree in the same run.

    uv run --frozen python bench/face_wide.py --vertices 100000 --peer-src /tmp/peer/processing/src

The two stages ``bench/paper_scale.py`` times after the per-chunk kernels
and the specular pass, on the same inputs it gives them:

- ``maps``: :func:`skin_model.maps.face_maps.write_face_maps` (atlas,
  rasterisation, ``atlas.npz``, baking with push-pull, one ZIP EXR per group)
  at 2048 x 2048 for the three groups the paper-scale run writes (albedo RGB,
  Torrance-Sparrow ``rho_s`` and ``m``, normals XYZ) on the head of
  ``dome_sim.subjects.head`` Loop-subdivided to ``--vertices``;
- ``uniform_and_selection``: ``uniform_fit`` over the pool, then
  ``select_models`` over the face's 11 regions
  (:mod:`skin_model.pipeline.face_stage`), on a pool of every
  ``V // 4096``-th vertex with every (camera, LED) sample of the paper rig
  it sees (~800 one-sample pseudo-lumitexels each, ~3.4 M at 100k), its
  specular samples synthesised from the region's true lobe (Eq. 12) with
  2 % noise.

Each measurement runs in a fresh Python process (as each paper-scale run
is), after numba's thread pool is started by an unrelated kernel: ``first``
includes loading the stage's numba kernels from the cache, ``again`` is a
second call in the same process; ``*_cpu_s`` are the process's user +
system CPU seconds over the same call (all threads).  With ``--peer-src`` (another checkout's
``processing/src``, e.g. ``git archive`` of an older commit) every round
runs the peer and this tree back to back and the report gives the ratio of
medians, whether both wrote the same EXR bytes and ``atlas.npz`` arrays
and chose the same models on the same sample counts, and the largest
relative difference of their uniform lobes (``rho_s``, ``m``, rms).
``--bake-channels`` (default 51, ``dome process``'s widest group) adds, per
tree, one process that bakes that many random channels as one group and
reports its peak RSS (``ru_maxrss``) and time.  The last line printed is a JSON
object.
"""

from __future__ import annotations

import argparse
import filecmp
import json
import os
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()
STAGES = ("maps", "uniform_and_selection")


def make_inputs(folder: Path, vertices: int, seed: int = 0) -> None:
    """The mesh, per-vertex groups, pool and region labels, as ``inputs.pkl`` in ``folder``."""
    sys.path.insert(0, str(HERE.parent))
    from paper_scale import COS_80, face_coords, unit
    from dome_sim.geodesic import paper_rig
    from dome_sim.subjects.head import head_geometry
    from dome_sim.subjects.regions import REGION_NAMES, region_labels, region_means
    from skin_model.brdf import torrance_sparrow
    from skin_model.geometry.clean import clean_mesh
    from skin_model.geometry.mesh import Mesh
    from skin_model.geometry.subdivide import subdivide_to

    rng = np.random.default_rng(seed)
    g = head_geometry()
    mesh, _ = clean_mesh(Mesh(g.vertices_mm, g.faces))
    mesh = subdivide_to(mesh, vertices)
    V = len(mesh.vertices)
    labels = region_labels(face_coords(mesh.vertices)).astype(np.int64)
    means = region_means()
    n_mesh = mesh.vertex_normals()
    n_true = unit(n_mesh + np.radians(1.5) * rng.normal(size=(V, 3)))
    rig = paper_rig(seed=0)
    leds = np.array([l.position_mm for l in rig.leds], float)
    cams = np.array([c.position_mm for c in rig.cameras], float)
    pv = np.arange(0, V, max(1, V // 4096))                       # paper_scale's uniform stride
    p, nm = mesh.vertices[pv], n_mesh[pv]
    wi, wo = unit(leds[None] - p[:, None]), unit(cams[None] - p[:, None])
    ci = np.einsum("vj,vlj->vl", nm, wi)[:, None, :]
    co = np.einsum("vj,vcj->vc", nm, wo)[:, :, None]
    v, c, l = np.nonzero((ci > COS_80) & (co > COS_80))
    rho, m = means[labels[pv[v]], 0], means[labels[pv[v]], 1]
    fs = torrance_sparrow(n_true[pv][v], wi[v, l], wo[v, c], rho, m) * (1 + 0.02 * rng.standard_normal(len(v)))
    ts_rms = np.abs(rng.normal(0.01, 0.003, V))
    ts_rms[rng.random(V) < 0.03] = np.nan                         # declined fits
    ts_n = rng.integers(300, 900, V).astype(np.int32)
    pool = {"pool_vertex": pv[v].astype(np.int64), "pool_n": nm[v], "pool_wi": wi[v, l], "pool_wo": wo[v, c],
            "pool_fs": fs, "ts_rms": ts_rms, "ts_n": ts_n, "bp_rms": ts_rms * rng.uniform(0.95, 1.08, V),
            "bp_n": ts_n}
    albedo = np.array([0.62, 0.45, 0.36]) * rng.uniform(0.9, 1.1, (V, 1))
    groups = {"albedo": {f"albedo.{k}": albedo[:, i] for i, k in enumerate("RGB")},
              "specular": {"ts.rho_s": means[labels, 0] * rng.uniform(0.9, 1.1, V),
                           "ts.m": means[labels, 1] * rng.uniform(0.9, 1.1, V)},
              "normals": {f"normal.{a}": n_true[:, i] for i, a in enumerate("XYZ")}}
    with open(folder / "inputs.pkl", "wb") as f:
        pickle.dump({"vertices": mesh.vertices, "faces": mesh.faces, "labels": labels, "names": REGION_NAMES,
                     "pool": pool, "groups": groups}, f, protocol=pickle.HIGHEST_PROTOCOL)


def typed_pool(pool: dict):
    """The pickled pool as the checkout's face stage takes it: a LobePass where the results are typed,
    the dict itself for a checkout from before (the bench times older commits too)."""
    try:
        from skin_model.pipeline.results import LobeFits, LobePass, SamplePool
    except ImportError:
        return pool
    V = len(pool["ts_rms"])
    nan = np.full(V, np.nan)
    status = np.zeros(V, np.int8)
    return LobePass(None, LobeFits(nan, nan, pool["ts_rms"], status, pool["ts_n"]),
                    LobeFits(nan, nan, pool["bp_rms"], status, pool["bp_n"]), None, None,
                    SamplePool(pool["pool_vertex"], pool["pool_n"], pool["pool_wi"], pool["pool_wo"],
                               pool["pool_fs"]))


def worker(folder: Path, out: Path) -> dict:
    """One process: each stage twice (first, again); the outputs of the first call are kept in ``out``."""
    import numba

    import skin_model
    from skin_model.geometry.mesh import Mesh
    from skin_model.maps.face_maps import write_face_maps
    from skin_model.pipeline.process import select_models, uniform_fit

    @numba.njit(parallel=True)
    def _start_threads(a):                                   # numba's pool up, as after the chunk stages
        for i in numba.prange(a.shape[0]):
            a[i] += 1.0

    _start_threads(np.zeros(64))
    with open(folder / "inputs.pkl", "rb") as f:
        d = pickle.load(f)
    mesh = Mesh(d["vertices"], d["faces"])
    times = {}
    for k, sub in enumerate(("first", "again")):
        dest = out if k == 0 else out / "again"
        dest.mkdir(parents=True, exist_ok=True)
        t, c = time.perf_counter(), time.process_time()
        write_face_maps(dest, mesh, d["groups"], size=2048)
        times[f"maps_{sub}_s"] = time.perf_counter() - t
        times[f"maps_{sub}_cpu_s"] = time.process_time() - c
        t, c = time.perf_counter(), time.process_time()
        pool = typed_pool(d["pool"])
        samples = getattr(pool, "pool", pool)                 # the SamplePool, or the old dict
        uniform = uniform_fit(samples, np.ones(len(d["pool"]["pool_fs"]), bool))
        choices = select_models(pool, d["labels"], d["names"])
        times[f"uniform_and_selection_{sub}_s"] = time.perf_counter() - t
        times[f"uniform_and_selection_{sub}_cpu_s"] = time.process_time() - c
    fits = [[float(getattr(u, f)) for f in ("rho_s", "shape_param", "rms", "status", "n_samples")]
            for u in [uniform] + [u for _, _, u in choices]]
    return {"skin_model": skin_model.__file__, "times": times, "fits": fits,
            "choices": [c.as_dict() for _, c, _ in choices]}


def bake_worker(folder: Path, channels: int) -> dict:
    """One process: the peak RSS and time of baking ``channels`` random per-vertex channels as one group."""
    import resource

    from skin_model.geometry.atlas import build_atlas
    from skin_model.geometry.mesh import Mesh
    from skin_model.maps.bake import bake_vertex_values, rasterize_atlas

    with open(folder / "inputs.pkl", "rb") as f:
        d = pickle.load(f)
    mesh = Mesh(d["vertices"], d["faces"])
    del d
    raster = rasterize_atlas(build_atlas(mesh, size=2048))
    values = np.random.default_rng(0).random((len(mesh.vertices), channels))
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20
    t = time.perf_counter()
    bake_vertex_values(mesh.faces, raster, values)
    return {"channels": channels, "bake_s": time.perf_counter() - t, "peak_rss_gib_before": before,
            "peak_rss_gib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20}


def run_worker(folder: Path, out: Path, src: str | None, bake_channels: int = 0) -> dict:
    env = dict(os.environ)
    if src:
        env["PYTHONPATH"] = os.pathsep.join([src] + [p for p in [env.get("PYTHONPATH")] if p])
    mode = ["--bake-worker", str(bake_channels)] if bake_channels else []
    res = subprocess.run([sys.executable, str(HERE), "--worker", str(folder), str(out)] + mode, env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def same_outputs(a: Path, b: Path) -> dict:
    exr = all(filecmp.cmp(a / f"{g}.exr", b / f"{g}.exr", shallow=False) for g in ("albedo", "specular", "normals"))
    with np.load(a / "atlas.npz") as x, np.load(b / "atlas.npz") as y:
        atlas = set(x) == set(y) and all(np.array_equal(x[k], y[k]) and x[k].dtype == y[k].dtype for k in x)
    return {"exr_bytes": bool(exr), "atlas_arrays": bool(atlas)}


def main() -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vertices", type=int, default=100_000)
    ap.add_argument("--rounds", type=int, default=3, help="measured rounds (each: peer, then this tree)")
    ap.add_argument("--peer-src", help="another tree's processing/src to time against (PYTHONPATH first)")
    ap.add_argument("--bake-channels", type=int, default=51,
                    help="also bake one group of this many random channels per tree, in its own process, for "
                         "its peak RSS (51: dome process's micro_normals group at 16 cameras; 0: skip)")
    ap.add_argument("--worker", nargs=2, help=argparse.SUPPRESS)
    ap.add_argument("--bake-worker", type=int, default=0, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        folder = Path(args.worker[0])
        out = bake_worker(folder, args.bake_worker) if args.bake_worker else worker(folder, Path(args.worker[1]))
        print(json.dumps(out))
        return {}
    trees = {"this": None} if not args.peer_src else {"peer": str(Path(args.peer_src).resolve()), "this": None}
    with tempfile.TemporaryDirectory(prefix="face_wide_") as tmp:
        folder = Path(tmp)
        t = time.perf_counter()
        make_inputs(folder, args.vertices)
        print(f"inputs: {args.vertices} vertices in {time.perf_counter() - t:.1f} s", file=sys.stderr)
        for name, src in trees.items():                      # numba compiles a tree's kernels once
            run_worker(folder, folder / f"warm_{name}", src)
        runs = {name: [] for name in trees}
        for k in range(args.rounds):
            for name, src in trees.items():
                runs[name].append(run_worker(folder, folder / f"{name}_{k}", src))
                print(f"round {k} {name}: " + ", ".join(f"{key} {v:.2f}" for key, v in runs[name][-1]["times"].items()),
                      file=sys.stderr)
        if args.bake_channels:
            result_bake = {name: run_worker(folder, folder, src, args.bake_channels) for name, src in trees.items()}
            print("bake: " + "; ".join(f"{n} {b['peak_rss_gib']:.2f} GiB, {b['bake_s']:.2f} s"
                                       for n, b in result_bake.items()), file=sys.stderr)
        med = {name: {key: float(np.median([r["times"][key] for r in rs])) for key in rs[0]["times"]}
               for name, rs in runs.items()}
        result = {"vertices": args.vertices, "rounds": args.rounds, "load_average": os.getloadavg(),
                  "median_s": med, "skin_model": {name: rs[0]["skin_model"] for name, rs in runs.items()},
                  "pool_samples": None, "bake": result_bake if args.bake_channels else None}
        with open(folder / "inputs.pkl", "rb") as f:
            result["pool_samples"] = int(len(pickle.load(f)["pool"]["pool_fs"]))
        if args.peer_src:
            result["peer_over_this"] = {key: med["peer"][key] / med["this"][key] for key in med["this"]}
            a, b = np.array(runs["peer"][0]["fits"]), np.array(runs["this"][0]["fits"])
            result["identical"] = {**same_outputs(folder / "peer_0", folder / "this_0"),
                                   "chosen_models": [c["chosen"] for c in runs["peer"][0]["choices"]]
                                   == [c["chosen"] for c in runs["this"][0]["choices"]],
                                   "sample_counts": bool(np.array_equal(a[:, 3:], b[:, 3:]))}
            # rho_s, m, rms of the face's and every region's uniform lobe
            result["lobe_max_rel_diff"] = float(np.max(np.abs(b[:, :3] / a[:, :3] - 1)))
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
