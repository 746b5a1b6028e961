"""``dome bench hdr``: :func:`skin_model.merge_hdr` against OpenCV's Debevec and Robertson merges.

The same bracketed raw frames of a synthetic scene with known radiance are
merged by the three methods in the same run, and each result is compared to
the truth.  The frames are the dome camera's (Weyrich 2006, Sec. 5: two
exposures): 12-bit, black level 64, shot noise at 4 electrons per count,
1.5 counts read noise, saturation at 4095; the scene's radiance spans five
decades, so some pixels are saturated in both exposures and some are black
in both.

OpenCV's constraints (DESIGN, "Facts found"): ``createMergeDebevec`` and
``createMergeRobertson`` take uint16 or float32 frames and assume the full
range of the type, and know no black level.  They are given the
black-subtracted frames scaled to 16 bits (``uint16``: ``(raw - black) *
16``) and, separately, the same as float32 in [0, 1]; their default linear
response is used.  Their output is relative radiance, so each is compared
to the truth after the single scale factor that fits it best (median of
log ratios); ``merge_hdr`` is compared both as it is (it returns counts per
second) and scaled likewise.  Errors are taken over the pixels whose true
radiance the bracket covers (some exposure between 5 counts and
saturation); pixels a method returns as NaN, zero or infinite are counted
as unusable.

References
----------
.. [Debevec 1997] P. Debevec, J. Malik, "Recovering high dynamic range
   radiance maps from photographs", SIGGRAPH 1997.
.. [Robertson 2003] M. Robertson, S. Borman, R. Stevenson, "Estimation-
   theoretic approach to dynamic range enhancement using multiple
   exposures", J. Electronic Imaging 12(2), 2003.
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Sec. 5.
"""

from __future__ import annotations

import sys
import time

import numpy as np

BLACK, SATURATION, E_PER_COUNT, READ_NOISE = 64, 4095, 4.0, 1.5


def add_arguments(parser) -> None:
    """Add the bench's options to an argparse parser."""
    parser.add_argument("--size", type=int, default=1024, help="image side in pixels (default 1024)")
    parser.add_argument("--exposures-us", type=int, nargs="+", default=[4000, 24000],
                        help="exposure times in microseconds (default: the demo's 4000 24000)")
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    parser.add_argument("--repeats", type=int, default=3, help="timing repeats, median reported")


def synthetic_frames(size: int, exposures_s: np.ndarray, rng):
    """Truth radiance (H, W, 3) in counts/s and raw frames (E, H, W, 3) uint16."""
    log_l = rng.uniform(np.log(20.0), np.log(2.0e6), (size, size, 1))          # five decades
    tint = np.array([1.0, 0.8, 0.6])
    radiance = np.exp(log_l) * tint
    frames = []
    for t in exposures_s:
        electrons = rng.poisson(radiance * t * E_PER_COUNT)
        counts = electrons / E_PER_COUNT + rng.normal(0.0, READ_NOISE, radiance.shape) + BLACK
        frames.append(np.clip(np.rint(counts), 0, SATURATION).astype(np.uint16))
    return radiance, np.stack(frames)


def _errors(estimate: np.ndarray, truth: np.ndarray, covered: np.ndarray, rescale: bool) -> dict:
    est = np.asarray(estimate, np.float64)
    good = covered & np.isfinite(est) & (est > 0)
    scale = float(np.exp(np.median(np.log(truth[good] / est[good])))) if rescale and good.any() else 1.0
    rel = np.abs(est[good] * scale / truth[good] - 1.0)
    return {"median_rel_error": float(np.median(rel)), "p95_rel_error": float(np.percentile(rel, 95)),
            "unusable_fraction": float(1.0 - good.sum() / covered.sum()), "scale": scale}


def _timed(fn, repeats: int):
    times, out = [], None
    for _ in range(max(repeats, 1)):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, float(np.median(times))


def run(args) -> dict:
    """Run the benchmark; print a table and return the figures as a dict."""
    import cv2

    from ..hdr import merge_hdr

    rng = np.random.default_rng(args.seed)
    t_s = np.asarray(sorted(args.exposures_us), np.float64) * 1e-6
    truth, frames = synthetic_frames(args.size, t_s, rng)
    signal = truth[None] * t_s[:, None, None, None]
    covered = np.any((signal > 5.0) & (signal + BLACK < SATURATION - 8 * np.sqrt(signal / E_PER_COUNT + 1)),
                     axis=0)
    times32 = t_s.astype(np.float32)
    lin = np.clip(frames.astype(np.int32) - BLACK, 0, None)
    u16 = [np.ascontiguousarray(f * 16).astype(np.uint16) for f in lin]
    f32 = [np.ascontiguousarray(f / float(SATURATION - BLACK)).astype(np.float32) for f in lin]
    debevec, robertson = cv2.createMergeDebevec(), cv2.createMergeRobertson()
    methods = {
        "merge_hdr": lambda: merge_hdr(frames, t_s, BLACK, SATURATION),
        "opencv_debevec_uint16": lambda: debevec.process(u16, times32),
        "opencv_robertson_uint16": lambda: robertson.process(u16, times32),
        "opencv_debevec_float32": lambda: debevec.process(f32, times32),
        "opencv_robertson_float32": lambda: robertson.process(f32, times32),
    }
    rows = {}
    for name, fn in methods.items():
        est, sec = _timed(fn, args.repeats)
        rows[name] = {"seconds": sec, **_errors(est, truth, covered, rescale=True)}
        if name == "merge_hdr":
            rows[name]["absolute"] = _errors(est, truth, covered, rescale=False)
    ours = rows["merge_hdr"]
    result = {
        "size": args.size, "exposures_us": list(args.exposures_us), "covered_fraction": float(covered.mean()),
        "methods": rows,
        "time_ratio_vs_merge_hdr": {k: v["seconds"] / ours["seconds"] for k, v in rows.items() if k != "merge_hdr"},
        "error_ratio_vs_merge_hdr": {k: v["median_rel_error"] / ours["median_rel_error"]
                                     for k, v in rows.items() if k != "merge_hdr"},
    }
    out = sys.stderr if getattr(args, "json", False) else sys.stdout
    print(f"HDR merge bench: {args.size}x{args.size}x3, exposures {list(args.exposures_us)} us, 12-bit, "
          f"black {BLACK}, shot + read noise; {covered.mean():.1%} of pixels covered by the bracket", file=out)
    print(f"{'method':<26}{'s':>8}{'med rel err':>13}{'p95 rel err':>13}{'unusable':>10}", file=out)
    for name, r in rows.items():
        print(f"{name:<26}{r['seconds']:>8.3f}{r['median_rel_error']:>13.5f}{r['p95_rel_error']:>13.5f}"
              f"{r['unusable_fraction']:>10.4f}", file=out)
    print(f"merge_hdr without rescaling (counts/s): median rel error {ours['absolute']['median_rel_error']:.5f}",
          file=out)
    return result
