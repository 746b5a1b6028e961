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
ROUNDS = 3


def test_the_daemon_socket_hands_out_connections_with_nagle_off():
    listener = bind_socket("127.0.0.1", 0)
    with listener, socket.create_connection(listener.getsockname()) as client:
        accepted, _ = listener.accept()
        with accepted:
            assert accepted.proto == socket.IPPROTO_TCP          # asyncio sets TCP_NODELAY only then
            assert accepted.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY)


def _median_s(conn: http.client.HTTPConnection, path: str) -> float:
    took = []
    for _ in range(REQUESTS):
        t0 = time.perf_counter()
        conn.request("GET", path)
        reply = conn.getresponse()
        reply.read()
        took.append(time.perf_counter() - t0)
        assert reply.status == 200 and not reply.will_close
    return statistics.median(took)


@pytest.mark.parametrize("path", ["/api/state", "/openapi.json", "/"])
def test_a_small_request_answers_in_a_few_milliseconds(tmp_path, path):
    """The median of 30 requests under 5 ms in at least one of three rounds: the stall is
    systematic (every reply, every round), while a burst of other load on a shared 2-core machine
    (CI beside a demo saw it once) passes in a quieter round."""
    with BackgroundServer(tmp_path / "store", None) as server:
        host, port = server.url.removeprefix("http://").rsplit(":", 1)
        conn = http.client.HTTPConnection(host, int(port), timeout=10)   # one keep-alive client
        conn.request("GET", path)                        # the first builds the OpenAPI document
        conn.getresponse().read()
        medians = []
        for _ in range(ROUNDS):
            medians.append(_median_s(conn, path))
            if medians[-1] < MEDIAN_BOUND_S:
                break
        conn.close()
    assert min(medians) < MEDIAN_BOUND_S, f"{path}: medians {[round(m * 1e3, 1) for m in medians]} ms " \
                                         f"over {REQUESTS} requests"
