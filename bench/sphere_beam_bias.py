"""The sphere's albedo bias with and without the LEDs' beams on the capture scene.

    uv run --frozen python bench/sphere_beam_bias.py STORE --size-px 240 --n-leds 38 [--isotropic]

``STORE`` holds a calibration set of the simulated rig of those options
(``dome demo --scene sphere --size-px 240 --n-leds 38 --out DIR`` leaves one
in ``DIR/store``; ``dome calibrate daily --sim`` too).  The sphere capture
scene (``dome_sim.render.scenes.SphereSubject``) is exposed by the simulated
dome's own cameras (:class:`dome_sim.camera.SimCamera`, the ``full`` sensor
the demo's capture uses, noise on) at the demo's exposures, written into a
session of that store by the host's writer, given the scanner's mesh, and
processed by ``dome process``; the median albedo is compared with the
sphere's truth.  ``--isotropic`` lights the sphere as the analytic scenes were
lit before they had the LEDs' beams (``beam_spread`` left out of its effects):
the calibration set, measured with the beams, is then the wrong one for it,
which is the bias this measures.  Only the controller's trigger path of
``dome capture run`` is left out (a loaded machine loses its heartbeats), so
each frame gets exactly its planned exposure.  The last line is a JSON object.
"""

from __future__ import annotations

import json
import zlib
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from dome_host.cli import main as dome
from dome_host.session.manifest import session_manifest
from dome_host.session.plan import CapturePlan
from dome_host.store.session_store import new_session, record_scan
from dome_sim.camera import SimCamera
from dome_sim.demo.day import DemoSettings
from dome_sim.render.radiance import RadianceCache
from dome_sim.render.scenes import SphereSubject
from dome_sim.sensor import SensorModel
from dome_sim.sim_rig import paper_sim_rig, sensor_effects
from skin_model.geometry.mesh import Mesh, write_obj

from led_radiance_truth import newest_set, rig_arguments    # bench/, beside this script

IDENTITY = SimpleNamespace(protocol_version=1, tick_hz=1_000_000, reset_cause="power_on", schema_hash=0)


def capture(store: Path, rig, scene, calibration: Path, subject: str) -> Path:
    """A session of ``scene`` on ``rig``: every LED at the demo's exposures, every camera, and the scan."""
    cache = RadianceCache(scene, rig)
    rng = np.random.default_rng(rig.seed)
    cams = {s.name: SimCamera(s, cache, np.random.default_rng(rng.integers(1 << 63)), noise=True,
                              sensor=SensorModel.from_camera(s, seed=rig.seed, **sensor_effects("full")))
            for s in rig.cameras}
    plan = CapturePlan(leds=tuple(l.channel for l in rig.leds), exposures_us=DemoSettings().exposures_us,
                       trigger_lines={s.name: s.trigger_line for s in rig.cameras})
    infos = {n: c.info for n, c in cams.items()}
    ref = {"uid": calibration.name, "folder": str(Path("..") / ".." / calibration.relative_to(store))}
    writer = new_session(store, subject, session_manifest(plan, infos, IDENTITY, ref),
                         {n: (i.height, i.width, i.channels) for n, i in infos.items()}, len(plan.meanings()))
    for m in plan.meanings():
        for name, cam in cams.items():
            frame = cam.expose(((m.led, m.exposure_us * 1e-6),), m.exposure_us * 1e-6)
            writer.write_frame(name, m.index, frame, {
                "pass": 0, "led": m.led, "exposure_index": m.exposure_index, "exposure_us": m.exposure_us,
                "status": "ok", "crc32": zlib.crc32(np.ascontiguousarray(frame, "<u2").tobytes())})
    writer.close(status="complete")
    (writer.path / "scan").mkdir()
    write_obj(writer.path / "scan" / "mesh.obj", Mesh(*scene.scanner_mesh()))
    record_scan(writer.path, "scan/mesh.obj")
    return writer.path


def main() -> None:
    ap = rig_arguments(__doc__)
    ap.add_argument("--isotropic", action="store_true", help="light the sphere without the beams (as before)")
    args = ap.parse_args()
    scene = SphereSubject()
    if args.isotropic:
        scene.effects = tuple(e for e in scene.effects if e != "beam_spread")
    rig = paper_sim_rig(args.seed, args.size_px, args.n_leds)
    session = capture(args.store, rig, scene, newest_set(args.store), "ISO" if args.isotropic else "BEAM")
    code = dome(["process", str(session)])
    if code:
        raise SystemExit(code)
    [out] = sorted((session / "derivatives").glob("skin_model-*"))
    summary = json.loads((out / "summary.json").read_text())
    bias = np.asarray(summary["albedo_median"]) / np.asarray(scene.albedo) - 1
    result = {"session": str(session), "lit": "isotropic" if args.isotropic else "beams",
              "albedo_median": summary["albedo_median"], "albedo_bias": bias.round(4).tolist(),
              "rho_s": summary.get("uniform_torrance_sparrow", {}).get("rho_s"),
              "m": summary.get("uniform_torrance_sparrow", {}).get("m")}
    print(f"sphere lit with {result['lit']}: median albedo {np.round(summary['albedo_median'], 4).tolist()} "
          f"against {list(scene.albedo)}: bias {np.round(100 * bias, 2).tolist()} %")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
