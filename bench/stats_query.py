"""The reflectance database browser's answer time over 149 subjects, against the daemon's own floor.

    python3 -m uv run --frozen python bench/stats_query.py [--json] [--repeats 40]

The issue's budget: the browser page answers a query for 149 subjects in
under 200 ms.  The database is a real one: 149 subjects with the
simulators' demographics (``dome_sim.population.draw_population``: Table 2
and Section 7 exactly) and regional Torrance-Sparrow parameters, each made
into a face model with 10 regions and recorded by
``skin_model.stats.database.record_from_face_model``, so every record holds
what a processed subject's does (medians, 500 lobe samples, albedo and
parameter histograms per region).  The daemon serves it on a free loopback
port, and each query of the browser's kinds is timed over HTTP, as the page
asks it.

The peer, timed in the same run and the same way, is ``GET /api/state``: the
daemon's cheapest guarded answer, so ``ratio`` is what the query costs above
a round trip through uvicorn and the request guard on this machine.  The
in-process time of the query alone is printed beside: through the index the
daemon answers from (``GroupIndex``), and plain (``summarise(select(...))``,
the same figures from the records one by one).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

from dome_host.daemon.server import BackgroundServer
from dome_sim.population import draw_population
from skin_model.model.face_model import FaceModel
from skin_model.model.modulation import SubsurfaceParameters
from skin_model.stats.database import read_database, record_from_face_model, write_database
from skin_model.stats.query import GroupIndex, Query, select, summarise

BUDGET_S = 0.200
SIZE = 128                      # map side: 10 regions of ~1,600 texels each
QUERIES = {                     # what a user of the page picks
    "everyone": {},
    "women, type III": {"gender": "F", "skin_type": 3},
    "men 20-29": {"gender": "M", "age_min": 20, "age_max": 29},
    "type II, 30-49": {"skin_type": 2, "age_min": 30, "age_max": 49},
}


def _record(subject, rng):
    labels = np.repeat(np.arange(1, 11), SIZE * SIZE // 10 + 1)[: SIZE * SIZE].reshape(SIZE, SIZE)
    ts = np.asarray(subject.region_ts)                      # (11, 2): rho_s, m per region
    rho = ts[labels, 0] * (1 + 0.05 * rng.standard_normal(labels.shape))
    m = ts[labels, 1] * (1 + 0.05 * rng.standard_normal(labels.shape))
    albedo = np.asarray(subject.albedo_rgb) * (1 + 0.05 * rng.standard_normal((SIZE, SIZE, 3)))
    normal = np.zeros((SIZE, SIZE, 3), np.float32)
    normal[..., 2] = 1
    sub = SubsurfaceParameters(np.array([0.03, 0.1, 0.2]), np.array([1.1, 1.0, 0.9]),
                               np.asarray(subject.sigma_tr_sites_per_mm[0]),
                               np.asarray(subject.albedo_rgb))
    model = FaceModel(albedo=albedo, normal=normal, micro_normal=normal,
                      brdf={"rho_s.R": rho, "rho_s.G": rho, "rho_s.B": rho, "m": m},
                      brdf_model="torrance_sparrow", subsurface=sub)
    return record_from_face_model(
        model, labels, subject=f"S{int(subject.subject_id[1:]):04d}",
        age_years=subject.age_years, gender=subject.gender, skin_type=subject.skin_type,
        sigma_tr_sites={s: list(v) for s, v in zip(("forehead", "cheek", "neck"),
                                                    subject.sigma_tr_sites_per_mm)})


def _timed(client, path, params, repeats):
    client.get(path, params=params).raise_for_status()      # warm
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = client.get(path, params=params)
        times.append(time.perf_counter() - t0)
        r.raise_for_status()
    return times, r


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=40)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    records = [_record(s, rng) for s in draw_population(seed=0, n=149)]
    with tempfile.TemporaryDirectory() as tmp:
        db = write_database(Path(tmp) / "db", records)
        db_mib = sum(p.stat().st_size for p in db.iterdir()) / 2 ** 20
        built_s = time.perf_counter() - t0
        loaded = read_database(db)
        index = GroupIndex(loaded)
        with BackgroundServer(Path(tmp) / "store", None, stats_db=db) as daemon, \
                httpx.Client(base_url=daemon.url) as client:
            peer, _ = _timed(client, "/api/state", None, args.repeats)
            rows = {}
            for name, params in QUERIES.items():
                times, reply = _timed(client, "/api/stats/query", params, args.repeats)
                q = Query(gender=params.get("gender"), age_min_years=params.get("age_min"),
                          age_max_years=params.get("age_max"), skin_type=params.get("skin_type"))
                t1 = time.perf_counter()
                for _ in range(args.repeats):
                    summarise(select(loaded, q))
                plain = (time.perf_counter() - t1) / args.repeats
                t1 = time.perf_counter()
                for _ in range(args.repeats):
                    index.summarise(q)
                inproc = (time.perf_counter() - t1) / args.repeats
                med = statistics.median(times)
                rows[name] = {"subjects": reply.json()["n"], "median_ms": round(1e3 * med, 2),
                              "max_ms": round(1e3 * max(times), 2),
                              "in_process_ms": round(1e3 * inproc, 2),
                              "in_process_plain_ms": round(1e3 * plain, 2),
                              "reply_kib": round(len(reply.content) / 1024, 1),
                              "ratio_to_peer": round(med / statistics.median(peer), 2)}
    worst = max(r["max_ms"] for r in rows.values())
    doc = {"database_subjects": len(records), "database_mib": round(db_mib, 2),
           "built_s": round(built_s, 1), "repeats": args.repeats,
           "peer_state_median_ms": round(1e3 * statistics.median(peer), 2), "queries": rows,
           "budget_ms": 1e3 * BUDGET_S, "within_budget": worst < 1e3 * BUDGET_S,
           "load_average": [round(x, 2) for x in os.getloadavg()]}
    for name, r in rows.items():
        print(f"{name:16s} n={r['subjects']:3d}  median {r['median_ms']:6.2f} ms  max "
              f"{r['max_ms']:6.2f} ms  in process {r['in_process_ms']:6.2f} ms "
              f"(plain {r['in_process_plain_ms']:6.2f} ms)  "
              f"{r['ratio_to_peer']:5.2f}x GET /api/state  ({r['reply_kib']} KiB)")
    print(f"GET /api/state median {doc['peer_state_median_ms']} ms; worst query {worst:.1f} ms "
          f"against the {1e3 * BUDGET_S:.0f} ms budget; load {doc['load_average']}")
    if args.json:
        print(json.dumps(doc))
    return 0 if doc["within_budget"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
