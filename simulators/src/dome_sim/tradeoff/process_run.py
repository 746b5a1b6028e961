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
   stages of ``dome process`` after its lumitexel stage, run by the function
   it runs them with (:func:`skin_model.pipeline.face_stage.process_face`)
   (texture maps are not written: their cost does not depend on these knobs);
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
from skin_model.hdr import merge_hdr
from skin_model.pipeline.chunks import LumitexelStore
from skin_model.pipeline.face_stage import FaceSettings, process_face
from skin_model.pipeline.presets import Preset, stage_settings
from skin_model.pipeline.results import FaceResult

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


def run_stages(subject: Subject, store: LumitexelStore, p: Preset, folder: Path,
               max_uniform_lumitexels: int) -> tuple[FaceResult, dict]:
    """Stages 3-4 of ``dome process`` as it runs them (:func:`process_face`) with the preset's settings;
    returns the face's results and the wall seconds of each stage."""
    settings = FaceSettings(max_uniform_lumitexels=max_uniform_lumitexels, refine=p.refine_positions,
                            specular_normals=p.specular_normals, stage=stage_settings(p))
    t = time.perf_counter()
    face = process_face(subject.mesh, store, folder, subject.truth["labels"], {}, settings, progress=lambda s: None)
    wall = time.perf_counter() - t
    stage = face.timings.as_dict()
    times = {"chunk_stages_s": wall - sum(stage[k] for k in ("normals_s", "specular_pass_s", "brdf_s")),
             "normals_s": stage["normals_s"], "specular_pass_s": stage["specular_pass_s"],
             "uniform_selection_fill_s": stage["brdf_s"]}
    return face, times


def setting_errors(face: FaceResult, subject: Subject, reference: Subject, blinn_phong: bool) -> tuple[dict, float]:
    """Errors at the reference mesh's vertices, from the nearest vertex of this one (module docstring, 4);
    and the fraction of reference vertices evaluated."""
    near = cKDTree(subject.mesh.vertices).query(reference.mesh.vertices)[1]
    tr = reference.truth
    rho_f, m_f = face.ts.rho_s, face.ts.shape
    use = face.vertices.usable[near] & np.isfinite(rho_f[near]) & np.isfinite(m_f[near])
    ang = np.degrees(np.arccos(np.clip(np.sum(face.normals.corrected[near] * tr["normals"], 1), -1, 1)))
    idx = near[use]
    errors = {
        "albedo": float(np.nanmedian(np.abs(face.lobes.albedo[idx] / tr["albedo"][use] - 1))),
        "rho_s": float(np.median(np.abs(rho_f[idx] / tr["rho_s"][use] - 1))),
        "m": float(np.median(np.abs(m_f[idx] / tr["m"][use] - 1))),
        "normal_deg": float(np.nanmedian(ang[use])),
        "lobe_ts": float(np.median(lobe_error(tr["normals"][use], tr["rho_s"][use], tr["m"][use],
                                              rho_f[idx], m_f[idx], "torrance_sparrow"))),
    }
    if blinn_phong:
        bp = face.bp
        good = use & np.isfinite(bp.rho_s[near]) & np.isfinite(bp.shape[near])
        errors["lobe_bp"] = float(np.median(lobe_error(tr["normals"][good], tr["rho_s"][good], tr["m"][good],
                                                       bp.rho_s[near[good]], bp.shape[near[good]], "blinn_phong")))
    return errors, float(use.mean())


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
    counts = store.samples()
    face, stage_times = run_stages(subject, store, p, folder, max_uniform_lumitexels)
    times.update(stage_times)
    process_s = float(sum(times.values()))
    process_cpu_s = cpu_hdr + time.process_time() - cpu0
    shutil.rmtree(folder / "lumitexels.zarr", ignore_errors=True)
    shutil.rmtree(folder / "pass_normals.zarr", ignore_errors=True)
    errors, evaluated = setting_errors(face, subject, reference, p.blinn_phong)
    return {"vertices": len(subject.mesh.vertices), "samples_median": float(np.median(counts)),
            "process_s": process_s, "process_cpu_s": float(process_cpu_s), "seconds": times,
            "capture_s": len(led_subset(p.leds)) * len(p.exposures_us) / FRAME_RATE_HZ,
            "evaluated_fraction": evaluated, "errors": errors}
