import json

import numpy as np
import pytest

from dome_formats.ledger import read_ledger as read_ledger_of, session_state
from dome_host.errors import StoreError
from dome_host.store.session_store import new_session, read_ledger, record_scan, write_json_new


def test_frames_and_ledger_land_in_a_new_session_folder(tmp_path):
    w = new_session(tmp_path, "S0042", {"plan": {}}, {"cam00": (4, 5, 3)}, n_steps=2)
    manifest_bytes = (w.path / "session.json").read_bytes()
    frame = np.arange(60, dtype=np.uint16).reshape(4, 5, 3)
    w.write_frame("cam00", 1, frame, {"led": 7, "status": "ok"})
    w.close(status="complete")
    import zarr
    stored = zarr.open_group(str(w.path / "raw.zarr"), mode="r")["cam00"]
    assert np.array_equal(stored[1], frame)
    assert not stored[0].any()
    start, event, stop = read_ledger(w.path)
    assert event == {"camera": "cam00", "step": 1, "led": 7, "status": "ok"}
    assert start["status"] == "started" and stop["status"] == "stopped" and stop["run"] == start["run"]
    assert stop["exit_status"] == "complete" and stop["capture"]["frames"] == 1
    assert stop["capture"]["missing"] == 1                     # 2 steps x 1 camera, 1 stored
    # the manifest is written once; the final state is the stop document's
    assert (w.path / "session.json").read_bytes() == manifest_bytes
    manifest = json.loads(manifest_bytes)
    assert manifest["status"] == "capturing" and manifest["subject"] == "S0042"
    state = session_state(w.path)
    assert state.status == "complete" and state.view()["capture"] == stop["capture"]
    assert read_ledger_of(w.path).stored() == {("cam00", 1)}
    assert w.path.parent.name == "sub-S0042"


def test_a_scan_is_a_ledger_note_and_the_manifest_stays_as_written(tmp_path):
    w = new_session(tmp_path, "S0042", {"plan": {}}, {"cam00": (4, 5, 3)}, n_steps=1)
    w.close(status="incomplete")
    before = (w.path / "session.json").read_bytes()
    with open(w.path / "events.jsonl", "ab") as fh:
        fh.write(b'{"status": "ok", "cam')                 # a crash mid-line: the torn tail is cut first
    record_scan(w.path, "scan/mesh.obj")
    assert (w.path / "session.json").read_bytes() == before
    state = session_state(w.path)
    assert state.scan == "scan/mesh.obj" and state.view()["scan"] == "scan/mesh.obj"
    assert state.status == "incomplete" and state.ledger.bad_lines == [] and state.ledger.torn_bytes == 0


def test_old_sessions_without_a_stop_document_keep_their_manifest_status(tmp_path):
    folder = tmp_path / "sub-S1" / "ses-old"
    folder.mkdir(parents=True)
    (folder / "session.json").write_text(json.dumps({"uid": "u", "subject": "S1", "status": "complete",
                                                     "capture": {"frames": 4, "missing": 0}}))
    (folder / "events.jsonl").write_text(json.dumps({"camera": "c", "step": 0, "status": "ok"}) + "\n")
    state = session_state(folder)
    assert state.status == "complete" and state.capture == {"frames": 4, "missing": 0}
    assert state.ledger.stored() == {("c", 0)}


def test_a_frame_of_the_wrong_shape_is_refused(tmp_path):
    w = new_session(tmp_path, "S1", {}, {"cam00": (4, 5, 3)}, n_steps=1)
    with pytest.raises(StoreError, match="shape"):
        w.write_frame("cam00", 0, np.zeros((2, 5, 3), np.uint16), {})


def test_subject_ids_are_pseudonymous_codes(tmp_path):
    with pytest.raises(StoreError, match="pseudonymous"):
        new_session(tmp_path, "Jane Doe", {}, {}, 1)


def test_existing_documents_are_never_overwritten(tmp_path):
    path = tmp_path / "doc.json"
    write_json_new(path, {"a": 1})
    with pytest.raises(StoreError, match="never overwritten"):
        write_json_new(path, {"a": 2})
    assert json.loads(path.read_text()) == {"a": 1}
