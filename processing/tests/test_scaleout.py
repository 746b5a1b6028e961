"""Chunked lumitexel store and Dask scale-out: a real scheduler and two workers on loopback
give the same arrays as the in-process run."""

import numpy as np
import pytest

from skin_model.brdf import fresnel_transmittance, torrance_sparrow
from skin_model.errors import ProcessingError
from skin_model.pipeline.chunks import LumitexelStore
from skin_model.pipeline.results import ChunkMerge, ChunkResult, ChunkTimings, LobeFits, LobePass, SamplePool
from skin_model.pipeline.scaleout import map_chunks


def unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def synthetic_store(path, V=700, n_leds=20, chunk=128, seed=0):
    """A sphere patch under a small dome: diffuse (albedo 0.5) + Torrance-Sparrow (0.5, 0.3)."""
    rng = np.random.default_rng(seed)
    n = unit(rng.normal(size=(V, 3)) * [1, 1, 0.3] + [0, 0, 1])
    p = 80.0 * n
    leds = unit(rng.normal(size=(n_leds, 3)) * [1, 1, 0.5] + [0, 0, 1]) * 1000
    cams = np.array([[0, 0, 900.0], [450, 0, 780], [-400, 150, 800]])
    wi = unit(leds[None] - p[:, None])                                         # (V, L, 3)
    wo = unit(cams[None] - p[:, None])                                         # (V, C, 3)
    wi_k, wo_k = wi[:, None], wo[:, :, None]
    ci, co = np.sum(n[:, None, None] * wi_k, -1), np.sum(n[:, None, None] * wo_k, -1)
    f = (0.5 / np.pi * fresnel_transmittance(np.clip(ci, 0, 1)) * fresnel_transmittance(np.clip(co, 0, 1))
         + torrance_sparrow(n[:, None, None], wi_k, wo_k, 0.5, 0.3))
    f = f * (1 + 0.01 * rng.normal(size=f.shape))
    f = np.where((ci > 0.05) & (co > 0.1), f, np.nan)
    store = LumitexelStore.create(path, p, n, ["camA", "camB", "camC"], list(range(n_leds)), cams, leds,
                                  chunk_vertices=chunk)
    for s in range(0, V, chunk):                                               # blocks in vertex order
        store.write_block(s, np.repeat(f[s:s + chunk, ..., None], 3, -1))
    return store, f


@pytest.fixture(params=[None, 1000], ids=["zarr-chunk-1M", "zarr-chunk-1000"])
def sample_chunk(request, monkeypatch):
    """The store's samples per Zarr chunk: the default (one chunk here), or small, so that writes fill and
    flush many chunks and staged reads cross chunk boundaries."""
    if request.param is not None:
        monkeypatch.setattr("skin_model.pipeline.chunks.SAMPLE_CHUNK", request.param)
    return request.param


def test_store_round_trip_layout(tmp_path, sample_chunk):
    store, f = synthetic_store(tmp_path / "lt.zarr")
    if sample_chunk:
        assert store.fr.nchunks > 10
    assert store.n_vertices == 700 and len(store.ranges()) == 6
    lt = store.read(128, 256)
    dense = f[128:256].reshape(128, 60)
    have = np.isfinite(dense)
    assert np.array_equal(lt.counts, have.sum(1)) and len(lt.fr) == have.sum()
    rows, slot = np.nonzero(have)                         # only the samples that exist, in slot order
    np.testing.assert_array_equal(lt.fr[:, 0], dense[rows, slot].astype(np.float32))
    np.testing.assert_array_equal(lt.camera, slot // 20)
    assert store.slots[20] == ("camB", 0)
    # directions recomputed from the stored geometry equal the synthesis's (float64 both)
    p = np.asarray(store.group["vertices"][128:256])
    leds = np.asarray(store.group["led_positions"][:])
    np.testing.assert_allclose(lt.wi, unit(leds[slot % 20] - p[rows]), rtol=0, atol=1e-15 * 4)  # a few ulps
    assert np.array_equal(store.samples(), np.sum(np.isfinite(f), axis=(1, 2)))
    with pytest.raises(ProcessingError, match="never overwritten"):
        LumitexelStore.create(tmp_path / "lt.zarr", np.zeros((1, 3)), np.zeros((1, 3)), ["a"], [0],
                              np.zeros((1, 3)), np.ones((1, 3)))
    with pytest.raises(ProcessingError, match="not a lumitexel store"):
        LumitexelStore(tmp_path / "nothing.zarr")
    with pytest.raises(ProcessingError, match="in order"):
        store.write_block(0, np.repeat(f[:10, ..., None], 3, -1))


def test_camera_at_a_time_staging_gives_the_block_layout(tmp_path, sample_chunk):
    """Assembly writes one camera for all vertices; the interleaved store equals the vertex-block one."""
    blocks, f = synthetic_store(tmp_path / "a.zarr", V=300, chunk=64)
    cams = np.asarray(blocks.group["camera_centers"][:])
    leds = np.asarray(blocks.group["led_positions"][:])
    staged = LumitexelStore.create(tmp_path / "b.zarr", np.asarray(blocks.group["vertices"][:]),
                                   np.asarray(blocks.group["normals"][:]), blocks.cameras, blocks.leds,
                                   cams, leds, chunk_vertices=64)
    for c in (0, 1, 2):
        staged.write_camera(c, np.repeat(f[:, c, :, None], 3, -1))
    staged.finish_cameras()
    a, b = blocks.read(0, 300), staged.read(0, 300)
    np.testing.assert_array_equal(a.offsets, b.offsets)
    np.testing.assert_array_equal(a.fr, b.fr)
    np.testing.assert_array_equal(a.camera, b.camera)
    np.testing.assert_array_equal(a.led, b.led)
    assert "staging" not in staged.group


def test_chunk_stage_recovers_the_synthetic_truth(tmp_path):
    store, _ = synthetic_store(tmp_path / "lt.zarr")
    r = map_chunks(store, {"k_discard": 1})
    ts = r.lobes.ts
    ok = ts.status == 0
    assert ok.sum() > 300
    # 1 % multiplicative noise on ~40 samples: albedo's stable minimum is biased low by ~1-2 %
    assert abs(np.nanmedian(r.lobes.albedo) / 0.5 - 1) < 0.04
    assert abs(np.median(ts.rho_s[ok]) / 0.5 - 1) < 0.05 and abs(np.median(ts.shape[ok]) / 0.3 - 1) < 0.05
    truth = unit(np.asarray(store.group["normals"][:]))
    ang = np.degrees(np.arccos(np.clip(np.einsum("vcj,vj->vc", r.photometric.normals, truth), -1, 1)))
    assert np.nanmedian(ang) < 1.5


@pytest.mark.slow
def test_distributed_cluster_gives_the_in_process_result(tmp_path):
    from distributed import LocalCluster

    store, _ = synthetic_store(tmp_path / "lt.zarr")
    local = map_chunks(store, {"k_discard": 1})
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        remote = map_chunks(store, {"k_discard": 1}, scheduler=cluster.scheduler_address)
        workers = len(cluster.scheduler_info["workers"])
    assert workers == 2 and remote.scheduler.startswith("tcp://127.0.0.1")
    remote_arrays = remote.arrays()
    assert set(remote_arrays) == set(local.arrays()) and "lobes.pool.fs" in remote_arrays
    for key, value in local.arrays().items():
        np.testing.assert_array_equal(remote_arrays[key], value, err_msg=key)


def test_unreachable_scheduler_says_what_to_do(tmp_path):
    store, _ = synthetic_store(tmp_path / "lt.zarr", V=50)
    with pytest.raises(ProcessingError, match="cannot reach the Dask scheduler"):
        map_chunks(store, scheduler="tcp://127.0.0.1:9", connect_timeout_s=1.0)


def _lobe_pass(rng, n: int, P: int, C: int = 2) -> LobePass:
    def fits():
        return LobeFits(rng.random(n), rng.random(n), rng.random(n), rng.integers(-1, 4, n).astype(np.int8),
                        rng.integers(0, 50, n).astype(np.int32))

    return LobePass(rng.random((n, 3)), fits(), fits(), rng.random((n, C, 3)), rng.random((n, C)) > 0.5,
                    SamplePool(rng.integers(0, 16, P), rng.random((P, 3)), rng.random((P, 3)), rng.random((P, 3)),
                               rng.random(P)))


def test_chunk_merge_fills_face_arrays_in_any_order_and_refuses_a_wrong_chunk():
    """ChunkMerge gives what concatenating the chunks in vertex order gives, whatever order they arrive in:
    every per-vertex field (nested ones too), the pools concatenated in vertex order, the timings summed."""
    rng = np.random.default_rng(0)
    ranges = [(0, 5), (5, 9), (9, 16)]
    chunks = [ChunkResult(rng.integers(0, 9, e - s).astype(np.int32), rng.random(e - s) > 0.5,
                          lobes=_lobe_pass(rng, e - s, int(rng.integers(0, 7))), timings=ChunkTimings(read_s=1.0))
              for s, e in ranges]
    merge = ChunkMerge(16)
    for k in (2, 0, 1):
        merge.add(*ranges[k], chunks[k])
    got = merge.result().arrays()
    assert len(got) == 2 + 1 + 2 * 5 + 2 + 5                 # samples, usable; albedo; ts, bp; micro; pool
    for key, value in got.items():
        parts = [c.arrays()[key] for c in chunks]
        np.testing.assert_array_equal(value, np.concatenate(parts), err_msg=key)
        assert value.dtype == parts[0].dtype, key
    assert merge.result().timings == ChunkTimings(read_s=3.0) and merge.result().photometric is None
    bad = ChunkResult(np.zeros(5, np.int32), np.zeros(5, bool), lobes=_lobe_pass(rng, 5, 2))
    bad.lobes.albedo = np.zeros((4, 3))
    with pytest.raises(ValueError, match="gave lobes.albedo for 4 vertices"):
        merge.add(0, 5, bad)
    with pytest.raises(ValueError, match="lobes missing"):         # a chunk run with other settings
        merge.add(0, 5, ChunkResult(np.zeros(5, np.int32), np.zeros(5, bool)))
