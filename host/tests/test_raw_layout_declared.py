"""raw.zarr as the host writes it is the layout declared in dome_formats.session (the docs table)."""

import json

import numpy as np
import pytest

from dome_formats.session import RAW_CODECS, RAW_DIR, RAW_DTYPE, RAW_ZARR_FORMAT, raw_chunk_key
from dome_host.store.session_store import new_session


@pytest.mark.parametrize("shape", [(4, 5, 3), (4, 5)])
def test_the_writer_stores_the_declared_layout(tmp_path, shape):
    w = new_session(tmp_path, "S0042", {"plan": {}}, {"cam00": shape}, n_steps=3)
    frame = (np.arange(int(np.prod(shape)), dtype=np.uint16) * 61).reshape(shape)
    w.write_frame("cam00", 2, frame, {"led": 7, "status": "ok"})
    w.close(status="complete")
    meta = json.loads((w.path / RAW_DIR / "cam00" / "zarr.json").read_text())
    assert meta["zarr_format"] == RAW_ZARR_FORMAT and meta["data_type"] == "uint16"
    assert meta["shape"] == [3, *shape] and meta["chunk_grid"]["configuration"]["chunk_shape"] == [1, *shape]
    assert [dict(c) for c in meta["codecs"]] == [dict(c) for c in RAW_CODECS]
    chunk = w.path / RAW_DIR / "cam00" / raw_chunk_key(2, len(shape))
    assert chunk.read_bytes() == frame.astype(RAW_DTYPE).tobytes()     # the file is the frame's bytes
