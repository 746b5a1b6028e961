"""``dome bench ingest``: can the store keep up with the dome?  Three ratios, peers in the same run.

* ``ratio_vs_paper_load``: sustained ingest through the store's own write
  path (``SessionWriter.write_frame``: chunk file, CRC-32, ledger line), one
  writer thread per camera fed by a simulated backend of full-size frames,
  into a store in ``/dev/shm``, against the paper's load of 16 cameras x
  12 fps x 1300 x 1030 x 16 bit (514 MB/s).  Target >= 1.5.
* ``ratio_vs_disk``: the same ingest into a store on the disk under test,
  flushed to the device, against that disk's raw sequential write bandwidth
  measured in the same run (8 MiB blocks, then sync, before and after).  Target >= 0.8.
* ``session_time_ratio``: a real session's wall time (plan upload to last
  frame stored) against the frame-rate bound, 300 trigger slots at the
  cameras' 12 fps, on the firmware's real timing, with the rig a provider
  gives (the simulated dome by default) at a reduced frame size.
  Target <= 1.02.
"""

from __future__ import annotations

import datetime as dt
import os
import tempfile
import threading
import time
import zlib
from pathlib import Path

import numpy as np

from dome_host.rigs.providers import open_rig, parse_options, rig_spec
from dome_host.errors import DomeError
from dome_host.store.session_store import new_session

PAPER = {"cameras": 16, "fps": 12.0, "width": 1300, "height": 1030, "bytes_per_px": 2}
PAPER_LOAD_MBPS = PAPER["cameras"] * PAPER["fps"] * PAPER["width"] * PAPER["height"] * 2 / 1e6
BLOCK = 8 << 20


def add_arguments(parser) -> None:
    parser.add_argument("--frames-per-camera", type=int, default=24,
                        help="full-size frames each of the 16 simulated cameras delivers (default 24)")
    parser.add_argument("--shm", type=Path, default=Path("/dev/shm"), help="the in-memory store's disk")
    parser.add_argument("--disk", type=Path, default=Path(tempfile.gettempdir()),
                        help="the disk whose bandwidth the store is held to (default the temp dir)")
    parser.add_argument("--session-size-px", type=int, default=16, help="frame side for the session run")
    parser.add_argument("--frame-period-us", type=int, default=83_334, help="one trigger slot (12 fps)")
    parser.add_argument("--rig", default=None, help="rig provider for the session run (default: sim)")
    parser.add_argument("--rig-opt", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--skip-session", action="store_true", help="only the two ingest ratios")


def _backend_frames(rng: np.random.Generator, n: int = 4) -> list[np.ndarray]:
    """A few 12-bit full-size frames that the simulated cameras cycle through."""
    return [rng.integers(0, 4096, (PAPER["height"], PAPER["width"]), dtype=np.uint16) for _ in range(n)]


def ingest(store_root: Path, frames_per_camera: int, frames: list[np.ndarray], sync: bool) -> dict:
    """Write 16 cameras x ``frames_per_camera`` frames through SessionWriter, one thread per camera."""
    cams = {f"cam{i:02d}": (PAPER["height"], PAPER["width"]) for i in range(PAPER["cameras"])}
    writer = new_session(store_root, "BENCH", {"purpose": "bench"}, cams, frames_per_camera)
    errors: list = []

    def camera(name: str, index: int) -> None:
        try:
            for step in range(frames_per_camera):
                data = frames[(index + step) % len(frames)]
                crc = zlib.crc32(memoryview(data).cast("B"))
                writer.write_frame(name, step, data, {"status": "ok", "led": step, "crc32": crc,
                                                      "host_time": time.time()})
        except DomeError as err:
            errors.append(err)

    threads = [threading.Thread(target=camera, args=(n, i)) for i, n in enumerate(cams)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    writer.close(status="complete")
    if sync:
        os.sync()
    wall = time.perf_counter() - t0
    if errors:
        raise errors[0]
    nbytes = len(cams) * frames_per_camera * frames[0].nbytes
    return {"bytes": nbytes, "wall_s": wall, "mb_per_s": nbytes / wall / 1e6}


def raw_sequential_write(folder: Path, nbytes: int) -> dict:
    """The disk's raw sequential bandwidth: ``nbytes`` in 8 MiB writes, flushed as the ingest is."""
    block = np.random.default_rng(1).integers(0, 255, BLOCK, dtype=np.uint8).tobytes()
    path = folder / "raw-sequential.bin"
    t0 = time.perf_counter()
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        written = 0
        while written < nbytes:
            written += os.write(fd, block)
    finally:
        os.close(fd)
    os.sync()
    wall = time.perf_counter() - t0
    path.unlink()
    return {"bytes": written, "wall_s": wall, "mb_per_s": written / wall / 1e6}


def session_timing(args) -> dict:
    """A real 2 x 150 x 16 session on the rig's firmware timing; wall time against the slot bound."""
    from dome_host.catalog import Catalog
    from dome_host.session.job import CaptureJob, CaptureRequest
    options = {"n_leds": 150, "n_cameras": 16, "size_px": args.session_size_px, "noise": False,
               **parse_options(args.rig_opt)}
    with tempfile.TemporaryDirectory(dir=args.shm) as tmp:
        Catalog(tmp).add_calibration("bench", dt.datetime.now(dt.timezone.utc).isoformat(), 24.0, "calibration/x")
        with open_rig(rig_spec(args) or "sim", options) as handle:
            job = CaptureJob(Path(tmp), CaptureRequest(subject="B0001", frame_period_us=args.frame_period_us))
            summary = job.run(handle)
    slots = summary["frames_total"] // len(handle.cameras)
    bound_s = slots * args.frame_period_us / 1e6
    return {"slots": slots, "bound_s": round(bound_s, 3), "wall_s": summary["wall_s"],
            "passes": summary["passes"], "frames": summary["frames"],
            "session_time_ratio": round(summary["wall_s"] / bound_s, 4)}


def run(args) -> dict:
    frames = _backend_frames(np.random.default_rng(0))
    out = {"paper_load_mb_per_s": round(PAPER_LOAD_MBPS, 1), "threads": PAPER["cameras"],
           "cpus": os.cpu_count(), "frames_per_camera": args.frames_per_camera}
    with tempfile.TemporaryDirectory(dir=args.shm) as tmp:
        ingest(Path(tmp) / "warmup", 2, frames, sync=False)
        shm = ingest(Path(tmp) / "store", args.frames_per_camera, frames, sync=False)
    out["shm_ingest_mb_per_s"] = round(shm["mb_per_s"], 1)
    out["ratio_vs_paper_load"] = round(shm["mb_per_s"] / PAPER_LOAD_MBPS, 3)
    print(f"ingest into {args.shm}: {shm['mb_per_s']:.0f} MB/s = {out['ratio_vs_paper_load']:.2f} x the "
          f"paper's {PAPER_LOAD_MBPS:.0f} MB/s (target >= 1.5)", flush=True)
    with tempfile.TemporaryDirectory(dir=args.disk) as tmp:
        # The peer is the better of two raw runs, one either side of the ingest, so
        # that a disk cache warming up or filling does not flatter the store.
        raw_before = raw_sequential_write(Path(tmp), shm["bytes"])
        disk = ingest(Path(tmp) / "store", args.frames_per_camera, frames, sync=True)
        raw_after = raw_sequential_write(Path(tmp), shm["bytes"])
        raw = max(raw_before, raw_after, key=lambda r: r["mb_per_s"])
    out["disk"] = str(args.disk)
    out["disk_raw_mb_per_s"] = round(raw["mb_per_s"], 1)
    out["disk_raw_runs_mb_per_s"] = [round(raw_before["mb_per_s"], 1), round(raw_after["mb_per_s"], 1)]
    out["disk_ingest_mb_per_s"] = round(disk["mb_per_s"], 1)
    out["ratio_vs_disk"] = round(disk["mb_per_s"] / raw["mb_per_s"], 3)
    print(f"ingest into {args.disk}: {disk['mb_per_s']:.0f} MB/s against its raw sequential "
          f"{raw['mb_per_s']:.0f} MB/s = {out['ratio_vs_disk']:.2f} (target >= 0.8)", flush=True)
    if args.skip_session:
        out["session_time_ratio"] = None
        out["session"] = "skipped (--skip-session)"
    else:
        session = session_timing(args)
        out["session"] = session
        out["session_time_ratio"] = session["session_time_ratio"]
        print(f"session: {session['frames']} frames in {session['wall_s']:.2f} s against the "
              f"{session['bound_s']:.2f} s of {session['slots']} slots = {session['session_time_ratio']:.3f} "
              f"(target <= 1.02)", flush=True)
    out["ok"] = (out["ratio_vs_paper_load"] >= 1.5 and out["ratio_vs_disk"] >= 0.8
                 and (out["session_time_ratio"] is None or out["session_time_ratio"] <= 1.02))
    return out
