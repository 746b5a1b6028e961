"""Corner error of the calibrated lens, per lens model, on the simulated dome with and without its lenses.

    uv run --frozen python bench/lens_calibration.py --size-px 320
    uv run --frozen python bench/lens_calibration.py --size-px 1300 --cameras cam00 cam04 cam07 cam09

The daily routine's radiometry step (``dome_calibration.daily.step_radiometry``)
and the geometry step's views (the ChArUco board on each fixture position,
``geometry.detect`` on the radiometry's HDR merge) on the simulated
calibration rig (``dome_sim.targets.provider.SimCalibrationRig``, seed 3, full
sensor model), once with the 25 mm lenses (``dome_sim.lens``) and once with
ideal pinholes.  Each camera's views are then fitted by the routine's own
fit (``dome_calibration.geometry._fit``) at each lens model of the table, and
by ``calibrate_geometry`` (the routine: Schwarz's choice).  The corner error
is the largest difference over the four frame corners between the calibrated
and the true lens's displacement (each with its own K).  The last line
printed is a JSON object.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace

import cv2
import numpy as np

from dome_calibration import daily, geometry
from dome_calibration.state import DailyState
from dome_sim.targets.provider import SimCalibrationRig
from skin_model.geometry.lens import corner_displacement_px

_FIX = cv2.CALIB_FIX_K3
MODELS = {"k1, k2 (the former fit)": _FIX | cv2.CALIB_ZERO_TANGENT_DIST,
          "k1, p1, p2": _FIX | cv2.CALIB_FIX_K2, "k1, k2, p1, p2": _FIX,
          "k1": _FIX | cv2.CALIB_FIX_K2 | cv2.CALIB_ZERO_TANGENT_DIST}


def views_of(size_px: int, lens: bool, cameras) -> tuple[dict, dict]:
    """Each camera's board detections and its true (K, dist, width, height)."""
    rig = SimCalibrationRig(size_px=size_px, n_leds=10, fiber=False, lens=lens)
    design = rig.design()
    state = DailyState(replace(design, cameras={c: design.cameras[c] for c in cameras or design.cameras}))
    plan = daily.DailyPlan()
    assert daily.step_radiometry(rig, state, plan).ok
    views = {c: [] for c in state.design.cameras}
    for where in geometry.CHARUCO_POSES:
        rig.place("charuco", where)
        for c in views:
            frames = rig.capture(c, [plan.board_exposure_s], None)
            views[c].append(geometry.detect(state.radiometry[c].hdr(frames, [plan.board_exposure_s]), where))
    return views, {c: (s.intrinsics(), s.dist, s.width, s.height) for c, s in rig.specs.items() if c in views}


def corner_errors(views: dict, truth: dict) -> dict[str, list[float]]:
    """Corner error (px) per camera for each lens model, and for the routine's choice."""
    out = {m: [] for m in [*MODELS, "Schwarz's choice (the routine)"]}
    for c, v in views.items():
        K, dist, w, h = truth[c]
        true = corner_displacement_px(K, dist, w, h)
        seen = [d for d in v if d is not None]
        fits = {m: geometry._fit(seen, w, h, flags)[:2] for m, flags in MODELS.items()}
        g = geometry.calibrate_geometry(c, v, w, h)
        fits["Schwarz's choice (the routine)"] = (g.K, g.dist)
        for m, (K_fit, d_fit) in fits.items():
            out[m].append(float(np.linalg.norm(corner_displacement_px(K_fit, d_fit, w, h) - true, axis=1).max()))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size-px", type=int, default=320)
    ap.add_argument("--cameras", nargs="*", default=None)
    args = ap.parse_args()
    result = {"size_px": args.size_px}
    for lens in (True, False):
        errors = corner_errors(*views_of(args.size_px, lens, args.cameras))
        key = "lenses" if lens else "pinholes"
        result[key] = {m: {"worst_px": max(e), "median_px": float(np.median(e))} for m, e in errors.items()}
        for m, e in errors.items():
            print(f"{key:8s} {m:32s} worst {max(e):.3f} px, median {np.median(e):.3f} px", flush=True)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
