"""``dome stats build|report|query``: the reflectance database and Section 7's analysis.

``build`` collects every processed subject of a store into a database folder
(:mod:`dome_host.store.reflectance_database`: the newest face model of each
subject, its region map, and the condition, age, gender and skin type its
session recorded at capture, else the catalog's);
``report`` writes Tables 1-2 and Figs. 14-16 of Weyrich 2006 from it;
``query`` answers what the paper's applet did: the averages of a group.
"""

from __future__ import annotations

import json
from pathlib import Path

from dome_formats.subject import CONDITIONS
from dome_host.commands.options import add_store_argument
from dome_host.errors import DomeError, UsageError


def register(nouns) -> None:
    parser = nouns.add_parser("stats", help="the reflectance database and population statistics")
    verbs = parser.add_subparsers(dest="verb", metavar="VERB")
    verbs.required = True
    build = verbs.add_parser("build", help="collect the store's processed subjects into a database")
    add_store_argument(build)
    build.add_argument("--out", required=True, help="new database folder")
    build.set_defaults(handler=_build)
    report = verbs.add_parser("report", help="Tables 1-2 and Figs. 14-16 of a database")
    report.add_argument("db", help="database folder (from dome stats build)")
    report.add_argument("--out", required=True, help="new folder for analysis.json and report.html")
    report.add_argument("--bootstrap", type=int, default=1000,
                        help="bootstrap resamples for the CCA interval (default 1000)")
    report.set_defaults(handler=_report)
    query = verbs.add_parser("query", help="average parameters and histograms of a group")
    query.add_argument("db", help="database folder")
    query.add_argument("--gender", choices=("M", "F"))
    query.add_argument("--age-min", type=float, dest="age_min_years")
    query.add_argument("--age-max", type=float, dest="age_max_years")
    query.add_argument("--skin-type", type=int, choices=range(1, 7))
    query.add_argument("--condition", choices=CONDITIONS)
    query.set_defaults(handler=_query)


def _read_db(folder):
    from skin_model.stats.database import read_database
    try:
        return read_database(folder)
    except (OSError, ValueError) as err:
        raise DomeError(f"cannot read the database: {err}",
                        hint="give a folder written by dome stats build") from err


def _build(args):
    from dome_host.store.reflectance_database import collect_records
    from skin_model.stats.database import write_database

    store, out = Path(args.store), Path(args.out)
    if out.exists():
        raise UsageError(f"{out} exists: a database is never overwritten",
                         hint="give a new folder with --out")
    if not (store / "catalog.sqlite").exists():
        raise DomeError(f"{store} has no catalog: it is not a session store",
                        hint="point --store (or $DOME_STORE) at the store the sessions are in")
    try:
        records, skipped, notes = collect_records(store)
    except ValueError as err:
        raise DomeError(f"cannot build the database: {err}; nothing was written",
                        hint="correct the subject in the catalog, then build again") from err
    if not records:
        raise DomeError(f"no subject of {store} has a processed session; nothing was written",
                        hint="run dome process on the sessions first")
    write_database(out, records)
    for line in skipped:
        print(f"skipped {line}")
    for line in notes:
        print(f"note: {line}")
    print(f"{len(records)} subjects in {out}")
    return {"ok": True, "output": str(out), "subjects": len(records), "skipped": skipped,
            "notes": notes}


def _report(args):
    from skin_model.stats.analysis import analyse
    from skin_model.stats.report import write_stats_report

    out = Path(args.out)
    if out.exists():
        raise UsageError(f"{out} exists: a report is never overwritten", hint="give a new --out")
    records = _read_db(args.db)
    result = analyse(records, n_boot=args.bootstrap)
    write_stats_report(out, result, records)
    cca = result["fig16_cca"]
    if "principal" in cca:
        lo, hi = cca["first_interval_95"]
        print(f"CCA first correlation {cca['principal'][0]:.3f} (95 % bootstrap {lo:.3f}-{hi:.3f}) "
              f"over {cca['subjects']} subjects")
    print(f"report in {out}/report.html")
    return {"ok": True, "output": str(out), "subjects": result["subjects"],
            "cca": {k: cca.get(k) for k in ("principal", "first_interval_95", "direct")}}


def _query(args):
    from skin_model.stats.query import Query, select, summarise

    q = Query(gender=args.gender, age_min_years=args.age_min_years,
              age_max_years=args.age_max_years, skin_type=args.skin_type,
              condition=args.condition)
    summary = summarise(select(_read_db(args.db), q))
    print(json.dumps({"n": summary["n"], "sigma_per_mm": summary["sigma_per_mm"]}))
    return summary
