"""A simulated day at the dome: calibrate, capture a subject, process, report.

Every step goes through the same code a real day uses: the native controller
firmware over a pseudo-terminal, the host's capture engine and session store,
the calibration and processing packages.  Only the dome itself (LEDs,
cameras, subject) is simulated.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dome_calibration.fiber_head import calibrate_head
from dome_calibration.lights import fit_lights
from dome_calibration.store import write_calibration
from dome_calibration.targets import PlanarTarget
from dome_host.session.fiber_site import FIBER_CALIBRATION_FILE, measure_with
from dome_host.errors import CameraError
from dome_host.session.capture import run_capture
from dome_host.session.manifest import session_manifest
from dome_host.session.plan import CapturePlan
from dome_host.store.session_store import new_session, record_scan
from skin_model.geometry.camera import PinholeCamera
from skin_model.geometry.mesh import Mesh, write_obj
from skin_model.hdr import merge_hdr
from skin_model.io.session import Session
from skin_model.model.assemble import write_face_model_package
from skin_model.pipeline.process import process_session
from skin_model.pipeline.subsurface import subsurface_stage
from skin_model.radiometry import RADIOMETRY_FILE, CameraRadiometry, RadiometrySet
from dome_sim.demo.report import write_report
from dome_sim.rigs import provide
from dome_sim.sensor_head.reference import SimReferenceHead
from dome_sim.render.scenes import FluorilonTarget, SphereSubject

SUBJECT_ID = "S0001"        # pseudonymous: the simulated sphere has no name
FIBER_SITES = ("forehead", "cheek", "chin")


@dataclass
class DemoSettings:
    n_leds: int = 24
    n_cameras: int = 3
    size_px: int = 160
    exposures_us: tuple[int, int] = (4_000, 24_000)
    seed: int = 7
    mesh_subdivisions: int = 5


@dataclass
class Progress:
    total: int
    t0: float = field(default_factory=time.monotonic)
    step: int = 0

    def stage(self, text: str) -> None:
        self.step += 1
        print(f"[{self.step}/{self.total}] {text}  ({time.monotonic() - self.t0:.1f} s)", flush=True)

    @staticmethod
    def bar(done: int, total: int) -> None:
        """A progress bar on a terminal; quarter-way lines in a log."""
        width = 30
        fill = int(width * done / max(total, 1))
        line = f"      [{'#' * fill}{'.' * (width - fill)}] {done}/{total} frames"
        if sys.stdout.isatty():
            print("\r" + line, end="\n" if done >= total else "", flush=True)
        elif done == total or (4 * done) // total != (4 * (done - 1)) // total:
            print(line, flush=True)


def _capture(dome, store: Path, subject: str, plan: CapturePlan, calibration: dict, purpose: str):
    infos = {name: cam.info for name, cam in dome.cameras.items()}
    manifest = session_manifest(plan, infos, dome.identity, calibration, operator="demo", purpose=purpose)
    shapes = {name: (i.height, i.width, i.channels) for name, i in infos.items()}
    writer = new_session(store, subject, manifest, shapes, len(plan.meanings()))
    try:
        result = run_capture(dome.link, dome.cameras, plan, writer, progress=Progress.bar)
    except BaseException:
        writer.close(status="incomplete")
        raise
    writer.close(status="complete" if not result.missing else "incomplete",
                 capture={"frames": result.frames_written, "missing": len(result.missing),
                          "passes": result.passes, "wall_s": result.wall_s})
    if result.missing:
        by_camera: dict = {}
        for cam, _ in result.missing:
            by_camera[cam] = by_camera.get(cam, 0) + 1
        worst = ", ".join(f"{cam} ({n} frames)" for cam, n in sorted(by_camera.items()))
        raise CameraError(
            f"after {result.passes} passes these cameras still miss frames: {worst}; "
            f"the {result.frames_written} frames that arrived are kept in {writer.path}",
            hint="check the camera's cable and its trigger line, then run the capture again")
    return writer.path, result


def _calibrate(handle, rig, store: Path, settings: DemoSettings, prog: Progress) -> Path:
    dome = handle.dome
    leds = tuple(l.channel for l in rig.leds)
    plan = CapturePlan(leds=leds, exposures_us=settings.exposures_us, trigger_lines=dome.trigger_lines)
    dome.set_scene(FluorilonTarget())
    path, _ = _capture(dome, store, "fluorilon", plan, {"folder": None}, purpose="calibration")
    session = Session.open(path)
    cams_doc = rig.cameras_json()
    cams = {c["name"]: PinholeCamera.from_json(c) for c in cams_doc["cameras"]}
    levels = {c["name"]: (c["black_level"], c["saturation"]) for c in cams_doc["cameras"]}
    hdr = {}
    for cam in session.cameras:
        for led in leds:
            frames, exposures_s = session.exposure_stack(cam, led)
            hdr[(cam, led)] = merge_hdr(frames, exposures_s, *levels[cam])
    positions = {l.channel: np.asarray(l.position_mm) for l in rig.leds}
    lights, report = fit_lights(hdr, cams, positions, PlanarTarget(), reference_camera=rig.cameras[0].name)
    # the fiber head on its references: cap (darks), flat, two phantoms of certified optics
    fiber_cal, _ = calibrate_head(SimReferenceHead(handle.fiber_sim))
    # the demo's simulated cameras are ideal linear sensors: their radiometry is declared, not fitted
    radiometry = RadiometrySet({c.name: CameraRadiometry.linear(c.black_level, c.saturation, (c.height, c.width),
                                                                c.bit_depth) for c in rig.cameras},
                               {}, rig.cameras[0].name, "declared: the demo's cameras are linear sensors")
    folder = write_calibration(store, lights, cams_doc,
                               {"led_residual_rms": report.residual_rms, "flagged": report.flagged,
                                "source_session": str(path), "fiber": fiber_cal.to_json()},
                               extra={"fiber-sensor.json": fiber_cal.sensor_json(),
                                      RADIOMETRY_FILE: radiometry.to_json()})
    worst = max(report.residual_rms.values())
    print(f"      {len(lights.intensity)} LEDs fitted, worst cross-camera residual {worst:.2%}; "
          f"{len(report.flagged)} flagged", flush=True)
    return folder


def _measure_fiber_sites(handle, session_path: Path, calib_folder: Path) -> dict:
    results, media = {}, {}
    for site in FIBER_SITES:
        media[site] = handle.place_fiber_head(site)
        results[site] = measure_with(handle, session_path, site, calib_folder / FIBER_CALIBRATION_FILE,
                                     progress=lambda text: print("    " + text, flush=True))
    return media


def run_day(out: Path, settings: DemoSettings | None = None, camera_faults: dict | None = None) -> Path:
    settings = settings or DemoSettings()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    store = out / "store"
    prog = Progress(total=8)
    subject = SphereSubject()
    options = {"n_leds": settings.n_leds, "n_cameras": settings.n_cameras, "size_px": settings.size_px,
               "seed": settings.seed, "scene": "fluorilon", "workdir": str(out / "rig"),
               "faults": camera_faults}
    prog.stage(f"starting the simulated dome: native controller, {settings.n_cameras} cameras, "
               f"{settings.n_leds} LEDs, fiber sensor head")
    with provide(options) as handle:
        dome, rig = handle.dome, handle.rig
        prog.stage("daily calibration: Fluorilon target under every LED, fiber head on its references")
        calib_folder = _calibrate(handle, rig, store, settings, prog)
        prog.stage(f"capturing subject {SUBJECT_ID}: {len(rig.leds)} LEDs x "
                   f"{len(settings.exposures_us)} exposures x {len(rig.cameras)} cameras")
        dome.set_scene(subject)
        plan = CapturePlan(leds=tuple(l.channel for l in rig.leds), exposures_us=settings.exposures_us,
                           trigger_lines=dome.trigger_lines)
        rel_calib = Path("..") / ".." / calib_folder.relative_to(store)
        session_path, result = _capture(dome, store, SUBJECT_ID, plan,
                                        {"folder": str(rel_calib), "uid": calib_folder.name},
                                        purpose="subject")
        print(f"      {result.frames_written} frames stored, {len(result.missing)} missing, "
              f"{result.passes} pass(es), {result.wall_s:.1f} s", flush=True)
        prog.stage(f"fiber sensor at {', '.join(FIBER_SITES)}: suction by the controller's pump loop, "
                   f"23 brackets each")
        fiber_media = _measure_fiber_sites(handle, session_path, calib_folder)
    (session_path / "scan").mkdir()
    write_obj(session_path / "scan" / "mesh.obj", Mesh(*subject.scanner_mesh(settings.mesh_subdivisions)))
    record_scan(session_path, "scan/mesh.obj")
    (session_path / "truth").mkdir()
    (session_path / "truth" / "ground_truth.json").write_text(json.dumps(
        {"subject": subject.truth(), "rig": rig.truth_json(), "fiber_skin": {site: _media_truth(m) for site, m in fiber_media.items()}},
        indent=2, default=float))
    prog.stage("processing: HDR, lumitexels, albedo (Eq. 9), Torrance-Sparrow fit (Eq. 12-14)")
    summary = process_session(session_path, progress=lambda s: print("    " + s, flush=True))
    derivatives = Path(summary["output"])
    prog.stage("subsurface: sigma_tr per site, Eq. 16 inverted at sigma_tr_avg, face model package")
    subsurface = subsurface_stage(session_path, np.asarray(summary["albedo_median"]))
    (derivatives / "subsurface.json").write_text(json.dumps(subsurface, indent=2))
    package = write_face_model_package(derivatives, subsurface)
    print(f"      face model package: {package}", flush=True)
    print(f"      sigma_a {np.round(subsurface['sigma_a'], 4).tolist()} mm^-1, sigma_s' "
          f"{np.round(subsurface['sigma_s_prime'], 3).tolist()} mm^-1 (alpha_avg "
          f"{np.round(subsurface['alpha_avg'], 3).tolist()})", flush=True)
    prog.stage("writing the report")
    report = write_report(out / "report.html", session_path, derivatives, subject, rig)
    prog.stage(f"done: report at {report}")
    return report


def _media_truth(media) -> dict:
    return {k: np.asarray(v).tolist() for k, v in vars(media).items()
            if isinstance(v, (np.ndarray, float, int, tuple, list))}
