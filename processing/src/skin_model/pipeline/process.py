"""``dome process SESSION``: from a stored session to albedo and BRDF parameters.

Stages (each a function with arrays in and arrays out, Weyrich 2006 Section 5):
HDR merge and lumitexels (Eq. 8) -> diffuse albedo, the stable minimum of
Eq. 9 -> specular residual of Eq. 10, converted to grey -> per-vertex and
spatially uniform Torrance-Sparrow fits of Eq. 14.  Results go to
``derivatives/skin_model-<version>/`` of the session, a new folder every run:
an earlier result is never overwritten.
"""

from __future__ import annotations

import datetime as _dt
import json
import time
from pathlib import Path

import numpy as np

from skin_model.albedo import diffuse_albedo
from skin_model.brdf.fresnel import fresnel_transmittance
from skin_model.fit import fit_brdf, fit_brdf_uniform
from skin_model.geometry.mesh import read_obj
from skin_model.io.calibration import LightCalibration, read_camera_levels, read_cameras
from skin_model.io.session import Session, SessionDataError
from skin_model.pipeline.lumitexels import build_lumitexels

PIPELINE = "skin_model-0.1"
ETA_SKIN = 1.38
MIN_SAMPLES = 8     # fewer than this and a lumitexel's albedo minimum is not "stable"
# Eq. 9's stable minimum discards the k smallest ratios.  k is a fraction of the
# lumitexel size, not a constant: discarding 5 of 30 samples (the demo dome) would
# pick a ratio that already carries specular light, while 1% of ~900 samples
# (the paper's dome) still rejects the few outliers a lumitexel has.
ALBEDO_DISCARD_FRACTION = 0.01


def specular_grey(lt, albedo: np.ndarray, eta: float = ETA_SKIN) -> np.ndarray:
    """Eq. 10 then grey: f_s = f_r - alpha/pi Ft(wi) Ft(wo), averaged over colour channels.

    Highlights on skin are the colour of the light (white here), so the grey
    average of the three channels' residuals is the specular sample with
    a third of the noise variance (Section 5.3).
    """
    n = lt.normals[:, None, :]
    cos_i = np.sum(n * lt.wi, axis=-1)
    cos_o = np.sum(n * lt.wo, axis=-1)
    ft = fresnel_transmittance(cos_i, eta) * fresnel_transmittance(cos_o, eta)
    fs = lt.fr - albedo[:, None, :] / np.pi * ft[..., None]
    return np.mean(fs, axis=-1)


def process_session(session_path, out: Path | None = None, progress=print) -> dict:
    """Run every stage on one session; returns the summary it also writes."""
    t_start = time.perf_counter()
    session = Session.open(session_path)
    man = session.manifest
    missing = session.missing()
    if missing:
        raise SessionDataError(
            f"the session is missing {len(missing)} frames (first: camera {missing[0][0]}, "
            f"step {missing[0][1]}); nothing was processed")
    try:
        calib = session.path / man["calibration"]["folder"]
        scan = session.path / man["scan"]
    except KeyError as exc:
        raise SessionDataError(f"session.json has no {exc.args[0]} entry") from exc
    cameras = read_cameras(calib / "cameras.json")
    levels = read_camera_levels(calib / "cameras.json")
    lights = LightCalibration.read(calib / "lights.json")
    mesh = read_obj(scan)
    timings = {}

    t = time.perf_counter()
    progress(f"  lumitexels: {len(mesh.vertices)} vertices x {len(session.cameras)} cameras x "
             f"{len(session.leds)} LEDs")
    lt = build_lumitexels(session, cameras, levels, lights, mesh)
    timings["lumitexels_s"] = time.perf_counter() - t
    counts = lt.samples_per_vertex
    usable = counts >= MIN_SAMPLES

    t = time.perf_counter()
    albedo = np.full((len(mesh.vertices), 3), np.nan)
    k_discard = max(1, int(ALBEDO_DISCARD_FRACTION * np.median(counts[usable]))) if usable.any() else 1
    albedo[usable] = diffuse_albedo(lt.normals[usable], lt.wi[usable], lt.wo[usable], lt.fr[usable],
                                    eta=ETA_SKIN, k_discard=k_discard)
    timings["albedo_s"] = time.perf_counter() - t
    progress(f"  albedo: {usable.sum()} of {len(usable)} vertices have >= {MIN_SAMPLES} samples")

    t = time.perf_counter()
    fs = specular_grey(lt, np.where(usable[:, None], albedo, 0.0))
    per_vertex = fit_brdf(lt.normals[usable], lt.wi[usable], lt.wo[usable], fs[usable])
    uniform = fit_brdf_uniform(lt.normals[usable], lt.wi[usable], lt.wo[usable], fs[usable])
    timings["brdf_s"] = time.perf_counter() - t
    status = np.asarray(per_vertex.status)
    fitted = status == 0
    progress(f"  BRDF: {fitted.sum()} lumitexels fitted per vertex; uniform rho_s={uniform.rho_s:.4f} "
             f"m={uniform.m:.4f}")

    folder = out or session.path / "derivatives" / (
        f"{PIPELINE}-{_dt.datetime.now(_dt.timezone.utc):%Y%m%dT%H%M%S%fZ}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=False)
    rho_v = np.full(len(usable), np.nan)
    m_v = np.full(len(usable), np.nan)
    st_v = np.full(len(usable), -1)
    rho_v[usable], m_v[usable], st_v[usable] = per_vertex.rho_s, per_vertex.m, status
    np.savez_compressed(folder / "vertex_params.npz", albedo=albedo, rho_s=rho_v, m=m_v,
                        status=st_v, samples=counts, vertices=mesh.vertices, normals=lt.normals)
    summary = {
        "pipeline": PIPELINE, "session": man.get("uid"), "vertices": int(len(usable)),
        "usable_vertices": int(usable.sum()),
        "samples_per_vertex_median": float(np.median(counts[usable])) if usable.any() else 0.0,
        "albedo_median": np.nanmedian(albedo[usable], axis=0).tolist() if usable.any() else None,
        "uniform_torrance_sparrow": {"rho_s": float(uniform.rho_s), "m": float(uniform.m),
                                     "rms": float(uniform.rms)},
        "per_vertex_fitted": int(fitted.sum()),
        "per_vertex_median": {"rho_s": float(np.median(per_vertex.rho_s[fitted])) if fitted.any() else None,
                              "m": float(np.median(per_vertex.m[fitted])) if fitted.any() else None},
        "hdr_unusable_fraction": float(np.mean(list(lt.hdr_unusable.values()))),
        "timings_s": {**timings, "total_s": time.perf_counter() - t_start},
        "output": str(folder),
    }
    (folder / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary
