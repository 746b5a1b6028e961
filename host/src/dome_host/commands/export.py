"""``dome export PACKAGE --to usd|mitsuba|gltf --out DIR``: the face model for other renderers.

Parsing and printing only; the work is :func:`skin_model.export.package_export.export_package`
(docs/rendering.md, "Exports").
"""

from __future__ import annotations

from dome_host.errors import DomeError, UsageError


def register(nouns) -> None:
    parser = nouns.add_parser(
        "export", help="write a face model as OpenUSD + MaterialX, a Mitsuba 3 scene or glTF 2.0",
        description="dome export PACKAGE --to usd|mitsuba|gltf --out DIR writes the face model package's mesh "
                    "and maps in another renderer's format, with the mapping from the skin model's "
                    "parameters stated in DIR/export.json and docs/rendering.md. The Mitsuba scene carries "
                    "the dome's calibrated cameras (sensors) and LEDs (one scene per LED): give --calibration.")
    parser.add_argument("package", metavar="PACKAGE", help="a face_model folder (derivatives/<run>/face_model)")
    parser.add_argument("--to", required=True, choices=("usd", "mitsuba", "gltf"), help="the format")
    parser.add_argument("--out", required=True, metavar="DIR", help="a new folder to write")
    parser.add_argument("--calibration", metavar="SET",
                        help="calibration set folder (cameras.json, lights.json); needed by --to mitsuba")
    parser.set_defaults(handler=_export)


def _export(args):
    if args.to == "mitsuba" and args.calibration is None:
        raise UsageError("dome export --to mitsuba needs --calibration SET",
                         hint="the set's cameras become the scene's sensors and its LEDs its emitters")
    from skin_model.errors import CalibrationError
    from skin_model.export.package_export import export_package
    try:
        done = export_package(args.package, args.to, args.out, args.calibration)
    except FileExistsError as err:
        raise UsageError(str(err), hint="give a new --out") from err
    except (ValueError, KeyError, CalibrationError, FileNotFoundError) as err:
        raise DomeError(f"cannot export: {err.args[0] if err.args else err}; the package is unchanged") from err
    if args.to == "mitsuba":
        print(f"Mitsuba 3 scene in {done['out']}: {len(done['scenes'])} scenes (one per LED), "
              f"sensors {', '.join(done['sensors'])}; subsurface omitted ({done['subsurface_omitted']['why']})")
    elif args.to == "gltf":
        print(f"glTF 2.0 in {done['out']}/{done['file']} with {len(done['images'])} textures; "
              f"lobe weight 4 s rho_s median {done['specular_weight_median']:.2f} (specular colour factor "
              f"{done['specular_color_factor']:.2f}); "
              f"left out: {', '.join(done['left_out'])}")
    else:
        print(f"OpenUSD + MaterialX (OpenPBR Surface) in {done['out']}: {', '.join(done['files'])}; "
              f"left out: {', '.join(done['left_out'])}")
    return {"ok": True, **done}
