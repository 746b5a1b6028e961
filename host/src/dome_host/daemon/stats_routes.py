"""The reflectance database browser: what the paper's applet did, served by the daemon.

Weyrich 2006, Sec. 7: "an interactive applet that outputs average parameter
values and histograms based on user choice for gender, age, and skin type".

=======================  ====================================================
``GET /stats``           the browser page (self-contained: no network needed)
``GET /api/stats/query`` the averages and albedo histograms of a group
=======================  ====================================================

The database (``dome stats build``) is read once when the daemon starts and
laid out as arrays (:class:`skin_model.stats.query.GroupIndex`); a query is
then a masked mean over them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from fastapi import FastAPI, Query
from fastapi.responses import HTMLResponse, JSONResponse

from dome_formats.subject import CONDITIONS
from dome_host.errors import EXIT_DATA, DomeError

PAGE = Path(__file__).resolve().parent.parent / "dashboard" / "stats.html"
CONDITION = Literal[CONDITIONS]


def load_records(folder) -> list:
    """The database's records, or a DomeError saying what to do."""
    from skin_model.stats.database import read_database
    try:
        return read_database(folder)
    except (OSError, ValueError) as err:
        raise DomeError(f"cannot load the reflectance database: {err}",
                        hint="give --stats-db a folder written by dome stats build") from err


def add_stats_routes(app: FastAPI, records: list | None, responses: dict, invalid: dict) -> None:
    """``/stats`` and ``/api/stats/query`` over ``records`` (None: no database loaded);
    ``responses`` are the guard's answers, ``invalid`` the 422 of a bad query."""
    from skin_model.stats.query import GroupIndex
    from skin_model.stats.query import Query as GroupQuery

    page = PAGE.read_bytes()
    index = None if records is None else GroupIndex(records)

    as_json = {"application/json": {"schema": {"$ref": "#/components/schemas/ErrorReply"}}}
    page_responses = {code: {"content": as_json, "description": r["description"]}
                      for code, r in responses.items()}

    @app.get("/stats", response_class=HTMLResponse, summary="the reflectance database browser",
             responses={200: {"content": {"text/html": {}}, "description": "the browser page"},
                        **page_responses})
    async def stats_page():
        return HTMLResponse(page, headers={"cache-control": "no-store"})

    @app.get("/api/stats/query", summary="average parameters and histograms of a group",
             responses={**responses, 404: {"description": "the daemon has no database loaded"},
                        422: invalid})
    async def stats_query(gender: Literal["M", "F"] | None = None,
                          age_min: float | None = Query(None, ge=0, le=130),
                          age_max: float | None = Query(None, ge=0, le=130),
                          skin_type: int | None = Query(None, ge=1, le=6),
                          condition: CONDITION | None = None):
        if records is None:
            return JSONResponse({"ok": False, "error": "no reflectance database is loaded",
                                 "hint": "start the daemon with --stats-db FOLDER "
                                         "(from dome stats build)", "code": EXIT_DATA},
                                status_code=404)
        group = GroupQuery(gender=gender, age_min_years=age_min, age_max_years=age_max,
                           skin_type=skin_type, condition=condition)
        return {"ok": True, "database_subjects": len(records), **index.summarise(group)}
