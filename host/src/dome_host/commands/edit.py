"""``dome edit MODEL --from OTHER`` or ``--toward-group GROUP --db DB``: move a face model's texture,
colour or BRDF towards another face's, or its BRDF towards a population group's."""

from __future__ import annotations

from pathlib import Path

from dome_host.errors import DomeError, UsageError


def register(nouns) -> None:
    parser = nouns.add_parser(
        "edit", help="transfer texture, skin colour or BRDF from one face model to another, or move "
                     "the BRDF towards a population group",
        description="Weyrich 2006, Sec. 8: the edited model is written to a new folder; the "
                    "source is never changed, and the translucency stays the source's.")
    parser.add_argument("model", help="folder of the face model to edit")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--from", dest="other", metavar="MODEL",
                        help="folder of the face model to take the properties from")
    source.add_argument("--toward-group", metavar="GROUP",
                        help="move the BRDF towards a population group of --db, e.g. "
                             "'gender=f,age=20-40,skin_type=II' (keys gender, age, skin_type, "
                             "condition)")
    parser.add_argument("--db", metavar="DB",
                        help="the reflectance database (dome stats build) of --toward-group")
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


def _region_map(folder, shape, needed: bool):
    from skin_model.edit.region_map import read_region_map
    try:
        return read_region_map(folder, shape)
    except FileNotFoundError as err:
        if needed:
            raise DomeError(str(err), hint="edit the whole face (leave out --regions), or give "
                                           "models with a region map") from err
        return None
    except ValueError as err:
        raise DomeError(str(err), hint="the region map is damaged; write it again") from err


def _toward_group(args, request, source):
    from skin_model.edit.face_edit import edit_toward_group
    from skin_model.stats.database import read_database
    from skin_model.stats.group_target import group_target
    from skin_model.stats.query import parse_group

    if args.db is None:
        raise UsageError("--toward-group needs the database the group is in",
                         hint="add --db DB (a folder written by dome stats build)")
    try:
        query = parse_group(args.toward_group)
    except ValueError as err:
        raise UsageError(f"--toward-group {args.toward_group!r}: {err}",
                         hint="give e.g. --toward-group 'gender=f,age=20-40,skin_type=II'") from err
    try:
        records = read_database(args.db)
    except (OSError, ValueError) as err:
        raise DomeError(f"cannot read the database: {err}",
                        hint="give --db a folder written by dome stats build") from err
    regions = _region_map(args.model, source.shape, needed=request.regions is not None)
    try:
        target = group_target(records, query, source.brdf_model, request.regions)
        edited, report = edit_toward_group(source, target.histograms, request, regions,
                                           target.description, target.members)
    except ValueError as err:
        raise DomeError(f"the edit cannot be made: {err}; nothing was written",
                        hint="widen the group (dome stats query shows who is in it)") from err
    print(f"moved towards {target.description}: {len(target.members)} subjects of {args.db}")
    return edited, report


def _edit(args):
    from skin_model.edit.edited_package import write_edited_package
    from skin_model.edit.face_edit import EditRequest, edit_face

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
    if args.toward_group is not None and (args.texture or args.colour):
        raise UsageError("--toward-group moves the BRDF only: the database holds no albedo maps "
                         "to take texture or colour from", hint="use --brdf, or --from MODEL")
    if args.db is not None and args.toward_group is None:
        raise UsageError("--db is the database of --toward-group", hint="add --toward-group GROUP")
    source = _read(args.model, "model to edit")
    if args.toward_group is not None:
        edited, report = _toward_group(args, request, source)
    else:
        other = _read(args.other, "model --from")
        maps = (None, None)
        if wanted is not None:
            maps = (_region_map(args.model, source.shape, True),
                    _region_map(args.other, other.shape, True))
        try:
            edited, report = edit_face(source, other, request, *maps)
        except ValueError as err:
            raise DomeError(f"the edit cannot be made: {err}; nothing was written") from err
    write_edited_package(out, args.model, source, edited)
    print(f"edited model in {out} (previews: {out}/preview_before.png, preview_after.png); "
          f"render before and after with dome render on {args.model} and {out}")
    if report.texture_distance_before is not None:
        print(f"texture histogram distance to {args.other}: "
              f"{report.texture_distance_before:.4f} before, "
              f"{report.texture_distance_after:.4f} after")
    return {"ok": True, "output": str(out), **report.to_dict()}
