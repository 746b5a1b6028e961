"""Measures LED pulse widths of the native firmware from its pin trace.

    python3 -m uv run --frozen python firmware/tools/led_on_time_probe.py \
        [--firmware PATH] [--steps N] [--exposure-us US] [--load N]

Starts build/firmware/native/facedome-fw (or --firmware / $FACEDOME_FIRMWARE)
on a pty with a pin trace, runs N steps of settle 0 and the given exposure
(default one microsecond below the on-time limit: the longest step the
firmware accepts), with --load N busy processes beside it, and prints the
widest LED pulse, the widest planned-step overshoot, and the shutdowns the
trace shows (a pulse cut at the limit latches led_on_time).  The figures in
docs/firmware.md come from this command.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import time

from dome_host.mcu import McuLink, PlanStep
from dome_host.protocol.dictionary import CONSTANTS


def _spin(stop) -> None:
    while not stop.is_set():
        sum(i * i for i in range(10_000))


def pulses(trace: pathlib.Path) -> tuple[list[int], list[str]]:
    on: dict[int, int] = {}
    widths, shutdowns = [], []
    for line in trace.read_text().splitlines()[1:]:
        f = line.split()
        if f[1] == "LED":
            ch, level, tick = int(f[2]), int(f[3]), int(f[0])
            if level:
                on[ch] = tick
            elif ch in on:
                widths.append(tick - on.pop(ch))
        elif f[1] == "SHUTDOWN":
            shutdowns.append(f[2])
    return widths, shutdowns


def main(argv: list[str] | None = None) -> int:
    limit = CONSTANTS["max_led_on_us"]
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--firmware", default=os.environ.get("FACEDOME_FIRMWARE",
                                                          "build/firmware/native/facedome-fw"))
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--exposure-us", type=int, default=limit - 1)
    ap.add_argument("--load", type=int, default=0, help="busy processes beside the firmware")
    args = ap.parse_args(argv)
    stop = multiprocessing.Event()
    spinners = [multiprocessing.Process(target=_spin, args=(stop,)) for _ in range(args.load)]
    for p in spinners:
        p.start()
    with tempfile.TemporaryDirectory() as tmp:
        link_path, trace = pathlib.Path(tmp) / "mcu.link", pathlib.Path(tmp) / "pins.trace"
        proc = subprocess.Popen([args.firmware, "--link", str(link_path), "--trace", str(trace)],
                                stdout=subprocess.PIPE, text=True)
        try:
            proc.stdout.readline()
            link = McuLink.open_serial(str(link_path))
            link.identify()
            link.clock.sync(link, n=16)
            period = max(args.exposure_us + 40_000, CONSTANTS["min_period_us"])
            link.upload_plan([PlanStep(led=k % 150, level=9, settle_us=0, exposure_us=args.exposure_us,
                                       period_us=period, trigger_mask=1) for k in range(args.steps)])
            link.start_heartbeat(0.1)
            link.start_plan(link.clock.now_tick() + 50_000)
            time.sleep(args.steps * period / 1e6 + 0.3)
            link.close()
        finally:
            proc.send_signal(signal.SIGTERM)
            proc.wait(timeout=5)
            stop.set()
            for p in spinners:
                p.join()
        widths, shutdowns = pulses(trace)
    print(f"exposure_us={args.exposure_us} steps={args.steps} load={args.load} pulses={len(widths)} "
          f"max_width_us={max(widths) if widths else None} "
          f"max_over_plan_us={max(widths) - args.exposure_us if widths else None} "
          f"limit_us={limit} shutdowns={shutdowns or 'none'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
