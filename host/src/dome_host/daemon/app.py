"""The daemon's HTTP and WebSocket API, and the dashboard it serves.

=======================  ====================================================
``GET  /``               the technician's dashboard (static page)
``GET  /api/state``      daemon and capture state (progress, ETA, faults, ...)
``POST /api/capture``    start a capture: ``{"subject": "S0042", ...}`` or a
                         resume: ``{"resume": "<uid prefix or folder>"}``
``POST /api/abort``      stop the running capture (every LED off, frames kept)
``GET  /api/sessions``   the catalog's sessions
``GET  /api/sessions/X`` one session (``?validate=true`` checks its folder)
``WS   /ws/state``       the state above, pushed whenever it changes
=======================  ====================================================

With a token every request, the WebSocket handshake included, must carry
``Authorization: Bearer <token>``; a request without it is refused (401,
or WebSocket close code 1008) before it reaches any handler.
"""

from __future__ import annotations

import asyncio
import hmac
import json
from pathlib import Path

from fastapi import FastAPI, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from dome_host.catalog import StaleCalibration
from dome_host.daemon.service import DaemonService, request_from_json
from dome_host.errors import DomeError, UsageError

DASHBOARD = Path(__file__).resolve().parent.parent / "dashboard"
PUSH_POLL_S = 0.1
PUSH_KEEPALIVE_S = 2.0


class BearerAuth:
    """ASGI middleware: refuse any HTTP request or WebSocket without the bearer token."""

    def __init__(self, app, token: str):
        self.app = app
        self.expected = f"Bearer {token}".encode()

    async def __call__(self, scope, receive, send):
        if scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        given = dict(scope.get("headers") or ()).get(b"authorization", b"")
        if hmac.compare_digest(given, self.expected):
            return await self.app(scope, receive, send)
        if scope["type"] == "websocket":
            await receive()                      # the websocket.connect event
            await send({"type": "websocket.close", "code": 1008})
            return
        body = json.dumps({"ok": False, "error": "this daemon requires 'Authorization: Bearer <token>'",
                           "code": 2}).encode()
        await send({"type": "http.response.start", "status": 401,
                    "headers": [(b"content-type", b"application/json"),
                                (b"www-authenticate", b"Bearer")]})
        await send({"type": "http.response.body", "body": body})


def _status_of(err: DomeError) -> int:
    if isinstance(err, StaleCalibration):
        return 409
    if isinstance(err, UsageError):
        return 409 if "already" in err.message else 400
    return 500


def create_app(service: DaemonService, token: str | None = None) -> FastAPI:
    app = FastAPI(title="facedome daemon", docs_url=None, redoc_url=None, openapi_url=None)

    @app.exception_handler(DomeError)
    async def dome_error(_request: Request, err: DomeError):
        return JSONResponse({"ok": False, "error": err.message, "hint": err.hint, "code": err.code},
                            status_code=_status_of(err))

    @app.get("/")
    async def index():
        return FileResponse(DASHBOARD / "index.html", headers={"cache-control": "no-store"})

    @app.get("/api/state")
    async def state():
        return service.state()

    @app.post("/api/capture")
    async def capture(request: Request):
        try:
            body = await request.json()
        except ValueError:
            raise UsageError("the capture request is not JSON") from None
        if not isinstance(body, dict):
            raise UsageError("the capture request must be a JSON object")
        return service.start_capture(request_from_json(body))

    @app.post("/api/abort")
    async def abort():
        return service.abort()

    @app.get("/api/sessions")
    async def sessions():
        return {"sessions": service.sessions()}

    @app.get("/api/sessions/{ref}")
    async def session(ref: str, validate: bool = False):
        return await asyncio.to_thread(service.session, ref, validate)

    @app.websocket("/ws/state")
    async def ws_state(ws: WebSocket):
        await ws.accept()
        sent_version, sent_at = None, 0.0
        loop = asyncio.get_running_loop()
        try:
            while True:
                snap = service.state()
                version = (snap["daemon"]["version"], snap["capture"]["version"])
                if version != sent_version or loop.time() - sent_at > PUSH_KEEPALIVE_S:
                    await ws.send_text(json.dumps(snap, default=float))
                    sent_version, sent_at = version, loop.time()
                await asyncio.sleep(PUSH_POLL_S)
        except (WebSocketDisconnect, RuntimeError):
            return

    app.mount("/static", StaticFiles(directory=DASHBOARD), name="static")
    if token:
        return BearerAuth(app, token)
    return app
