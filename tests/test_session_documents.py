"""A real capture's documents against their declaration, and one answer for a torn last ledger line.

A small session is captured with the capture job on the native firmware and
simulated cameras (the code path of ``dome capture run``), then:

* every document it wrote (the manifest, every ledger line) validates
  against the checked-in JSON Schema ``formats/schema/session.schema.json``;
* the manifest is the one written at creation; the final state is the stop
  document's;
* with the ledger cut mid-line (a crash while appending), the validator,
  resume and processing's reader name the same stored frames and the same
  missing ones.
"""

from __future__ import annotations

import datetime as dt
import json
from pathlib import Path

import pytest

from dome_formats.declare import check
from dome_formats.generate import SCHEMA_PATH
from dome_formats.ledger import session_state
from dome_host.catalog import Catalog
from dome_host.session.job import CaptureJob, CaptureRequest
from dome_host.session.resume import missing_frames, prepare_session, stored_frames
from dome_host.session.subject_at_capture import SubjectAtCapture
from dome_host.session.validate import validate_session
from dome_sim.dome import SimulatedDome
from dome_sim.render.scenes import SphereSubject
from dome_sim.rig import demo_rig
from skin_model.io.session import Session

pytestmark = pytest.mark.slow
PERIOD_US = 50_000          # 20 fps, inside the firmware's flash-rate caps with slack on a loaded host


class Handle:
    def __init__(self, dome, rig):
        self.link, self.identity, self.cameras = dome.link, dome.identity, dome.cameras
        self.trigger_lines = dome.trigger_lines
        self.led_channels = tuple(led.channel for led in rig.leds)


@pytest.fixture(scope="module")
def captured(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("documents")
    rig = demo_rig(5, 2, 12)
    store = tmp / "store"
    Catalog(store).add_calibration("cal", dt.datetime.now(dt.timezone.utc).isoformat(), 24.0, "calibration/x")
    with SimulatedDome(rig, SphereSubject(), tmp / "rig", noise=False) as dome:
        job = CaptureJob(store, CaptureRequest(subject="S0005", exposures_us=(3_000, 9_000),
                                               frame_period_us=PERIOD_US,
                                               subject_at_capture=SubjectAtCapture(
                                                   condition="sweaty", age_years=41, skin_type=4)))
        summary = job.run(Handle(dome, rig))
    assert summary["status"] == "complete", summary
    return Path(summary["session"])


def test_a_captured_sessions_documents_validate_against_the_checked_in_schema(captured):
    schema = json.loads(SCHEMA_PATH.read_text())
    manifest = json.loads((captured / "session.json").read_text())
    assert check(manifest, {"$ref": schema["x-files"]["session.json"]}, schema) == []
    assert manifest["subject_at_capture"] == {"condition": "sweaty", "age_years": 41, "gender": None,
                                              "skin_type": 4}
    bad = {**manifest, "subject_at_capture": {**manifest["subject_at_capture"], "condition": "wet"}}
    assert check(bad, {"$ref": schema["x-files"]["session.json"]}, schema)    # not in the vocabulary
    lines = [json.loads(x) for x in (captured / "events.jsonl").read_text().splitlines()]
    line_schema = {"$ref": schema["x-files"]["events.jsonl"]}
    for number, line in enumerate(lines, start=1):
        assert check(line, line_schema, schema) == [], (number, line)
    kinds = [line["status"] for line in lines]
    assert kinds[0] == "started" and kinds[-1] == "stopped" and kinds.count("ok") == 2 * 5 * 2
    # the manifest stays as created; the stop document holds the final state
    assert manifest["status"] == "capturing"
    state = session_state(captured)
    assert state.status == "complete" and state.capture["frames"] == 20 and state.capture["missing"] == 0
    assert lines[-1]["run"] == lines[0]["run"]


def test_a_torn_last_line_gives_the_same_answer_in_the_validator_resume_and_processing(captured, tmp_path):
    import shutil
    session = tmp_path / "torn"
    shutil.copytree(captured, session)
    data = (session / "events.jsonl").read_bytes()
    lines = data.splitlines(keepends=True)
    last_ok = max(i for i, x in enumerate(lines) if json.loads(x)["status"] == "ok")
    lost = json.loads(lines[last_ok])
    # a crash half-way through appending the last frame's line: everything after it never came
    cut = b"".join(lines[:last_ok]) + lines[last_ok][: len(lines[last_ok]) // 2]
    (session / "events.jsonl").write_bytes(cut)
    pair = (lost["camera"], lost["step"])

    report = validate_session(session)
    from_validator = {tuple(p) for p in report["missing_frames"]}
    from_resume = missing_frames(session)
    processing = Session.open(session)
    from_processing = set(processing.missing())
    assert from_validator == from_resume == from_processing == {pair}
    assert stored_frames(session) == processing.stored()
    assert len(processing.stored()) == report["stored"] == 19
    torn = len(lines[last_ok]) // 2
    assert report["torn_ledger_bytes"] == processing.torn_ledger_bytes == torn
    assert report["bad_ledger_lines"] == 0 and not report["ok"]      # one frame is missing, none damaged
    assert processing.manifest["status"] == "capturing"             # a run started and never stopped

    # resume cuts the torn tail away and still sets out to shoot just that frame
    _, missing, removed = prepare_session(session)
    assert removed == torn and missing == {pair}
    assert (session / "events.jsonl").read_bytes() == b"".join(lines[:last_ok])
