"""One setting of the trade study: capture (simulated), HDR merge, every fit stage, errors against truth.

For a :class:`~skin_model.pipeline.presets.Preset` and a mesh density, on
the subject of :mod:`dome_sim.tradeoff.subject`:

1. raw counts of every (vertex, camera, LED) sample at the preset's
   exposures under its LEDs (not timed: it stands for the capture);
2. timed from here (``process_s``): the HDR merge of each sample's bracket
   (:func:`skin_model.merge_hdr`, time or minimum-variance weights), Eq. 8
   on the mesh normal, into a chunked lumitexel store;
3. the per-chunk stages (albedo, Eq. 10, Torrance-Sparrow and optionally
   Blinn-Phong, photometric and micro-normals) with the preset's stage
   settings, the face normals (Nehab-corrected; positions refined or not),
   the specular pass on the corrected normals or not, the uniform fits and
   the model choice per region, and the filling of declined fits: the
   stages of ``dome process`` after its lumitexel stage, as bench/paper_scale.py
   chains them (texture maps are not written: their cost does not depend on
   these knobs);
   ``process_cpu_s`` is the CPU time of the same (every thread; on a
   shared machine it moves less with the load than the wall time);
4. errors at the vertices of a *reference* mesh (the densest grid of the
   study) from the nearest vertex of this one, so that a coarser mesh pays
   for the texture and micro-geometry it cannot hold: median relative error
   of albedo, rho_s and m (filled fits), median angle of the corrected
   normal to the true one, and the median relative L2 error of the fitted
   specular lobe against the true one over 24 fixed (w_i, w_o) pairs in the
   true normal's frame (``lobe``: comparable between Torrance-Sparrow and
   Blinn-Phong).
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from dome_sim.tradeoff.subject import (BLACK, E_PER_COUNT, FRAME_RATE_HZ, READ_NOISE, SATURATION, Subject,
                                       raw_samples, unit)
from skin_model.brdf import blinn_phong, torrance_sparrow
from skin_model.fit import FitStatus
from skin_model.fit.fill import fill_from_neighbours
from skin_model.hdr import merge_hdr
from skin_model.pipeline.chunk_stage import chunk_settings
from skin_model.pipeline.chunks import LumitexelStore
from skin_model.pipeline.face_stage import RHO_S_MAX, face_normals, select_models, specular_pass, uniform_fit
from skin_model.pipeline.presets import Preset, stage_settings
from skin_model.pipeline.scaleout import map_chunks

LED_STEP = {150: 1, 75: 2, 38: 4}


def led_subset(n_leds: int) -> np.ndarray:
    """Indices of the LEDs lit: every 1st, 2nd or 4th of the 150 (38 for every 4th)."""
    return np.arange(0, 150, LED_STEP[n_leds])


def lobe_directions() -> tuple[np.ndarray, np.ndarray]:
    """24 (w_i, w_o) pairs in a frame with the normal along z: mirror and off-mirror, 0-60 degrees."""
    wi, wo = [], []
    for th in np.radians([0.0, 20.0, 40.0, 60.0]):
        for dphi, dth in ((0.0, 0.0), (0.0, 0.15), (0.0, -0.15), (0.2, 0.0), (-0.2, 0.0), (0.0, 0.35)):
            wi.append([np.sin(th), 0.0, np.cos(th)])
            to = np.clip(th + dth, 0.0, np.radians(80.0))
            wo.append([-np.sin(to) * np.cos(dphi), np.sin(to) * np.sin(dphi), np.cos(to)])
    return np.array(wi), np.array(wo)


def _frame_of(n: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Directions ``d`` (K, 3) given with the normal along z, rotated to each normal ``n`` (V, 3)."""
    a = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t = unit(np.cross(n, a))
    b = np.cross(n, t)
    return d[None, :, :1] * t[:, None] + d[None, :, 1:2] * b[:, None] + d[None, :, 2:] * n[:, None]


def lobe_error(n_true, rho_t, m_t, rho_f, shape_f, model: str) -> np.ndarray:
    """Relative L2 error (V,) of a fitted lobe against the true Torrance-Sparrow lobe (module docstring)."""
    wi0, wo0 = lobe_directions()
    wi, wo = _frame_of(n_true, wi0), _frame_of(n_true, wo0)
    nn = np.broadcast_to(n_true[:, None], wi.shape)
    f_t = torrance_sparrow(nn, wi, wo, rho_t[:, None], m_t[:, None])
    lobe = torrance_sparrow if model == "torrance_sparrow" else blinn_phong
    f_f = lobe(nn, wi, wo, rho_f[:, None], shape_f[:, None])
    return np.linalg.norm(f_f - f_t, axis=1) / np.linalg.norm(f_t, axis=1)


def build_store(path: Path, subject: Subject, p: Preset, rng, block: int = 1024):
    """Raw counts -> HDR merge -> Eq. 8 -> store; returns the store, the wall and the CPU seconds of
    merge + write (the synthesis of the counts is not counted)."""
    leds = led_subset(p.leds)
    exposures = np.asarray(p.exposures_us, float) * 1e-6
    store = LumitexelStore.create(path, subject.mesh.vertices, subject.normals_mesh, subject.cam_names,
                                  [subject.led_names[i] for i in leds], subject.cams, subject.leds[leds],
                                  chunk_vertices=block)
    V, spent, cpu = len(subject.mesh.vertices), 0.0, 0.0
    weights = {} if p.hdr_weights == "time" else {"read_noise": READ_NOISE, "gain": 1.0 / E_PER_COUNT}
    for s in range(0, V, block):
        e = min(s + block, V)
        offsets, slot, frames, irradiance = raw_samples(subject, leds, s, e, exposures, rng)
        t, c = time.perf_counter(), time.process_time()
        radiance = merge_hdr(frames, exposures, BLACK, SATURATION, **weights)[:, 0, :]        # (S, 3)
        fr = radiance / irradiance[:, None]                                                     # Eq. 8
        keep = np.all(np.isfinite(fr), axis=1)
        vid = np.repeat(np.arange(e - s), np.diff(offsets))
        off = np.zeros(e - s + 1, np.int64)
        np.cumsum(np.bincount(vid[keep], minlength=e - s), out=off[1:])
        store.write_ragged(s, off, slot[keep], fr[keep].astype(np.float32))
        spent += time.perf_counter() - t
        cpu += time.process_time() - c
    return store, spent, cpu


def run_setting(subject: Subject, reference: Subject, p: Preset, folder: Path, seed: int = 0,
                max_uniform_lumitexels: int = 4096) -> dict:
    """One setting end to end (module docstring); times in seconds, errors as medians."""
    folder.mkdir(parents=True, exist_ok=True)
    for old in ("lumitexels.zarr", "pass_normals.zarr"):
        shutil.rmtree(folder / old, ignore_errors=True)
    rng = np.random.default_rng(seed)
    times = {}
    store, times["hdr_and_store_s"], cpu_hdr = build_store(folder / "lumitexels.zarr", subject, p, rng)
    cpu0 = time.process_time()
    t = time.perf_counter()
    counts = store.samples()
    settings = {**stage_settings(p),
                **chunk_settings(counts, max_uniform_lumitexels, first_pass_lobes=p.specular_normals == "mesh")}
    r = map_chunks(store, settings)
    times["chunk_stages_s"] = time.perf_counter() - t
    t = time.perf_counter()
    nrm = face_normals(subject.mesh, r, p.refine_positions)
    times["normals_s"] = time.perf_counter() - t
    t = time.perf_counter()
    r = specular_pass(store, folder, r, nrm, settings, p.specular_normals)
    times["specular_pass_s"] = time.perf_counter() - t
    t = time.perf_counter()
    uniform_fit(r, np.ones(len(r["pool_fs"]), bool))
    select_models(r, subject.truth["labels"], {})
    ok = (r["ts_status"] == FitStatus.FITTED) & (r["ts_rho_s"] <= RHO_S_MAX["ts"])
    rho_f, _ = fill_from_neighbours(nrm["avg"], r["ts_rho_s"], ok)
    m_f, _ = fill_from_neighbours(nrm["avg"], r["ts_shape"], ok, log=True)
    bp = None
    if p.blinn_phong:
        ok_bp = (r["bp_status"] == FitStatus.FITTED) & (r["bp_rho_s"] <= RHO_S_MAX["bp"])
        bp = (fill_from_neighbours(nrm["avg"], r["bp_rho_s"], ok_bp)[0],
              fill_from_neighbours(nrm["avg"], r["bp_shape"], ok_bp, log=True)[0])
    times["uniform_selection_fill_s"] = time.perf_counter() - t
    process_s = float(sum(times.values()))
    process_cpu_s = cpu_hdr + time.process_time() - cpu0
    shutil.rmtree(folder / "lumitexels.zarr", ignore_errors=True)
    shutil.rmtree(folder / "pass_normals.zarr", ignore_errors=True)

    # errors at the reference mesh's vertices, from the nearest vertex of this one
    near = cKDTree(subject.mesh.vertices).query(reference.mesh.vertices)[1]
    tr = reference.truth
    use = r["usable"][near] & np.isfinite(rho_f[near]) & np.isfinite(m_f[near])
    ang = np.degrees(np.arccos(np.clip(np.sum(nrm["corrected"][near] * tr["normals"], 1), -1, 1)))
    idx = near[use]
    errors = {
        "albedo": float(np.nanmedian(np.abs(r["albedo"][idx] / tr["albedo"][use] - 1))),
        "rho_s": float(np.median(np.abs(rho_f[idx] / tr["rho_s"][use] - 1))),
        "m": float(np.median(np.abs(m_f[idx] / tr["m"][use] - 1))),
        "normal_deg": float(np.nanmedian(ang[use])),
        "lobe_ts": float(np.median(lobe_error(tr["normals"][use], tr["rho_s"][use], tr["m"][use],
                                              rho_f[idx], m_f[idx], "torrance_sparrow"))),
    }
    if bp is not None:
        good = use & np.isfinite(bp[0][near]) & np.isfinite(bp[1][near])
        errors["lobe_bp"] = float(np.median(lobe_error(tr["normals"][good], tr["rho_s"][good], tr["m"][good],
                                                       bp[0][near[good]], bp[1][near[good]], "blinn_phong")))
    return {"vertices": len(subject.mesh.vertices), "samples_median": float(np.median(counts)),
            "process_s": process_s, "process_cpu_s": float(process_cpu_s), "seconds": times,
            "capture_s": len(led_subset(p.leds)) * len(p.exposures_us) / FRAME_RATE_HZ,
            "evaluated_fraction": float(use.mean()), "errors": errors}
