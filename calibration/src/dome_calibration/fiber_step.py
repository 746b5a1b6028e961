"""The daily routine's fiber step: drive the sensor head's references, then :mod:`dome_calibration.fiber`.

Dark frames at ``DARK_EXPOSURES_S`` x ``DARK_TEMPERATURES_C`` (the cooled
camera is stepped through its set points), the flat reference, phantom A
(radii) and phantom B (the check).
"""

from __future__ import annotations

import numpy as np

from dome_calibration import fiber

DARK_EXPOSURES_S = (0.5, 2.0, 8.0)
DARK_TEMPERATURES_C = (15.0, 25.0, 35.0)
REFERENCE_EXPOSURES_S = tuple(1e-3 * 4.0 ** np.arange(8))     # 1 ms .. 16 s: the profile spans 4 decades
REFERENCE_TEMPERATURE_C = 25.0
FIT_PHANTOM, CHECK_PHANTOM = "phantom-a", "phantom-b"


def step_fiber(rig, state: dict, plan):
    from dome_calibration.daily import StepResult
    head = rig.fiber_rig() if state["design"].fiber else None
    if head is None:
        return StepResult("fiber", True, ["the rig has no fiber sensor head: skipped"])
    means, ts, temps = [], [], []
    for T in DARK_TEMPERATURES_C:
        for t in DARK_EXPOSURES_S:
            means.append(float(np.mean(head.dark(t, T))))
            ts.append(t)
            temps.append(T)
    try:
        dark = fiber.fit_dark(np.array(means), np.array(ts), np.array(temps))
    except ValueError as exc:
        return StepResult("fiber", False, [f"dark frames: {exc}"], "cap the fiber head and rerun the fiber step")
    t_ref = np.asarray(REFERENCE_EXPOSURES_S)
    dark_dn = dark(t_ref, REFERENCE_TEMPERATURE_C)
    nominal_rc = head.layout.spot_rc_px
    saturation = float((1 << 12) - 1)

    def measure(name, rc):
        frames = np.stack([head.reference(name, float(t)) for t in t_ref])
        return fiber.bracket_spot_fluxes(frames, t_ref, dark_dn, rc, saturation)

    rc, flat_flux, flat_counts = measure("flat", nominal_rc)
    if np.any(~np.isfinite(flat_flux)):
        return StepResult("fiber", False, ["the flat reference is saturated even at the shortest exposure"],
                          "seat the head on the flat reference and check the source LED setting")
    if np.any(flat_counts < 100):
        return StepResult("fiber", False, [f"{int(np.sum(np.any(flat_counts < 100, axis=1)))} fibers carry no "
                                           "light from the flat reference"],
                          "seat the head on the flat reference; a broken fiber needs the head serviced")
    _, fit_flux, _ = measure(FIT_PHANTOM, rc)
    radii = fiber.fiber_radii(fit_flux, flat_flux, lambda r: head.phantom_profile(FIT_PHANTOM, r),
                              np.asarray(head.layout.radius_mm))
    _, check_flux, check_counts = measure(CHECK_PHANTOM, rc)
    rel = fiber.phantom_check(check_flux, flat_flux, radii, lambda r: head.phantom_profile(CHECK_PHANTOM, r),
                              check_counts)
    rms = float(np.sqrt(np.nanmean(rel**2)))
    calib = fiber.FiberCalibration(dark, rc, fiber.throughput(flat_flux), radii, rms)
    state["fiber"] = calib
    figures = {"dark": calib.to_json()["dark"], "phantom_check_rms": rms,
               "radius_shift_mm_max": float(np.nanmax(np.abs(radii - np.asarray(head.layout.radius_mm))))}
    if not np.all(np.isfinite(radii)) or rms > fiber.PHANTOM_TOLERANCE:
        return StepResult("fiber", False, [f"the check phantom differs from prediction by {rms:.1%} rms "
                                           f"(limit {fiber.PHANTOM_TOLERANCE:.0%})"],
                          "clean the head's membrane and both phantoms, reseat the head and rerun", figures=figures)
    return StepResult("fiber", True, [f"dark offset {dark.offset_dn:.1f} DN, rate doubles every "
                                      f"{dark.doubling_c:.1f} degC; phantom check {rms:.1%} rms"],
                      figures=figures)
