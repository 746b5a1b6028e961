import json

import numpy as np
import pytest

from dome_host.errors import StoreError
from dome_host.store.session_store import new_session, read_ledger, write_json_new


def test_frames_and_ledger_land_in_a_new_session_folder(tmp_path):
    w = new_session(tmp_path, "S0042", {"plan": {}}, {"cam00": (4, 5, 3)}, n_steps=2)
    frame = np.arange(60, dtype=np.uint16).reshape(4, 5, 3)
    w.write_frame("cam00", 1, frame, {"led": 7, "status": "ok"})
    w.close(status="complete")
    import zarr
    stored = zarr.open_group(str(w.path / "raw.zarr"), mode="r")["cam00"]
    assert np.array_equal(stored[1], frame)
    assert not stored[0].any()
    assert read_ledger(w.path) == [{"camera": "cam00", "step": 1, "led": 7, "status": "ok"}]
    manifest = json.loads((w.path / "session.json").read_text())
    assert manifest["status"] == "complete" and manifest["subject"] == "S0042"
    assert w.path.parent.name == "sub-S0042"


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
