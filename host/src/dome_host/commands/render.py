"""``dome render PACKAGE ...`` and ``dome render compare SESSION``: the face model seen by a dome camera.

Parsing and printing only; the work is :func:`skin_model.render.dome_view.render_package`
and :func:`skin_model.render.session_compare.compare_session` (docs/rendering.md).
"""

from __future__ import annotations

from pathlib import Path

from dome_host.errors import DomeError, UsageError


def register(nouns) -> None:
    parser = nouns.add_parser(
        "render", help="render a face model under a dome camera and LED, or compare renders with the photographs",
        description="dome render PACKAGE --calibration SET --camera C --led K --out FILE.exr renders one image "
                    "(EXR and a tone-mapped PNG beside it); dome render compare SESSION --out DIR renders the "
                    "session's face model with spatially varying Torrance-Sparrow, Blinn-Phong and uniform "
                    "Torrance-Sparrow against the photograph, per face region (Weyrich 2006, Fig. 7).")
    parser.add_argument("target", nargs="+", metavar="PACKAGE | compare SESSION",
                        help="a face_model folder, or 'compare' and a session folder")
    parser.add_argument("--calibration", metavar="SET", help="calibration set folder (cameras.json, lights.json)")
    parser.add_argument("--camera", metavar="C", help="camera name (compare: default the most frontal)")
    parser.add_argument("--led", type=int, metavar="K", help="LED channel (compare: default one 25 deg off the camera)")
    parser.add_argument("--environment", metavar="LATLONG.exr",
                        help="light with a latitude-longitude radiance map (R, G, B; row 0 up) instead of an LED")
    parser.add_argument("--size", type=int, metavar="W", help="render width in pixels (default the camera's)")
    parser.add_argument("--no-subsurface", action="store_true", help="skip the dipole pass (local diffuse term)")
    parser.add_argument("--brdf", choices=("ts", "bp", "uniform-ts"), default="ts",
                        help="specular lobe: spatially varying Torrance-Sparrow (default), Blinn-Phong, or "
                             "uniform Torrance-Sparrow")
    parser.add_argument("--samples", type=int, default=None, metavar="N",
                        help="dipole samples per texel and channel (default 32, or the preset's)")
    parser.add_argument("--preset", choices=("default", "fast", "accurate"), default="default",
                        help="time/accuracy preset (skin_model.pipeline.presets): its render_samples, "
                             "4 / 32 / 64 (docs/accuracy-speed.md); --samples overrides it")
    parser.add_argument("--out", required=True, help="the .exr to write (compare: a new folder)")
    parser.set_defaults(handler=_render)


def _render(args):
    if args.samples is None:
        from skin_model.pipeline.presets import preset
        args.samples = preset(args.preset).render_samples
    if args.samples < 1:
        raise UsageError(f"--samples {args.samples}: must be at least 1", hint="the default is 32")
    if args.target[0] == "compare":
        return _compare(args)
    if len(args.target) != 1:
        raise UsageError(f"dome render takes one PACKAGE, got {args.target}",
                         hint="dome render PACKAGE --calibration SET --camera C --led K --out FILE.exr, "
                              "or dome render compare SESSION --out DIR")
    missing = [o for o, v in (("--calibration", args.calibration), ("--camera", args.camera)) if v is None]
    if (args.led is None) == (args.environment is None):
        missing.append("one of --led or --environment")
    if missing:
        raise UsageError(f"dome render PACKAGE needs {', '.join(missing)}",
                         hint="name the calibration set, the camera and the LED to render under")
    if Path(args.out).suffix.lower() != ".exr":
        raise UsageError(f"--out {args.out}: a render is written as .exr (its .png goes beside it)",
                         hint="e.g. --out face_cam00_led3.exr")
    from skin_model.errors import CalibrationError
    from skin_model.render.dome_view import render_package
    try:
        done = render_package(args.target[0], args.calibration, args.camera, args.led, args.out, args.size,
                              subsurface=not args.no_subsurface, brdf=args.brdf, samples=args.samples,
                              environment=args.environment)
    except FileExistsError as err:
        raise UsageError(str(err), hint="give a new --out") from err
    except (ValueError, KeyError, CalibrationError, FileNotFoundError) as err:
        raise DomeError(f"cannot render: {err.args[0] if err.args else err}; nothing was written") from err
    w, h = done["size_px"]
    print(f"rendered {w} x {h} ({done['covered_pixels']} face pixels) with {done['brdf']}"
          f"{'' if done['subsurface'] else ', no subsurface'} in {done['seconds']['total_s']:.1f} s: "
          f"{done['exr']} and {done['png']}")
    return {"ok": True, **done}


def _compare(args):
    if len(args.target) != 2:
        raise UsageError("dome render compare takes one SESSION", hint="dome render compare SESSION --out DIR")
    if args.calibration or args.size or args.no_subsurface or args.brdf != "ts" or args.environment:
        raise UsageError("dome render compare uses the session's calibration, the photograph's size, subsurface "
                         "on and all three BRDFs", hint="leave out --calibration, --size, --no-subsurface, --brdf, --environment")
    from skin_model.errors import CalibrationError
    from skin_model.io.session import SessionDataError
    from skin_model.render.session_compare import compare_session
    try:
        doc = compare_session(args.target[1], args.out, args.camera, args.led, args.samples)
    except FileExistsError as err:
        raise UsageError(str(err), hint="give a new --out") from err
    except (ValueError, KeyError, CalibrationError, FileNotFoundError, SessionDataError) as err:
        raise DomeError(f"cannot compare: {err.args[0] if err.args else err}; nothing was written") from err
    print(f"camera {doc['camera']}, {doc['light']}, {doc['usable_pixels']} pixels; regions from {doc['regions_from']}")
    for brdf, rows in doc["rows"].items():
        whole = next(r for r in rows if r["region"] == "all")
        print(f"  {brdf:>10}: bias {100 * whole['bias']:+.1f} %, rel. RMS {100 * whole['rel_rms']:.1f} %, "
              f"highlights {100 * whole['highlight_rel_rms']:.1f} % ({doc['seconds'][brdf]:.1f} s)")
    print(f"table: {Path(args.out) / 'compare.md'} and compare.json")
    return {"ok": True, **doc}
