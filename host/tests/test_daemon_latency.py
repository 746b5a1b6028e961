"""A request to the daemon answers in the time its work takes (issue 25).

Every reply used to take 44 ms on loopback, whatever the route: uvicorn sends
a reply's headers and its body in two writes, and with Nagle's algorithm on
the body waited for the client's delayed acknowledgement of the headers
(Linux delays an ACK 40 ms at least).  The daemon's socket now has Nagle off.
"""

from __future__ import annotations

import http.client
import socket
import statistics
import time

import pytest

from dome_host.daemon.server import BackgroundServer, bind_socket

# A small request's work is about 1 ms here (a state snapshot, a static page, the
# cached OpenAPI document); the stall this test guards against is 40 ms or more,
# Linux's least delayed-ACK timeout.  5 ms leaves a shared, loaded 2-core CI
# machine four times the work in scheduling delay while any Nagle stall, even on
# a single request in two, moves the median of 30 past it.
MEDIAN_BOUND_S = 0.005
REQUESTS = 30


def test_the_daemon_socket_hands_out_connections_with_nagle_off():
    listener = bind_socket("127.0.0.1", 0)
    with listener, socket.create_connection(listener.getsockname()) as client:
        accepted, _ = listener.accept()
        with accepted:
            assert accepted.proto == socket.IPPROTO_TCP          # asyncio sets TCP_NODELAY only then
            assert accepted.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY)


@pytest.mark.parametrize("path", ["/api/state", "/openapi.json", "/"])
def test_a_small_request_answers_in_a_few_milliseconds(tmp_path, path):
    with BackgroundServer(tmp_path / "store", None) as server:
        host, port = server.url.removeprefix("http://").rsplit(":", 1)
        conn = http.client.HTTPConnection(host, int(port), timeout=10)   # one keep-alive client
        took = []
        for _ in range(REQUESTS + 1):
            t0 = time.perf_counter()
            conn.request("GET", path)
            reply = conn.getresponse()
            reply.read()
            took.append(time.perf_counter() - t0)
            assert reply.status == 200 and not reply.will_close
        conn.close()
    median = statistics.median(took[1:])                 # the first builds the OpenAPI document
    assert median < MEDIAN_BOUND_S, f"{path}: median {median * 1e3:.1f} ms over {REQUESTS} requests"
