"""A day on one daemon, shortened for CI (issue 25): memory flat, descriptors and threads returned.

``dome daemon serve --sim`` (its own process) runs captures back to back,
with an abort, a resume, a refused second capture, a WebSocket client that
drops without closing and a session validation between them
(:mod:`dome_host.bench.daemon_soak`); the longer run is ``bench/daemon_soak.py``,
its figures in docs/performance.md.
"""

from __future__ import annotations

import pytest

from dome_host.bench.daemon_soak import SoakPlan, growth, soak

pytestmark = pytest.mark.slow

CAPTURES = 7
WARMUP = 2        # the first captures import and allocate what every later one reuses
# The bench's 50-capture run shows the growth after warm-up at a fraction of a MiB a capture
# (docs/performance.md); the leak this guards against was a whole capture's frames each time
# (tens of MiB at these sizes too, as every capture's rendered frames stayed referenced).  Over
# the 5 captures after warm-up, 8 MiB in all is allowed: the allocator's arenas settle in steps
# of a few MiB, and a leak of 2 MiB a capture or more would pass it.
RSS_SPAN_MIB = 8.0


def test_a_day_of_captures_leaves_the_daemon_as_it_was(tmp_path):
    result = soak(tmp_path, SoakPlan(captures=CAPTURES, rig_options={"n_leds": 10, "size_px": 48}),
                  progress=lambda row: None)
    rows = result["rows"]
    assert len(rows) == CAPTURES and all(r["frames"] > 0 for r in rows)
    g = growth(rows, WARMUP)
    assert g["rss_max_mib"] - g["rss_first_mib"] < RSS_SPAN_MIB, rows
    assert g["fds"][1] == g["fds"][0], rows                  # every descriptor a capture opened is closed
    assert g["threads"][1] == g["threads"][0], rows          # and every thread it started has ended
    assert result["daemon_exit"] == 0
