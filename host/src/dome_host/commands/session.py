"""``dome session list|show|validate|resume``: the store's sessions, checked and completed.

``validate`` holds a session folder to the store's rule (a frame is stored
if and only if the ledger has an ``ok`` line for it) and exits 3 when it
finds missing, duplicated or corrupt frames; ``resume`` re-shoots exactly
the frames a session misses, on the rig a provider gives.
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

from dome_formats.ledger import read_ledger, session_state
from dome_formats.session import MANIFEST_FILE
from dome_host.catalog import Catalog
from dome_host.commands.capture import run_job
from dome_host.commands.options import add_store_argument, existing_store
from dome_host.errors import DomeError
from dome_host.rigs.providers import add_rig_arguments
from dome_host.session.job import CaptureRequest
from dome_host.session.resume import missing_frames
from dome_host.session.validate import SessionInvalid, validate_session


def register(nouns) -> None:
    parser = nouns.add_parser("session", help="list, show, validate and resume stored sessions")
    verbs = parser.add_subparsers(dest="verb", metavar="VERB")
    verbs.required = True
    ls = verbs.add_parser("list", help="the sessions in the store's catalog")
    add_store_argument(ls)
    ls.add_argument("--subject", help="only this subject's sessions")
    ls.add_argument("--status", choices=("capturing", "complete", "incomplete"))
    ls.set_defaults(handler=session_list)
    for verb, handler, text in (("show", session_show, "one session's manifest summary"),
                                ("validate", session_validate,
                                 "check every ledger line against raw.zarr and the manifest")):
        sub = verbs.add_parser(verb, help=text)
        add_store_argument(sub)
        sub.add_argument("session", help="uid (or its first characters) or the session folder")
        sub.set_defaults(handler=handler)
    resume = verbs.add_parser("resume", help="re-shoot only the frames a session misses")
    add_store_argument(resume)
    add_rig_arguments(resume)
    resume.add_argument("session", help="uid (or its first characters) or the session folder")
    resume.add_argument("--max-repair-passes", type=int, default=2)
    resume.set_defaults(handler=session_resume)


def _find(args) -> dict:
    catalog = Catalog(existing_store(args.store))
    catalog.sync()
    return catalog.find_session(args.session)


@contextlib.contextmanager
def _reading(folder, kept: str):
    """A damaged ``session.json`` or ledger line as a sentence (exit 3) instead of a traceback."""
    try:
        bad = read_ledger(Path(folder)).bad_lines
        if bad:
            raise ValueError(f"line {', '.join(map(str, bad[:5]))} of events.jsonl does not parse")
        yield
    except ValueError as exc:
        raise DomeError(f"the session {folder} has a damaged line in events.jsonl or session.json "
                        f"({exc}); {kept}",
                        hint=f"'dome session validate {folder}' counts the bad ledger lines; "
                             "keep a copy of the folder and report it") from exc


def session_list(args) -> dict:
    catalog = Catalog(existing_store(args.store))
    catalog.sync()
    rows = catalog.sessions(subject=args.subject, status=args.status)
    for r in rows:
        override = " (stale calibration overridden)" if r["calibration_override"] else ""
        print(f"{r['uid'][:8]}  {r['subject']:<10} {r['time'][:19]}  {r['status']:<10} "
              f"{r['frames'] if r['frames'] is not None else '-':>5} frames  {r['path']}{override}")
    if not rows:
        print(f"no sessions in {args.store}")
    return {"ok": True, "sessions": rows}


def session_show(args) -> dict:
    row = _find(args)
    with _reading(row["folder"], "the session is unchanged"):
        manifest = session_state(Path(row["folder"])).view()
        missing = len(missing_frames(Path(row["folder"])))
    calib = manifest.get("calibration") or {}
    print(f"session {manifest['uid']}  subject {manifest['subject']}  {manifest['time']}")
    print(f"  status {manifest['status']}, {missing} frames missing; folder {row['folder']}")
    print(f"  plan: {len(manifest['plan']['leds'])} LEDs x {len(manifest['plan']['exposures_us'])} "
          f"exposures ({manifest['plan']['order']}), {len(manifest['cameras'])} cameras")
    print(f"  calibration {calib.get('uid')}"
          + (f" -- stale, overridden: {calib['override']['reason']}" if calib.get("override") else ""))
    return {"ok": True, "session": row, "manifest": {k: v for k, v in manifest.items() if k != "steps"},
            "missing": missing}


def session_validate(args) -> dict:
    candidate = Path(args.session)
    folder = candidate if (candidate / MANIFEST_FILE).exists() else Path(_find(args)["folder"])
    report = validate_session(folder)
    print(f"{folder}: {report['stored']}/{report['expected']} frames stored; {report['missing']} missing, "
          f"{report['duplicated']} duplicated, {report['corrupt']} corrupt, "
          f"{report['bad_ledger_lines']} bad ledger lines, {report['unrecorded_chunks']} unrecorded chunks")
    for problem in report["problems"]:
        print(f"  {problem}")
    if not report["ok"]:
        if args.json:
            print(json.dumps(report))      # the report, then the error document as the last line
        raise SessionInvalid(
            f"session {report['uid']} is not complete and consistent", hint=(
                "resume it to re-shoot the missing frames (dome session resume); corrupt or duplicated "
                "frames mean the folder was changed after capture: keep a copy and report it"))
    print("complete and consistent")
    return report


def session_resume(args) -> dict:
    row = _find(args)
    with _reading(row["folder"], "nothing was re-shot and the session is unchanged"):
        missing_frames(Path(row["folder"]))           # the ledger is read whole before any light
    return run_job(args, CaptureRequest(resume=row["folder"], max_repair_passes=args.max_repair_passes))
