"""A simulated calibration set's LED radiance against the simulator's truth, over every LED.

    uv run --frozen python bench/led_radiance_truth.py STORE --size-px 240 --n-leds 38 [--seed 3]

``STORE`` is a store whose newest calibration set was measured on the
simulated rig of those options (``dome demo --out DIR`` leaves one in
``DIR/store``; so does ``dome calibrate daily --sim``).  Per LED, the fitted
radiance towards the head centre (``intensity`` times its beam polynomial)
is compared with the truth seen through the reference camera's raw channels
(``gain * crosstalk @ I``, :class:`dome_sim.leds.LedModel`,
:class:`dome_sim.sensor.SensorModel`).

Two figures: the **relative** error, each LED against the median of all
(one scale per channel), which is what Eq. 8 sees, since the set's common
scale cancels between the colour matrices and the lights
(``skin_model.radiometry.colour``); and that **common scale** itself, the
reference camera's linearised, flat-fielded unit against the sensor's gain,
which no processed figure depends on.  The last line printed is a JSON object.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from dome_calibration.beam import nominal_aim
from dome_sim.targets.provider import SimCalibrationRig
from skin_model.io.calibration import LightCalibration


def newest_set(store: Path) -> Path:
    sets = [p for p in sorted((store / "calibration").iterdir()) if p.is_dir() and not p.name.endswith("-failed")]
    if not sets:
        raise SystemExit(f"{store}/calibration has no calibration set; run `dome calibrate daily --sim` first")
    return sets[-1]


def ratios(lights: LightCalibration, rig: SimCalibrationRig) -> tuple[list[int], np.ndarray]:
    """Channels (N,) and fitted over true radiance towards the head centre (N, 3)."""
    sensor = rig.sensors[lights.meta["reference_camera"]]
    truth = rig.leds
    leds = sorted(lights.intensity)
    out = []
    for l in leds:
        fit = lights.intensity[l] * lights.beam[l](nominal_aim(lights.positions_mm[l])[None])[0]
        tru = sensor.gain * sensor.crosstalk @ truth.intensity(l, nominal_aim(truth.position_mm[l])[None])[0]
        out.append(fit / tru)
    return leds, np.array(out)


def rig_arguments(doc: str) -> argparse.ArgumentParser:
    """A parser with the store and the simulated rig's options (the bench scripts of a sim store)."""
    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("store", type=Path)
    ap.add_argument("--size-px", type=int, required=True)
    ap.add_argument("--n-leds", type=int, required=True)
    ap.add_argument("--seed", type=int, default=3)
    return ap


def main() -> None:
    args = rig_arguments(__doc__).parse_args()
    folder = newest_set(args.store)
    lights = LightCalibration.read(folder / "lights.json")
    leds, r = ratios(lights, SimCalibrationRig(size_px=args.size_px, n_leds=args.n_leds, seed=args.seed,
                                              fiber=False))
    scale = np.median(r, axis=0)
    rel = r / scale - 1
    worst = int(np.argmax(np.abs(rel).max(axis=1)))
    result = {"set": str(folder), "leds": len(leds), "scale": scale.round(4).tolist(),
              "relative_max": np.abs(rel).max(axis=0).round(4).tolist(),
              "relative_p95": np.percentile(np.abs(rel), 95, axis=0).round(4).tolist(),
              "relative_rms": np.sqrt(np.mean(rel**2, axis=0)).round(4).tolist(),
              "led0_relative": rel[leds.index(0)].round(4).tolist() if 0 in leds else None,
              "worst_led": leds[worst], "worst_relative": rel[worst].round(4).tolist()}
    print(f"{folder}: {len(leds)} LEDs; relative error max {result['relative_max']}, rms {result['relative_rms']} "
          f"(per channel); LED 0 {result['led0_relative']}; common scale {result['scale']}")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
