"""``dome render compare SESSION``: Fig. 7 on a captured (or simulated) session.

The session's newest processing run gives the face model package
(``derivatives/<run>/face_model``, which must carry its mesh); the
calibration set the session names gives the cameras, the LEDs and the
radiometry; the photograph is the session's bracket of that camera and LED,
HDR-merged and linearised by the set's radiometry
(:meth:`skin_model.radiometry.RadianceModel.radiance`), exactly as processing
reads it before Eq. 8.  Regions come from the package's ``regions.exr`` when it
has one, else from the mesh's per-vertex labels (``vertex_params.npz``'s
``regions``, which is one region ``face`` unless processing was given labels).

Defaults: the camera whose axis points most nearly at the face (the most
frontal), and the session's LED nearest to 25 degrees from that camera seen
from the face (a highlight inside the face, not on the camera axis).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from skin_model.edit.region_map import REGION_MAP_FILE, read_region_map
from skin_model.io.session import Session
from skin_model.model import read_face_model
from skin_model.pipeline.calibration_set import open_calibration
from skin_model.render.compare import FIG7_BRDFS, compare_brdfs, region_texture, write_comparison
from skin_model.render.dome_view import face_centre
from skin_model.render.output import write_render
from skin_model.render.scene import DEFAULT_SUBSURFACE_SAMPLES, scene_for_dome

__all__ = ["latest_package", "photograph", "compare_session", "LED_OFFSET_DEG"]

LED_OFFSET_DEG = 25.0


def latest_package(session_path) -> Path:
    """The newest ``derivatives/<run>/face_model`` of a session; FileNotFoundError says what to run."""
    runs = sorted(p for p in (Path(session_path) / "derivatives").glob("*/face_model") if p.is_dir())
    if not runs:
        raise FileNotFoundError(f"{session_path} has no processed face model (derivatives/*/face_model): "
                                "run `dome process` on it first")
    return runs[-1]


def photograph(session: Session, calib, camera: str, led: int) -> np.ndarray:
    """The HDR-merged, radiometrically linear frame (H, W, 3) of ``camera`` under ``led``; NaN where unusable."""
    frames, exposures_s = session.exposure_stack(camera, led)
    return np.asarray(calib.radiance.radiance(camera, frames, exposures_s), np.float64)


def _default_view(cameras: dict, leds: list, lights, centre: np.ndarray) -> tuple[str, int]:
    def axis_score(cam):
        to_face = centre - cam.center_mm
        return float(cam.R[2] @ (to_face / np.linalg.norm(to_face)))
    cam = max(cameras, key=lambda c: axis_score(cameras[c]))
    cdir = cameras[cam].center_mm - centre
    cdir /= np.linalg.norm(cdir)
    usable = [l for l in leds if l in lights.positions_mm]
    ang = {l: float(np.degrees(np.arccos(np.clip(
        (lights.positions_mm[l] - centre) @ cdir / np.linalg.norm(lights.positions_mm[l] - centre), -1, 1))))
        for l in usable}
    return cam, min(ang, key=lambda l: abs(ang[l] - LED_OFFSET_DEG))


def compare_session(session_path, out, camera: str | None = None, led: int | None = None,
                    samples: int = DEFAULT_SUBSURFACE_SAMPLES, brdfs=FIG7_BRDFS, package=None,
                    regions: np.ndarray | None = None, region_names: dict | None = None) -> dict:
    """Render the session's face model with each of ``brdfs`` against its photograph; write the table.

    Writes into ``out`` (a new or empty folder): ``compare.json``, ``compare.md``,
    ``photo.exr``/``.png`` and ``render_<brdf>.exr``/``.png``.  Returns the JSON document.
    ``package`` (default the newest), ``regions`` (a per-texel label map of the package's
    shape) and ``region_names`` let a caller such as the simulated day's report bring its own.
    """
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise FileExistsError(f"{out} exists and is not empty: a comparison never overwrites; choose another --out")
    session = Session.open(session_path)
    package = Path(package) if package is not None else latest_package(session.path)
    model = read_face_model(package)
    if model.mesh is None:
        raise ValueError(f"{package} has no mesh.npz (a face-model/1 package): process the session again")
    calib = open_calibration(session.path / session.manifest["calibration"]["folder"])
    centre = face_centre(model)
    dc, dl = _default_view({c: calib.cameras[c] for c in session.cameras if c in calib.cameras},
                           session.leds, calib.lights, centre)
    camera = camera or dc
    led = dl if led is None else int(led)
    photo = photograph(session, calib, camera, led)
    scene = scene_for_dome(calib.cameras, calib.lights, camera, led, centre, None, subsurface_samples=int(samples))
    if regions is not None:
        labels, names, source = np.asarray(regions, np.int32), dict(region_names or {}), "the caller"
        if labels.shape != model.shape:
            raise ValueError(f"a region map of {labels.shape} for maps of {model.shape}")
    elif (package / REGION_MAP_FILE).exists():
        labels, names, source = read_region_map(package, model.shape), {}, REGION_MAP_FILE
    else:
        labels, source = region_texture(model.mesh, model.shape[0]), "mesh.npz region"
        names = {0: "face"} if set(np.unique(model.mesh.region)) <= {0} else {}
    result = compare_brdfs(model, scene, photo, labels, names, brdfs)
    out.mkdir(parents=True, exist_ok=True)
    write_render(out / "photo.exr", np.nan_to_num(photo), np.all(np.isfinite(photo), axis=-1))
    for b, r in result["renders"].items():
        write_render(out / f"render_{b}.exr", r.image, r.covered, {"facedome_brdf": b})
    extra = {"session": str(session.path), "package": str(package), "regions_from": source, "led": led,
             "subsurface_samples": int(samples)}
    write_comparison(out, result, extra)
    return {k: v for k, v in result.items() if k != "renders"} | extra
