"""The Aravis backend against real GigE Vision devices on loopback.

``arv-fake-gv-camera-0.8`` is a GigE Vision device speaking GVCP/GVSP; the
in-process ``Aravis.GvFakeCamera`` is the same device in a thread, with a
faster trigger poll.  Discovery broadcasts on every interface, so everything
runs in a private network namespace (see ``netns.py``): this file re-executes
itself there once (``--inner``), runs every scenario, prints one JSON line,
and the tests below check it.  The fake's pixel values are not radiometric:
only metadata, shapes and the transport are checked here.
"""

from __future__ import annotations

import importlib.util
import json
import pathlib
import sys
import time

import pytest

HERE = pathlib.Path(__file__).resolve().parent
FAKE = "arv-fake-gv-camera-0.8"
N_CAMERAS = 16
N_EVENTS = 6                   # software triggers per camera: the fake polls at 25 Hz, ~40 ms each
N_WRAP_EVENTS = 160            # the fake's block ids start at 65401: this crosses 65535 -> 1


def _netns():
    spec = importlib.util.spec_from_file_location("dome_tests_netns", HERE / "netns.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# -- inside the namespace -------------------------------------------------------------------

def _collect(cameras: dict, n_events: int, timeout_s: float = 3.0) -> dict:
    """Fire ``n_events`` software triggers on every camera, one frame each before the next."""
    got = {name: [] for name in cameras}
    for _ in range(n_events):
        for cam in cameras.values():
            cam.software_trigger()
        for name, cam in cameras.items():
            frame = cam.get_frame(timeout_s)
            if frame is not None:
                got[name].append({"id": frame.frame_id, "tick": frame.device_tick,
                                  "exposure_us": frame.exposure_us, "status": frame.status.value,
                                  "shape": list(frame.data.shape), "dtype": str(frame.data.dtype),
                                  "raw_id": frame.meta.get("raw_frame_id"),
                                  "system_ns": frame.meta.get("system_timestamp_ns"),
                                  "bayer": frame.meta.get("bayer_pattern", ""),
                                  "buffer_status": frame.meta.get("buffer_status"),
                                  "reason": frame.meta.get("reason")})
    return got


def _inner() -> dict:
    from dome_host.devices.aravis import AravisCamera, AravisSettings, _aravis
    from dome_host.devices.camera import TriggerInfo, TriggerMode
    from dome_host.errors import CameraError

    netns = _netns()
    out: dict = {}
    roi = AravisSettings(pixel_format="Mono16", roi_px=(0, 0, 64, 48))
    addresses = [f"127.0.0.{i + 2}" for i in range(N_CAMERAS)]
    for i, address in enumerate(addresses):
        netns.spawn_tied([FAKE, "-i", address, "-s", f"DOME{i:02d}"])
    lossy_address = "127.0.0.30"
    netns.spawn_tied([FAKE, "-i", lossy_address, "-s", "LOSSY", "-r", "300"])
    unbound = netns.wait_udp_bound([(a, 3956) for a in [*addresses, lossy_address]], timeout_s=10)
    assert not unbound, f"fake cameras did not start: {unbound}"

    t0 = time.monotonic()
    cams = {f"cam{i:02d}": AravisCamera.open(f"cam{i:02d}", address=a, serial=f"DOME{i:02d}",
                                             settings=roi) for i, a in enumerate(addresses)}
    out["open_s"] = time.monotonic() - t0
    out["infos"] = {n: c.info.__dict__ for n, c in cams.items()}
    exposures = tuple(1000 * (k + 1) for k in range(N_EVENTS))
    t0 = time.monotonic()
    for cam in cams.values():
        cam.arm(TriggerInfo(number_of_events=N_EVENTS, mode=TriggerMode.SOFTWARE, exposure_us=exposures))
    out["sixteen"] = _collect(cams, N_EVENTS)
    out["sixteen_s"] = time.monotonic() - t0
    out["planned_us"] = list(exposures)
    out["unfilled_buffers"] = {n: c.unfilled_buffers for n, c in cams.items() if c.unfilled_buffers}
    for cam in cams.values():
        cam.disarm()
    edge = cams["cam01"]
    edge.arm(TriggerInfo(number_of_events=2, mode=TriggerMode.EXTERNAL_EDGE, exposure_us=(5000, 5000)))
    out["edge"] = {"mode": edge._cam.get_string("TriggerMode"), "source": edge._cam.get_string("TriggerSource"),
                   "exposure_us": edge._cam.get_exposure_time()}
    edge.disarm()

    t0 = time.monotonic()
    try:
        AravisCamera.open("second", address=addresses[1], settings=roi)
        out["held"] = ""
    except CameraError as exc:
        out["held"] = exc.message
    try:
        cams["cam00"].arm(TriggerInfo(number_of_events=2, mode=TriggerMode.EXTERNAL_WIDTH))
        out["width_mode"] = ""
    except CameraError as exc:
        out["width_mode"] = exc.message
    for cam in cams.values():
        cam.close()
    try:
        AravisCamera.open("swapped", address=addresses[0], serial="DOME99", settings=roi)
        out["wrong_serial"] = ""
    except CameraError as exc:
        out["wrong_serial"] = exc.message
    out["refusals_s"] = time.monotonic() - t0

    t0 = time.monotonic()
    lossy = AravisCamera.open("lossy", address=lossy_address, settings=AravisSettings(roi_px=(0, 0, 256, 256)))
    lossy.arm(TriggerInfo(number_of_events=4, mode=TriggerMode.SOFTWARE))
    out["lossy"] = _collect({"lossy": lossy}, 4)["lossy"]
    lossy.close()
    out["lossy_s"] = time.monotonic() - t0

    Aravis, _, _ = _aravis()
    fake = Aravis.GvFakeCamera.new("127.0.0.40", "INPROC")
    fake.get_fake_camera().set_trigger_frequency(1000.0)
    netns.wait_udp_bound([("127.0.0.40", 3956)], timeout_s=5)
    t0 = time.monotonic()
    fast = AravisCamera.open("fast", address="127.0.0.40",
                             settings=AravisSettings(pixel_format="Mono8", roi_px=(0, 0, 32, 16)))
    fast.arm(TriggerInfo(number_of_events=N_WRAP_EVENTS, mode=TriggerMode.SOFTWARE))
    out["wrap"] = _collect({"fast": fast}, N_WRAP_EVENTS)["fast"]
    fast.arm(TriggerInfo(number_of_events=3, mode=TriggerMode.SOFTWARE))
    out["rearm"] = _collect({"fast": fast}, 3)["fast"]
    fast.close()
    bayer = AravisCamera.open("bayer", address="127.0.0.40",
                              settings=AravisSettings(pixel_format="BayerRG8", roi_px=(0, 0, 32, 16)))
    bayer.arm(TriggerInfo(number_of_events=2, mode=TriggerMode.SOFTWARE))
    out["bayer"] = _collect({"bayer": bayer}, 2)["bayer"]
    out["bayer_info"] = bayer.info.__dict__
    bayer.close()
    out["inproc_s"] = time.monotonic() - t0
    return out


# -- the tests, outside ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def report() -> dict:
    netns = _netns()
    reason = netns.unavailable_reason(FAKE)
    if reason:
        pytest.skip(reason)
    pytest.importorskip("gi")
    addresses = [f"127.0.0.{i + 2}" for i in range(N_CAMERAS)] + ["127.0.0.30", "127.0.0.40"]
    t0 = time.monotonic()
    run = netns.run_in_netns([sys.executable, str(pathlib.Path(__file__).resolve()), "--inner"],
                             addresses, timeout_s=90)
    assert run.returncode == 0, f"namespace run failed:\n{run.stdout[-2000:]}\n{run.stderr[-4000:]}"
    out = json.loads(run.stdout.strip().splitlines()[-1])
    out["total_s"] = time.monotonic() - t0
    print(f"aravis netns timings: {json.dumps({k: round(v, 2) for k, v in out.items() if k.endswith('_s')})}")
    print(f"aravis unfilled buffers handed back: {json.dumps(out['unfilled_buffers'])}")
    return out


def test_sixteen_cameras_opened_by_address_deliver_every_frame(report):
    assert len(report["sixteen"]) == N_CAMERAS
    assert sorted(i["serial"] for i in report["infos"].values()) == [f"DOME{i:02d}" for i in range(N_CAMERAS)]
    for name, frames in report["sixteen"].items():
        assert [f["id"] for f in frames] == list(range(N_EVENTS)), name
        ticks = [f["tick"] for f in frames]
        # Every frame carries the fake's clock, strictly increasing.  On a loaded host Aravis once handed
        # back four unfilled buffers (CLEARED, raw id 0, timestamp 0) ahead of the first frame; the
        # backend puts those back instead of numbering them as frames 0-3 (they were, in CI and here).
        assert all(t > 0 for t in ticks) and all(b > a for a, b in zip(ticks, ticks[1:])), \
            f"{name}: {json.dumps(frames)}"
        assert [f["status"] for f in frames] == ["ok"] * N_EVENTS, f"{name}: {json.dumps(frames)}"
        assert [f["exposure_us"] for f in frames] == report["planned_us"]   # read back after setting
        assert {tuple(f["shape"]) for f in frames} == {(48, 64)} and frames[0]["dtype"] == "uint16"
    info = report["infos"]["cam00"]
    assert (info["width"], info["height"], info["bit_depth"], info["saturation"]) == (64, 48, 16, 65535)


def test_edge_mode_arms_the_hardware_trigger_input(report):
    assert report["edge"] == {"mode": "On", "source": "Line0", "exposure_us": 5000.0}


def test_block_ids_unwrap_and_restart_at_arm(report):
    frames = report["wrap"]
    raw = [f["raw_id"] for f in frames]
    assert [f["id"] for f in frames] == list(range(N_WRAP_EVENTS))
    assert any(b < a for a, b in zip(raw, raw[1:])), f"the raw block ids never wrapped: {raw[:3]}..{raw[-3:]}"
    assert [f["id"] for f in report["rearm"]] == [0, 1, 2]
    assert {f["dtype"] for f in frames} == {"uint16"} and frames[0]["shape"] == [16, 32]


def test_failed_buffers_come_back_flagged_not_dropped(report):
    frames = report["lossy"]
    assert [f["id"] for f in frames] == [0, 1, 2, 3]
    assert all(f["status"] in ("incomplete", "corrupt") for f in frames), frames
    assert all(f["shape"] == [256, 256] for f in frames)


def test_bayer_stays_a_single_channel_mosaic(report):
    assert [f["bayer"] for f in report["bayer"]] == ["RG", "RG"]
    assert report["bayer"][0]["shape"] == [16, 32]
    assert report["bayer_info"]["channels"] == 1 and report["bayer_info"]["bit_depth"] == 8


def test_swapped_held_and_width_mode_cameras_are_refused(report):
    assert "reports serial DOME00, not DOME99" in report["wrong_serial"]
    assert "trigger width" in report["width_mode"]
    assert "controlled by another program" in report["held"]


def test_no_aravis_camera_answers_within_the_time_budget(report):
    assert report["total_s"] < 60


if __name__ == "__main__" and sys.argv[1:] == ["--inner"]:
    print(json.dumps(_inner()))
