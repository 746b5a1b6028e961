"""The daemon's front door: who may talk to it, from which page, and with what body.

An ASGI middleware in front of every HTTP request and WebSocket handshake.
In order:

1. **Host**: the ``Host`` header must name the daemon's own address (a DNS
   rebinding page reaches 127.0.0.1 under a foreign name): 403 otherwise.
2. **Origin**: a browser says which page a request comes from; only the
   dashboard's own origin may POST or open the WebSocket (``Origin`` absent,
   as from curl or a script, is allowed; ``Origin: null`` and
   ``Sec-Fetch-Site: cross-site`` are not): 403 otherwise.
3. **Token** (when the daemon has one): ``Authorization: Bearer <token>``
   or the session cookie that ``GET /?token=...`` or ``POST /api/login``
   sets once (HttpOnly, SameSite=Strict); 401 otherwise, with a login page
   for a browser that asks for ``/``.
4. **Body**: a request with a body must say ``Content-Type:
   application/json`` (415 otherwise), and is read up to
   :data:`MAX_BODY_BYTES` and no further (413, from ``Content-Length``
   before a byte is read, or as soon as a chunked body passes the limit);
   a body that is not JSON, or nests deeper than :data:`MAX_JSON_DEPTH`,
   gets a 422 before any handler parses it.
"""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
import json
import os
import socket
from http.cookies import CookieError, SimpleCookie
from pathlib import Path
from urllib.parse import parse_qs

MAX_BODY_BYTES = 64 * 1024          # a capture request of 150 LEDs is under 2 KiB
MAX_JSON_DEPTH = 8                  # the deepest request document (CaptureBody) nests 2
COOKIE = "dome_session"
COOKIE_MAX_AGE_S = 12 * 3600        # one working day; then the token is asked for again
LOGIN_PATH = "/api/login"
LOGIN_PAGE = Path(__file__).resolve().parent.parent / "dashboard" / "login.html"
BODY_METHODS = {"POST", "PUT", "PATCH", "DELETE"}
HOSTS_ENV = "DOME_DAEMON_ALLOWED_HOSTS"     # more names for this machine, comma-separated
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1")


def host_port(name: str, port: int) -> str:
    """``name:port``, with an IPv6 address in brackets as a Host header writes it."""
    name = name.strip("[]")
    return f"[{name}]:{port}" if ":" in name else f"{name}:{port}"


def allowed_hosts(host: str, port: int) -> list[str]:
    """The ``Host`` values a daemon bound to ``host``:``port`` answers to.

    Loopback answers under each of its names; a wildcard bind (0.0.0.0, ::)
    under this machine's name and addresses too; ``$DOME_DAEMON_ALLOWED_HOSTS``
    adds names (a DNS alias, a reverse proxy's ``host:port``).
    """
    host = host.strip("[]")
    names = {host}
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        address = None
    if host == "localhost" or (address is not None and address.is_loopback):
        names.update(LOOPBACK_NAMES)
    if address is not None and address.is_unspecified:
        names.update(LOOPBACK_NAMES)
        names.update({socket.gethostname(), socket.getfqdn()})
        try:
            names.update(info[4][0] for info in socket.getaddrinfo(socket.gethostname(), None))
        except OSError:
            pass
    found = {host_port(n, port) for n in names if n}
    if port == 80:
        found.update(h.rsplit(":", 1)[0] for h in list(found))
    for extra in filter(None, (x.strip() for x in os.environ.get(HOSTS_ENV, "").split(","))):
        found.add(extra if extra.rsplit(":", 1)[-1].isdigit() and not extra.endswith("]")
                  else host_port(extra, port))
    return sorted(found)


def session_cookie_value(token: str) -> str:
    """The cookie a token buys: an HMAC of it, so the cookie never reveals the token."""
    return hmac.new(token.encode(), b"facedome dashboard session", hashlib.sha256).hexdigest()


def set_cookie_header(token: str | None) -> tuple[bytes, bytes]:
    """``Set-Cookie`` for a login (``token``) or a logout (``None``)."""
    if token is None:
        return b"set-cookie", f"{COOKIE}=; Max-Age=0; Path=/; HttpOnly; SameSite=Strict".encode()
    return b"set-cookie", (f"{COOKIE}={session_cookie_value(token)}; Max-Age={COOKIE_MAX_AGE_S}; "
                           "Path=/; HttpOnly; SameSite=Strict").encode()


def json_depth_ok(value, limit: int) -> bool:
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, (dict, list)):
            if depth > limit:
                return False
            children = item.values() if isinstance(item, dict) else item
            stack.extend((child, depth + 1) for child in children)
    return True


def _refuse_constant(name: str):
    raise ValueError(f"{name} is not JSON")


class RequestGuard:
    """ASGI middleware: Host and Origin allow-list, token or cookie, JSON bodies of bounded size."""

    def __init__(self, app, allowed_hosts, token: str | None = None,
                 max_body_bytes: int = MAX_BODY_BYTES):
        self.app = app
        self.hosts = {h.lower() for h in allowed_hosts}
        self.origins = {f"{scheme}://{h}" for h in self.hosts for scheme in ("http", "https")}
        self.token = token
        self.bearer = f"Bearer {token}".encode() if token else None
        self.cookie = session_cookie_value(token).encode() if token else None
        self.max_body_bytes = max_body_bytes

    async def __call__(self, scope, receive, send):
        if scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        headers = {}
        for key, value in scope.get("headers") or ():
            headers.setdefault(key.lower(), value)
        problem = self._foreign(headers)
        if problem:
            return await self._refuse(scope, receive, send, 403, problem, 2)
        if self.token and not self._authorised(headers):
            if scope["type"] == "http" and scope["path"] == "/" and "token" in parse_qs(
                    scope.get("query_string", b"").decode("latin-1")):
                return await self._token_login(scope, send)
            if not (scope["type"] == "http" and scope["path"] == LOGIN_PATH):
                return await self._unauthorised(scope, receive, send, headers)
        if scope["type"] == "websocket" or scope["method"] not in BODY_METHODS:
            return await self.app(scope, receive, send)
        return await self._with_body(scope, receive, send, headers)

    # ---- who

    def _foreign(self, headers: dict) -> str | None:
        host = headers.get(b"host", b"").decode("latin-1").lower()
        if host not in self.hosts:
            return (f"this daemon answers only to {', '.join(sorted(self.hosts))}, not to Host "
                    f"{host or '(none)'!r}")
        origin = headers.get(b"origin")
        if origin is not None and origin.decode("latin-1").lower() not in self.origins:
            return f"requests from the page {origin.decode('latin-1')!r} are refused: only the dashboard may call"
        if headers.get(b"sec-fetch-site", b"").lower() == b"cross-site":
            return "a cross-site request is refused: only the dashboard may call"
        return None

    def _authorised(self, headers: dict) -> bool:
        given = headers.get(b"authorization", b"")
        if hmac.compare_digest(given, self.bearer):
            return True
        jar = SimpleCookie()
        try:
            jar.load(headers.get(b"cookie", b"").decode("latin-1"))
        except CookieError:      # a malformed Cookie header is just no cookie
            return False
        morsel = jar.get(COOKIE)
        return morsel is not None and hmac.compare_digest(morsel.value.encode(), self.cookie)

    async def _token_login(self, scope, send):
        given = parse_qs(scope.get("query_string", b"").decode("latin-1")).get("token", [""])[0]
        if not hmac.compare_digest(given.encode(), self.token.encode()):
            return await self._reply(send, 401, _error("the token in the address is wrong", 2,
                                                       "ask whoever runs the daemon for its token"))
        # the token leaves the address bar at once: the browser keeps only the cookie
        await send({"type": "http.response.start", "status": 303,
                    "headers": [(b"location", b"/"), set_cookie_header(self.token),
                                (b"cache-control", b"no-store"), (b"content-length", b"0")]})
        await send({"type": "http.response.body", "body": b""})

    async def _unauthorised(self, scope, receive, send, headers):
        if scope["type"] == "http" and scope["path"] == "/" and b"text/html" in headers.get(b"accept", b""):
            page = LOGIN_PAGE.read_bytes()
            await send({"type": "http.response.start", "status": 401,
                        "headers": [(b"content-type", b"text/html; charset=utf-8"),
                                    (b"cache-control", b"no-store"),
                                    (b"content-length", str(len(page)).encode())]})
            await send({"type": "http.response.body", "body": page})
            return
        return await self._refuse(scope, receive, send, 401,
                                  "this daemon requires its token: 'Authorization: Bearer <token>' "
                                  "or the session cookie of a login", 2)

    # ---- what

    async def _with_body(self, scope, receive, send, headers):
        length = headers.get(b"content-length")
        chunked = b"chunked" in headers.get(b"transfer-encoding", b"").lower()
        try:
            declared = int(length) if length is not None else None
        except ValueError:
            return await self._reply(send, 400, _error("the Content-Length header is not a number", 2))
        if not chunked and not declared:
            return await self.app(scope, receive, send)
        kind = headers.get(b"content-type", b"").split(b";")[0].strip().lower()
        if kind != b"application/json":
            return await self._reply(send, 415, _error(
                f"the body is {kind.decode('latin-1') or 'untyped'}; this daemon reads only "
                "application/json", 2, "send the request as JSON with 'Content-Type: application/json'"))
        too_big = _error(f"the body is larger than {self.max_body_bytes} bytes; nothing was read "
                         "past that", 2, "a capture request is a small JSON document")
        if declared is not None and declared > self.max_body_bytes:
            return await self._reply(send, 413, too_big)
        body = bytearray()
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            body += message.get("body", b"")
            if len(body) > self.max_body_bytes:
                return await self._reply(send, 413, too_big)
            if not message.get("more_body", False):
                break
        try:
            doc = json.loads(body, parse_constant=_refuse_constant)
            deep = not json_depth_ok(doc, MAX_JSON_DEPTH)
        except RecursionError:
            deep = True
        except ValueError as exc:
            return await self._reply(send, 422, _error(f"the body is not JSON: {exc}", 2))
        if deep:
            return await self._reply(send, 422, _error(
                f"the body nests deeper than {MAX_JSON_DEPTH} levels; no request of this daemon does", 2))
        return await self.app(scope, _replay(bytes(body), receive), send)

    # ---- replies

    async def _refuse(self, scope, receive, send, status: int, message: str, code: int):
        if scope["type"] == "websocket":
            await receive()                      # the websocket.connect event
            await send({"type": "websocket.close", "code": 1008, "reason": message[:120]})
            return
        await self._reply(send, status, _error(message, code))

    @staticmethod
    async def _reply(send, status: int, doc: dict, extra_headers=()):
        body = json.dumps(doc).encode()
        headers = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                   (b"connection", b"close"), *extra_headers]
        if status == 401:
            headers.append((b"www-authenticate", b"Bearer"))
        await send({"type": "http.response.start", "status": status, "headers": headers})
        await send({"type": "http.response.body", "body": body})


def _error(message: str, code: int, hint: str = "") -> dict:
    return {"ok": False, "error": message, "hint": hint, "code": code}


def _replay(body: bytes, receive):
    """The body read already, then the connection's own events (a disconnect, when it comes)."""
    sent = False

    async def replay():
        nonlocal sent
        if not sent:
            sent = True
            return {"type": "http.request", "body": body, "more_body": False}
        return await receive()
    return replay
