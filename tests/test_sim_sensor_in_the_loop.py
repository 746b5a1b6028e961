"""The richer sensor model inside the trace-driven dome: Bayer raw frames through the real capture path.

Every stored frame must be exactly the raw mosaic the sensor model makes of
its own step (the step's LED for the trigger width the controller reported),
with the three LEDs' mosaics told apart, so a frame stored under the wrong
step, or altered on its way into the store, fails.
"""

import numpy as np
import pytest

from dome_formats.ledger import read_ledger
from dome_host.session.capture import run_capture
from dome_host.session.manifest import session_manifest
from dome_host.session.plan import CapturePlan
from dome_host.store.session_store import new_session
from dome_sim.dome import SimulatedDome
from dome_sim.render.scenes import FluorilonTarget
from dome_sim.rig import demo_rig

pytestmark = pytest.mark.slow


def test_bayer_vignetted_frames_come_through_firmware_capture_and_store(tmp_path):
    rig = demo_rig(n_leds=3, n_cameras=2, size_px=48)
    effects = {"bayer": True, "demosaic": False, "noise": False, "vignetting": True, "nonlinear": True}
    with SimulatedDome(rig, FluorilonTarget(), tmp_path / "rig", sensor_effects=effects) as dome:
        infos = {n: c.info for n, c in dome.cameras.items()}
        assert all(i.channels == 1 for i in infos.values())        # a raw mosaic, one value per pixel
        plan = CapturePlan(leds=(0, 1, 2), exposures_us=(4000,), trigger_lines=dome.trigger_lines)
        writer = new_session(tmp_path / "store", "S0002", session_manifest(plan, infos, dome.identity, {}),
                             {n: (i.height, i.width) for n, i in infos.items()}, 3)
        result = run_capture(dome.link, dome.cameras, plan, writer)
        writer.close()
        ok = [e for e in read_ledger(writer.path).frame_events() if e["status"] == "ok"]
        tick_hz = dome.identity.tick_hz
        rendered = {}
        for e in ok:
            width_s = (e["mcu_end_tick"] - e["mcu_start_tick"]) / tick_hz
            rendered[(e["camera"], e["step"])] = dome.cameras[e["camera"]].expose([(e["led"], width_s)], width_s)
        cam = dome.cameras["cam00"]
        vignetted = cam.expose([(0, 0.004)], 0.004).astype(float)
        cam.sensor, cam._vignette = cam.sensor.with_effects(vignetting=False), None
        flat = cam.expose([(0, 0.004)], 0.004).astype(float)
    assert not result.missing
    import zarr
    group = zarr.open_group(str(writer.path / "raw.zarr"), mode="r")
    assert len(ok) == 2 * 3
    for (name, step), expected in rendered.items():
        # noise off: the sensor model is deterministic, so the stored mosaic is exactly its own step's
        assert np.array_equal(group[name][step], expected), (name, step)
    for name in infos:
        mosaics = {rendered[(name, step)].tobytes() for step in range(3)}
        assert len(mosaics) == 3, f"{name}'s three LEDs give the same mosaic: a wrong match could pass"
    raw = group["cam00"][0].astype(float)
    assert raw.shape == (48, 48)
    # RGGB: the red and blue sites of a warm-white lit grey target differ (crosstalk keeps them close)
    r, b = raw[0::2, 0::2], raw[1::2, 1::2]
    assert r.mean() != b.mean()
    # vignetting darkens the corners against the centre, beyond the light's own falloff
    def corner_to_centre(img):
        return (img[:6, :6].mean() - 64) / (img[20:28, 20:28].mean() - 64)
    assert corner_to_centre(vignetted) < 0.95 * corner_to_centre(flat)
