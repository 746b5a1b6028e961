"""Mitsuba 3 against ``dome render``: one face, camera and LED through both, side by side with the difference.

    uv run --frozen python bench/mitsuba_judge.py --out docs/render_judge_example.png
    uv run --frozen python bench/mitsuba_judge.py --package PKG --calibration SET --camera C --led K --out F.png

Without ``--package`` it uses the render benchmark's synthetic head
(``skin_model.bench.render``, grid 120, maps 256) and its calibration (camera
``cam00``, LED 1), as ``processing/tests/test_export_mitsuba.py`` does.  The
comparison is :func:`skin_model.export.judge.judge_view`, the test's code:
the surface terms (no subsurface on either side), then ``dome render`` with
its dipole pass against the same Mitsuba image.  The PNG shows ``dome
render``, Mitsuba (both sRGB, the same exposure) and ``|difference|`` (x 5,
same exposure).  The last line printed is a JSON object.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import cv2
import numpy as np

from skin_model.edit.preview import srgb8
from skin_model.export.judge import judge_view


def _figures(j) -> dict:
    return {"bias": j.bias, "rel_rms": j.rel_rms, "median_abs_rel": j.median_abs_rel, "p95_abs_rel": j.p95_abs_rel,
            "pixels": int(j.inner.sum())}


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--package")
    p.add_argument("--calibration")
    p.add_argument("--camera", default="cam00")
    p.add_argument("--led", type=int, default=1)
    p.add_argument("--width", type=int, default=192)
    p.add_argument("--spp", type=int, default=16)
    p.add_argument("--out", required=True, help="the side-by-side PNG")
    args = p.parse_args(argv)
    if args.package:
        from skin_model.model import read_face_model
        from skin_model.render.dome_view import read_render_calibration
        model = read_face_model(args.package)
        cameras, lights = read_render_calibration(args.calibration)
    else:
        from skin_model.bench.render import example_camera, example_lights, synthetic_head
        model, cameras, lights = synthetic_head(120, 256), {"cam00": example_camera(256)}, example_lights()
    with tempfile.TemporaryDirectory() as tmp:
        surface = judge_view(model, cameras, lights, args.camera, args.led, Path(tmp) / "s", args.width, args.spp)
        with_sub = judge_view(model, cameras, lights, args.camera, args.led, Path(tmp) / "d", args.width,
                              args.spp, subsurface=True)
    white = float(np.percentile(surface.mitsuba[surface.inner], 99.5))
    diff = np.abs(surface.dome - surface.mitsuba) * 5.0
    strip = np.concatenate([srgb8(surface.dome, white), srgb8(surface.mitsuba, white), srgb8(diff, white)], axis=1)
    if not cv2.imwrite(args.out, strip[..., ::-1]):
        raise OSError(f"could not write {args.out}")
    doc = {"camera": args.camera, "led": args.led, "width": args.width, "spp": args.spp, "png": args.out,
           "surface": _figures(surface), "dome_with_subsurface": _figures(with_sub)}
    for name in ("surface", "dome_with_subsurface"):
        f = doc[name]
        print(f"{name:>22}: bias {100 * f['bias']:+.2f} %, rel. RMS {100 * f['rel_rms']:.2f} %, per pixel median "
              f"{100 * f['median_abs_rel']:.2f} %, 95th pct {100 * f['p95_abs_rel']:.2f} % ({f['pixels']} pixels)")
    print(json.dumps(doc))
    return doc


if __name__ == "__main__":
    main()
