"""A property-based fuzz of the daemon's published OpenAPI document (schemathesis), in ``make test``.

The daemon runs as it does for a technician: uvicorn on 127.0.0.1 at a port
of its own, the simulated rig, a store with a fresh calibration.  For every
operation of ``/openapi.json`` schemathesis generates requests that fit the
schema (positive) and requests that break it (negative), sends them over
the socket and checks each answer with its default checks: no 5xx, every
status code, content type, header and body as the document says, schema-
breaking requests refused.  A generated capture that is valid does start
(that is the point), so each one is aborted and waited for at once: every
LED off, the session kept as ``incomplete``, and the next case finds the
daemon idle.

Bounds: :data:`EXAMPLES` cases per operation and mode (derandomized, so a
run is repeatable), and a wall-clock budget :data:`BUDGET_S` shared out in
proportion to them, after which an operation stops sending (the count
actually sent is reported and must reach :data:`MIN_REQUESTS`, with every
operation reached).  ``pytest -s`` prints the count; docs/operator-guide.md
records a run.
"""

from __future__ import annotations

import datetime as dt
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import GenerationMode
from schemathesis.specs.openapi.checks import positive_data_acceptance

from dome_host.catalog import Catalog
from dome_host.daemon.server import BackgroundServer

sys.path.insert(0, str(Path(__file__).resolve().parent))

pytestmark = pytest.mark.slow
RIG = "test_session_cli_rigs:sim_rig"
SMALL_RIG = {"n_leds": 3, "n_cameras": 1, "size_px": 8}
EXAMPLES = {"POST /api/capture": 60}    # the operation with the most to validate gets the most cases
DEFAULT_EXAMPLES = 15
BUDGET_S = 45.0                         # the fuzz stops generating after this; < 60 s on 2 loaded cores
MIN_REQUESTS = 150                      # fewer than this in the budget would not be a fuzz worth the name
ABORT_WAIT_S = 30.0
# JSON Schema cannot say "settle + exposure fits the period", "LEDs x exposures <= max_steps" or
# "subject required unless resume": a body can fit the document and still be a plan the firmware
# refuses, which the daemon answers with 422 and a sentence.  Every other check stays on.
EXCLUDED = {"POST /api/capture": [positive_data_acceptance]}


def test_the_openapi_document_survives_a_fuzz_with_no_5xx_and_no_schema_violation(tmp_path):
    Catalog(tmp_path).add_calibration("cal", dt.datetime.now(dt.timezone.utc).isoformat(), 24.0,
                                      "calibration/x")
    statuses: Counter = Counter()
    per_operation: Counter = Counter()
    failures: list[str] = []
    started = 0
    t0 = time.monotonic()
    with BackgroundServer(tmp_path, RIG, SMALL_RIG) as daemon:
        schema = schemathesis.openapi.from_url(daemon.url + "/openapi.json")
        operations = [result.ok() for result in schema.get_all_operations()]
        assert len(operations) >= 8, [op.label for op in operations]
        total = 2 * sum(EXAMPLES.get(op.label, DEFAULT_EXAMPLES) for op in operations)
        for operation in operations:
            for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE):
                examples = EXAMPLES.get(operation.label, DEFAULT_EXAMPLES)
                # each operation and mode gets its share of the budget, so a slow one cannot starve the rest
                stop_at = time.monotonic() + BUDGET_S * examples / total

                @settings(max_examples=examples, deadline=None, database=None, derandomize=True,
                          suppress_health_check=list(HealthCheck),
                          phases=[Phase.explicit, Phase.generate])
                @given(case=operation.as_strategy(generation_mode=mode))
                def fuzz(case):
                    nonlocal started
                    if time.monotonic() > stop_at:
                        return
                    response = case.call(base_url=daemon.url, timeout=ABORT_WAIT_S)
                    statuses[response.status_code] += 1
                    per_operation[operation.label] += 1
                    if daemon.service.busy:          # a valid capture started: stop it at once
                        started += 1
                        daemon.service.abort()
                        assert daemon.service.wait(ABORT_WAIT_S), "an aborted capture did not stop"
                    try:
                        case.validate_response(response, excluded_checks=EXCLUDED.get(operation.label))
                    except Exception as exc:         # collected, so one report lists them all
                        failures.append(f"{operation.label} [{mode.value}]: {exc}"[:2000])

                try:
                    fuzz()
                except Unsatisfiable:
                    # nothing of this operation can be broken (no parameters, no body): nothing to send
                    assert mode is GenerationMode.NEGATIVE, operation.label
    requests = sum(statuses.values())
    wall_s = time.monotonic() - t0
    report = (f"OpenAPI fuzz: {requests} requests in {wall_s:.1f} s, {started} captures started and "
              f"aborted, status codes {dict(sorted(statuses.items()))}, per operation "
              f"{dict(per_operation)}, {sum(n for s, n in statuses.items() if s >= 500)} 5xx, "
              f"{len(failures)} check failures")
    print(report)
    assert not failures, report + "\n" + "\n".join(failures[:10])
    assert not any(s >= 500 for s in statuses), report
    assert requests >= MIN_REQUESTS, report
    assert all(per_operation[op.label] for op in operations), report
