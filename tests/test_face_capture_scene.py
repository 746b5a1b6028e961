"""The head as a capture scene: the trace-fed cameras of the simulated rig capture a face.

On the one simulated rig (the paper's dome, here at 150 LEDs but a tiny frame
and a handful of the LEDs lit, to stay fast), ``CaptureJob`` captures the
simulators' head through the native firmware: every stored frame must be
what an independent rendering of the head under the LED that the ledger
names, posed as the head's motion puts it at the step's time in the plan
(step x the frame period asked for), exposed for the ledger's trigger width, gives through the
calibration rig's sensor model; the truth and the scanner's mesh are beside
the session, and the ledger's scan note names the scan.
"""

from __future__ import annotations

import datetime as dt
import json

import numpy as np
import pytest
import zarr

from dome_host.catalog import Catalog
from dome_host.session.job import CaptureJob, CaptureRequest
from dome_host.store.session_store import read_ledger
from dome_formats.ledger import read_ledger as read_ledger_of
from dome_sim.leds import LedModel
from dome_sim.render.face_scene import CAPTURE_EFFECTS, FaceScene
from dome_sim.render.mesh_renderer import MeshRenderer
from dome_sim.rigs import provide
from dome_sim.sensor import SensorModel
from dome_sim.sim_rig import SIM_RIG, paper_sim_rig
from skin_model.geometry.ply import read_mesh

pytestmark = pytest.mark.slow

SIZE_PX, LEDS, SEED = 40, (0, 37, 74, 111, 149), SIM_RIG["seed"]
PERIOD_US = 50_000


def test_a_face_is_captured_under_the_leds_the_trace_lit(tmp_path):
    store = tmp_path / "store"
    Catalog(store).add_calibration("cal", dt.datetime.now(dt.timezone.utc).isoformat(), 24.0, "calibration/x")
    options = {"size_px": SIZE_PX, "noise": False, "workdir": str(tmp_path / "rig")}
    with provide(options) as handle:
        assert len(handle.cameras) == 16 and len(handle.led_channels) == 150
        summary = CaptureJob(store, CaptureRequest(subject="S0011", leds=LEDS, exposures_us=(3_000, 12_000),
                                                   frame_period_us=PERIOD_US)).run(handle)
    assert summary["status"] == "complete" and summary["frames"] == 16 * 2 * len(LEDS), summary
    [session] = list(store.glob("sub-S0011/ses-*"))
    truth = json.loads((session / "truth" / "ground_truth.json").read_text())
    assert truth["subject"]["kind"] == "face" and set(truth["subject"]["render_effects"]) == set(CAPTURE_EFFECTS)
    assert len(truth["rig"]["leds"]) == 150 and len(truth["rig"]["cameras"]) == 16
    for name in ("mesh.npz", "vertex_truth.npz", "maps.npz", "subject.json"):
        assert (session / "truth" / "face" / name).exists(), name
    scan_note = read_ledger_of(session).scan()       # the scan note the capture appended
    assert scan_note is not None, "the capture recorded no scan"
    scan = read_mesh(session / scan_note)
    # the scanner's mesh, defects and all: not the clean mesh the cameras saw
    clean = np.load(session / "truth" / "face" / "mesh.npz")
    assert len(scan.faces) == len(clean["scan_faces"]) != len(clean["faces"])

    # an independent rendering of the same head, exposed by the same sensor model
    rig = paper_sim_rig(size_px=SIZE_PX)
    renderer = MeshRenderer(FaceScene(seed=SEED).face.mesh, rig, LedModel.from_rig(rig, rig.seed), CAPTURE_EFFECTS)
    sensors = [SensorModel.from_camera(c, seed=rig.seed, demosaic=True, noise=False) for c in rig.cameras]
    raw = zarr.open_group(str(session / "raw.zarr"), mode="r")
    ok = [e for e in read_ledger(session) if e["status"] == "ok"]
    lit_pixels = []
    for ci, cam in enumerate(rig.cameras[::5]):
        ci *= 5
        frames = raw[cam.name][:]
        for e in (e for e in ok if e["camera"] == cam.name):
            width_s = (e["mcu_end_tick"] - e["mcu_start_tick"]) / 1e6
            expected = sensors[ci].expose(renderer.render(ci, e["led"], e["step"] * PERIOD_US * 1e-6), width_s)
            got = frames[e["step"]].astype(int)
            # the LED is lit for the whole trigger (the firmware's settle precedes it), so
            # only the float rounding of dose / width can move a count, by at most 1 DN
            assert np.max(np.abs(got - expected.astype(int))) <= 1, (cam.name, e["step"])
            lit_pixels.append(np.mean(got > cam.black_level + 20))
    # the head is in every view under every LED (a grazing LED and the short exposure light
    # little of it), and fills a good part of a typical view
    assert min(lit_pixels) > 0.005 and np.median(lit_pixels) > 0.05
