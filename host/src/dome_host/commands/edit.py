"""``dome edit MODEL --from OTHER``: move a face model's texture, colour or BRDF to another's."""

from __future__ import annotations

from pathlib import Path

from dome_host.errors import DomeError, UsageError


def register(nouns) -> None:
    parser = nouns.add_parser(
        "edit", help="transfer texture, skin colour or BRDF from one face model to another",
        description="Weyrich 2006, Sec. 8: the edited model is written to a new folder; the "
                    "source is never changed, and the translucency stays the source's.")
    parser.add_argument("model", help="folder of the face model to edit")
    parser.add_argument("--from", dest="other", required=True, metavar="MODEL",
                        help="folder of the face model to take the properties from")
    parser.add_argument("--out", required=True, help="new folder for the edited model")
    parser.add_argument("--texture", action="store_true",
                        help="transfer skin texture (steerable-pyramid histograms)")
    parser.add_argument("--colour", action="store_true", help="transfer skin colour")
    parser.add_argument("--brdf", action="store_true", help="transfer the BRDF parameters")
    parser.add_argument("--brdf-weight", type=float, default=1.0, metavar="T",
                        help="how far to move the BRDF histograms, 0..1 (default 1)")
    parser.add_argument("--colour-weight", type=float, default=1.0, metavar="T",
                        help="how far to move the colour histograms, 0..1 (default 1)")
    parser.add_argument("--regions", default=None, metavar="LABELS",
                        help="edit only these face regions, e.g. 2,6 (both models need "
                             "regions.exr)")
    parser.add_argument("--iterations", type=int, default=5,
                        help="texture matching iterations (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the texture noise")
    parser.set_defaults(handler=_edit)


def _regions(text):
    if text is None:
        return None
    try:
        return tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise UsageError(f"--regions {text!r} is not a list of integers",
                         hint="give region labels separated by commas, e.g. --regions 2,6")


def _read(folder, what):
    from skin_model.model.face_model import read_face_model
    path = Path(folder)
    if not (path / "model.json").is_file():
        raise DomeError(f"{folder} is not a face model folder (no model.json)",
                        hint=f"give the {what} as the face_model folder that dome process writes")
    try:
        return read_face_model(path)
    except (ValueError, KeyError, OSError) as err:
        raise DomeError(f"cannot read the {what} {folder}: {err}",
                        hint="the folder is damaged; process the session again") from err


def _edit(args):
    from skin_model.edit.face_edit import EditRequest, edit_face
    from skin_model.edit.preview import write_previews
    from skin_model.edit.region_map import read_region_map
    from skin_model.model.face_model import write_face_model

    out = Path(args.out)
    if out.exists():
        raise UsageError(f"{out} exists: an edit never overwrites",
                         hint="give a new folder with --out")
    wanted = _regions(args.regions)
    try:
        request = EditRequest(texture=args.texture, colour=args.colour, brdf=args.brdf,
                              brdf_weight=args.brdf_weight, colour_weight=args.colour_weight,
                              regions=wanted, iterations=args.iterations, seed=args.seed)
    except ValueError as err:
        raise UsageError(str(err), hint="choose --texture, --colour and/or --brdf") from err
    source, other = _read(args.model, "model to edit"), _read(args.other, "model --from")
    maps = (None, None)
    if wanted is not None:
        try:
            maps = (read_region_map(args.model, source.shape),
                    read_region_map(args.other, other.shape))
        except (FileNotFoundError, ValueError) as err:
            raise DomeError(str(err), hint="edit the whole face (leave out --regions), or give "
                                           "models with a region map") from err
    try:
        edited, report = edit_face(source, other, request, *maps)
    except ValueError as err:
        raise DomeError(f"the edit cannot be made: {err}; nothing was written") from err
    write_face_model(out, edited)
    write_previews(out, source.albedo, edited.albedo)
    print(f"edited model in {out} (previews: {out}/preview_before.png, preview_after.png)")
    if report.texture_distance_before is not None:
        print(f"texture histogram distance to {args.other}: "
              f"{report.texture_distance_before:.4f} before, "
              f"{report.texture_distance_after:.4f} after")
    return {"ok": True, "output": str(out), **report.to_dict()}
