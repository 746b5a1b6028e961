"""Chunked lumitexel storage: only the samples that exist, in Zarr, read in chunks of vertices.

A paper-scale face has 800k lumitexels of a median ~760 samples out of
16 cameras x 150 LEDs = 2,400 slots: ~70 % of the slots are empty.  The
store is *ragged* (CSR): every sample that exists is stored once, vertex
after vertex, and each vertex's samples in slot order (camera-major, then
LED), so a chunk's read, memory and every kernel scale with the real sample
count (Weyrich 2006, Sec. 5, Eq. 8):

``offsets`` (V + 1,) int64
    Vertex ``v``'s samples are ``offsets[v]:offsets[v + 1]``.
``fr`` (S, 3) float32
    BRDF sample per colour channel, all finite.  float32 holds 7 digits,
    far below the ~2 % noise of a measured sample.
``slot`` (S,) int16
    ``camera * L + led`` of each sample.
``camera_centers`` (C, 3), ``led_positions`` (L, 3) float64 mm
    The geometry the directions are recomputed from, exactly as the
    assembly computed Eq. 8: ``wi = unit(led - x)``, ``wo = unit(camera - x)``
    (float64, so no direction error at all: 14 bytes a sample on disk
    instead of the 36 that two float32 directions and the dense slots took).
``normals``, ``vertices`` (V, 3) float64
    The mesh normals used for the irradiance of Eq. 8, and positions.

Group attributes: ``cameras``, ``leds``, ``chunk_vertices`` (vertices per
read chunk), ``hdr_unusable`` (per ``"camera/led"``), ``layout``.

Writing.  :meth:`LumitexelStore.write_block` appends whole vertex blocks
in order (the synthetic bench); lumitexel assembly from frames produces one
camera at a time for all vertices, so :meth:`~LumitexelStore.write_camera`
stages each camera's samples and :meth:`~LumitexelStore.finish_cameras`
interleaves them into the vertex-major layout, chunk by chunk, reading each
staged Zarr chunk once.  Appends are queued and written in whole Zarr sample
chunks (the rest, and the offsets, when the last vertex arrives), so no
compressed chunk is ever read back and rewritten.

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Sec. 5.
.. [Lensch 2001] H. Lensch et al., "Image-based reconstruction of spatially
   varying materials", EGWR 2001 (lumitexels).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import math

import numpy as np
import zarr
from numba import njit, prange
from zarr.codecs import BloscCodec

from skin_model.errors import ProcessingError

LAYOUT = "ragged: fr[offsets[v]:offsets[v+1], rgb], slot = camera * L + led"
SAMPLE_CHUNK = 1 << 20          # samples per Zarr chunk (12 MB of fr)


def sample_codec():
    """The samples' compressor: Blosc LZ4 over byte-shuffled values.

    Measured on a paper-scale store's first 4 M samples (docs/performance.md):
    41.8 MB against Zarr's default Zstandard's 44.5 MB, read 2.3x faster (15 against 34 CPU-ns a
    sample) and written 2.3x faster; every kernel after the read is that much closer to memory speed.
    """
    return BloscCodec(cname="lz4", clevel=5, shuffle="shuffle")


@njit(parallel=True, cache=True, nogil=True)
def directions_kernel(offsets, slot, n_leds, vertices, led_mm, centers_mm, wi, wo, camera, led):
    """Unit light and view directions, camera and LED of every ragged sample, from the geometry (as Eq. 8).

    Parameters
    ----------
    offsets : ndarray of shape (V + 1,) int64
    slot : ndarray of shape (S,) int64, ``camera * n_leds + led``
    n_leds : int
    vertices : ndarray of shape (V, 3) mm
    led_mm, centers_mm : ndarray of shape (L, 3), (C, 3) mm
    wi, wo : ndarray of shape (S, 3), written: ``unit(led - x)``, ``unit(camera - x)``
    camera, led : ndarray of shape (S,) int64, written: ``slot // n_leds``, ``slot % n_leds``
    """
    for v in prange(offsets.shape[0] - 1):
        x0, x1, x2 = vertices[v, 0], vertices[v, 1], vertices[v, 2]
        for j in range(offsets[v], offsets[v + 1]):
            c, l = slot[j] // n_leds, slot[j] % n_leds
            camera[j], led[j] = c, l
            a0, a1, a2 = led_mm[l, 0] - x0, led_mm[l, 1] - x1, led_mm[l, 2] - x2
            inv = 1.0 / math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
            wi[j, 0], wi[j, 1], wi[j, 2] = a0 * inv, a1 * inv, a2 * inv
            b0, b1, b2 = centers_mm[c, 0] - x0, centers_mm[c, 1] - x1, centers_mm[c, 2] - x2
            inv = 1.0 / math.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
            wo[j, 0], wo[j, 1], wo[j, 2] = b0 * inv, b1 * inv, b2 * inv


@dataclass
class RaggedLumitexels:
    """The samples of ``n`` consecutive vertices, ``S`` in all, in the kernels' layout.

    Attributes
    ----------
    offsets : ndarray of shape (n + 1,) int64
        Vertex ``i``'s samples are ``offsets[i]:offsets[i + 1]`` (from 0).
    fr : ndarray of shape (S, 3) float64
        BRDF samples (Eq. 8), all finite.
    wi, wo : ndarray of shape (S, 3) float64
        Unit light and view directions of each sample.
    camera, led : ndarray of shape (S,) int64
        Camera and LED index of each sample (slot order within a vertex).
    normals, vertices : ndarray of shape (n, 3) float64
    """

    offsets: np.ndarray
    fr: np.ndarray
    wi: np.ndarray
    wo: np.ndarray
    camera: np.ndarray
    led: np.ndarray
    normals: np.ndarray
    vertices: np.ndarray

    @property
    def counts(self) -> np.ndarray:
        """Samples (n,) per vertex."""
        return np.diff(self.offsets)

    @property
    def vertex_of_sample(self) -> np.ndarray:
        """Index (S,) of each sample's vertex."""
        return np.repeat(np.arange(len(self.offsets) - 1), self.counts)

    def sample_normals(self, normals: np.ndarray | None = None) -> np.ndarray:
        """Per-sample copy (S, 3) of per-vertex normals (default: the mesh normals)."""
        return np.repeat(self.normals if normals is None else normals, self.counts, axis=0)


def ragged_from_dense(fr: np.ndarray):
    """``(offsets (n + 1,), slot (S,), fr (S, ch))`` of the finite samples of ``fr`` (n, K, ch)."""
    fr = np.asarray(fr)
    have = np.all(np.isfinite(fr), axis=-1)
    rows, slot = np.nonzero(have)
    offsets = np.zeros(len(fr) + 1, np.int64)
    np.cumsum(have.sum(axis=1), out=offsets[1:])
    return offsets, slot.astype(np.int64), fr[rows, slot]


class _ForwardReader:
    """Slices ``[a, b)`` of a Zarr array read in increasing order, each stored chunk decompressed once."""

    def __init__(self, array):
        self.array, self.lo, self.hi = array, 0, 0
        self.block = np.asarray(array[0:0])

    def take(self, a: int, b: int) -> np.ndarray:
        if a < self.lo:
            raise ProcessingError(f"staged samples must be read in order: {a} after {self.lo}")
        if b > self.hi:
            step = self.array.chunks[0]
            hi = min(max(b, (a // step + 1) * step), self.array.shape[0])
            hi = min(-(-hi // step) * step, self.array.shape[0])       # up to a chunk boundary
            keep = self.block[a - self.lo:] if a < self.hi else self.block[:0]
            start = max(a, self.hi)
            self.block = np.concatenate([keep, np.asarray(self.array[start:hi])])
            self.lo, self.hi = a, hi
        return self.block[a - self.lo:b - self.lo]


class LumitexelStore:
    """A Zarr group of ragged lumitexels, read in vertex chunks.

    Open an existing store with ``LumitexelStore(path)``; make a new one
    with :meth:`create`.
    """

    def __init__(self, path, mode: str = "r"):
        self.path = Path(path)
        try:
            self.group = zarr.open_group(str(self.path), mode=mode)
            self.fr = self.group["fr"]
            self.offsets = self.group["offsets"]
        except (FileNotFoundError, KeyError) as exc:
            raise ProcessingError(f"{self.path} is not a lumitexel store (no 'fr' and 'offsets' arrays)") from exc
        self.cameras = list(self.group.attrs["cameras"])
        self.leds = [int(x) for x in self.group.attrs["leds"]]
        self.chunk_vertices = int(self.group.attrs["chunk_vertices"])
        self._centers = np.asarray(self.group["camera_centers"][:])
        self._leds_mm = np.asarray(self.group["led_positions"][:])
        self._pending = None                            # samples queued by _append, not yet in Zarr

    @classmethod
    def create(cls, path, vertices: np.ndarray, normals: np.ndarray, cameras: list, leds: list,
               camera_centers_mm: np.ndarray, led_positions_mm: np.ndarray,
               chunk_vertices: int = 4096) -> "LumitexelStore":
        """Make an empty store for ``V`` vertices seen by ``C`` cameras (centres (C, 3) mm) under ``L`` LEDs."""
        if Path(path).exists():
            raise ProcessingError(f"lumitexel store {path} exists already; it is never overwritten")
        V, C, L = len(vertices), len(cameras), len(leds)
        if C * L > np.iinfo(np.int16).max:
            raise ProcessingError(f"{C} cameras x {L} LEDs is more slots than the store's int16 slot index holds")
        centers = np.asarray(camera_centers_mm, np.float64).reshape(C, 3)
        led_mm = np.asarray(led_positions_mm, np.float64).reshape(L, 3)
        cv = int(max(1, min(chunk_vertices, V)))
        g = zarr.open_group(str(path), mode="w-")
        g.create_array("fr", shape=(0, 3), chunks=(SAMPLE_CHUNK, 3), dtype="f4", compressors=sample_codec())
        g.create_array("slot", shape=(0,), chunks=(SAMPLE_CHUNK,), dtype="i2", compressors=sample_codec())
        off = g.create_array("offsets", shape=(V + 1,), chunks=(max(V + 1, 1),), dtype="i8", fill_value=0)
        off[:] = np.zeros(V + 1, np.int64)
        for name, arr in (("vertices", vertices), ("normals", normals), ("camera_centers", centers),
                          ("led_positions", led_mm)):
            a = g.create_array(name, shape=arr.shape, chunks=(max(len(arr), 1), 3), dtype="f8")
            a[:] = np.asarray(arr, dtype=np.float64)
        g.attrs.update({"cameras": list(cameras), "leds": [int(x) for x in leds], "chunk_vertices": cv,
                        "hdr_unusable": {}, "layout": LAYOUT, "written_vertices": 0})
        return cls(path, mode="r+")

    @property
    def n_vertices(self) -> int:
        return int(self.offsets.shape[0]) - 1

    @property
    def slots(self) -> list:
        """(camera, led) of every slot index, camera-major."""
        return [(c, l) for c in self.cameras for l in self.leds]

    def ranges(self) -> list[tuple[int, int]]:
        """``(start, stop)`` of every vertex chunk."""
        V, cv = self.n_vertices, self.chunk_vertices
        return [(s, min(s + cv, V)) for s in range(0, V, cv)]

    def samples(self) -> np.ndarray:
        """Samples (V,) per lumitexel."""
        return np.diff(np.asarray(self.offsets[:])).astype(np.int32)

    def set_hdr_unusable(self, fractions: dict) -> None:
        self.group.attrs["hdr_unusable"] = {f"{c}/{l}": float(v) for (c, l), v in fractions.items()}

    def hdr_unusable(self) -> dict:
        return dict(self.group.attrs.get("hdr_unusable", {}))

    def write_ragged(self, start: int, offsets: np.ndarray, slot: np.ndarray, fr: np.ndarray) -> None:
        """Append vertices ``start:start + n`` already ragged: ``offsets`` (n + 1,) from 0,
        ``slot`` (S,) ``camera * L + led`` in increasing order per vertex, ``fr`` (S, 3) all finite."""
        self._append(start, np.asarray(offsets, np.int64), np.asarray(slot), np.asarray(fr))

    def _append(self, start: int, offsets: np.ndarray, slot: np.ndarray, fr: np.ndarray) -> None:
        """Queue vertices ``start:start + n``; whole Zarr sample chunks are written as they fill, and the
        rest with the offsets once the last vertex has come (so no chunk is ever rewritten)."""
        if self._pending is None:                       # first append since opening
            self._written = int(self.group.attrs["written_vertices"])
            self._offsets_mem = np.asarray(self.offsets[:], np.int64)
            self._queued = int(self.fr.shape[0])
            self._pending = []
        if start != self._written:
            raise ProcessingError(f"vertex blocks must be written in order: expected vertex {self._written}, "
                                  f"got {start}")
        n = len(offsets) - 1
        self._offsets_mem[start + 1:start + n + 1] = self._queued + offsets[1:]
        self._queued += len(fr)
        self._pending.append((slot.astype(np.int16), np.asarray(fr, np.float32)))
        self._written = start + n
        self._flush(final=self._written == self.n_vertices)

    def _flush(self, final: bool) -> None:
        pending = sum(len(f) for _, f in self._pending)
        take = pending if final else pending // SAMPLE_CHUNK * SAMPLE_CHUNK
        if take == 0 and not final:
            return
        slot = np.concatenate([s for s, _ in self._pending]) if self._pending else np.zeros(0, np.int16)
        fr = np.concatenate([f for _, f in self._pending]) if self._pending else np.zeros((0, 3), np.float32)
        base = int(self.fr.shape[0])
        if take:
            self.fr.resize((base + take, 3))
            self.group["slot"].resize((base + take,))
            self.fr[base:] = fr[:take]
            self.group["slot"][base:] = slot[:take]
        self._pending = [(slot[take:], fr[take:])] if take < pending else []
        if final:
            self.offsets[:] = self._offsets_mem
            self.group.attrs["written_vertices"] = self._written

    def write_block(self, start: int, fr: np.ndarray) -> None:
        """Append vertices ``start:start + n`` from dense samples ``fr`` (n, C, L, 3), NaN = none.

        Blocks must come in vertex order; only the finite samples are kept.
        """
        fr = np.asarray(fr)
        n, C, L = fr.shape[:3]
        if (C, L) != (len(self.cameras), len(self.leds)):
            raise ProcessingError(f"block has {C} cameras x {L} LEDs, the store {len(self.cameras)} x {len(self.leds)}")
        offsets, slot, samples = ragged_from_dense(fr.reshape(n, C * L, fr.shape[-1]))
        self._append(start, offsets, slot, samples)

    def write_camera(self, camera_index: int, fr: np.ndarray) -> None:
        """Stage one camera's samples (V, L, 3) for all vertices (NaN = none); see :meth:`finish_cameras`."""
        offsets, led, samples = ragged_from_dense(fr)
        self.write_camera_ragged(camera_index, offsets, led, samples)

    def write_camera_ragged(self, camera_index: int, offsets: np.ndarray, led: np.ndarray,
                            fr: np.ndarray) -> None:
        """Stage one camera's samples already ragged: vertex ``v``'s are ``offsets[v]:offsets[v + 1]``
        (``offsets`` (V + 1,) over all vertices), LED indices ``led`` (S,) increasing per vertex, ``fr``
        (S, 3) all finite; see :meth:`finish_cameras`."""
        g = self.group.require_group("staging")
        for name, arr in (("offsets", np.asarray(offsets, np.int64)), ("led", np.asarray(led).astype(np.int16)),
                          ("fr", np.asarray(fr).astype(np.float32))):
            a = g.create_array(f"{name}_{camera_index}", shape=arr.shape, dtype=arr.dtype,
                               chunks=(SAMPLE_CHUNK,) + arr.shape[1:], overwrite=True, compressors=sample_codec())
            a[:] = arr

    def finish_cameras(self) -> None:
        """Interleave the staged cameras into the vertex-major layout, one vertex chunk at a time."""
        g = self.group["staging"]
        L = len(self.leds)
        staged = [c for c in range(len(self.cameras)) if f"offsets_{c}" in g]
        offs = {c: np.asarray(g[f"offsets_{c}"][:]) for c in staged}
        led = {c: _ForwardReader(g[f"led_{c}"]) for c in staged}
        frs = {c: _ForwardReader(g[f"fr_{c}"]) for c in staged}
        for s, e in self.ranges():
            parts_v, parts_slot, parts_fr = [], [], []
            for c in staged:
                a, b = int(offs[c][s]), int(offs[c][e])
                counts = np.diff(offs[c][s:e + 1])
                parts_v.append(np.repeat(np.arange(e - s), counts))
                parts_slot.append(c * L + led[c].take(a, b).astype(np.int64))
                parts_fr.append(frs[c].take(a, b))
            vid = np.concatenate(parts_v) if parts_v else np.zeros(0, np.int64)
            order = np.argsort(vid, kind="stable")       # camera-major within a vertex: staged in camera order
            offsets = np.zeros(e - s + 1, np.int64)
            np.cumsum(np.bincount(vid, minlength=e - s), out=offsets[1:])
            slot = np.concatenate(parts_slot)[order] if parts_slot else np.zeros(0, np.int64)
            fr = np.concatenate(parts_fr)[order] if parts_fr else np.zeros((0, 3), np.float32)
            self._append(s, offsets, slot, fr)
        del self.group["staging"]

    def read(self, start: int, stop: int) -> RaggedLumitexels:
        """The lumitexels of vertices ``start:stop``, directions recomputed from the geometry."""
        off = np.asarray(self.offsets[start:stop + 1], np.int64)
        a, b = int(off[0]), int(off[-1])
        fr = np.asarray(self.fr[a:b], np.float64)
        slot = np.asarray(self.group["slot"][a:b])
        L = len(self.leds)
        verts = np.asarray(self.group["vertices"][start:stop])
        normals = np.asarray(self.group["normals"][start:stop])
        offsets = off - a
        S = len(slot)
        wi, wo = np.empty((S, 3)), np.empty((S, 3))
        camera, led = np.empty(S, np.int64), np.empty(S, np.int64)
        directions_kernel(offsets, slot, L, np.ascontiguousarray(verts), self._leds_mm, self._centers, wi, wo,
                          camera, led)
        return RaggedLumitexels(offsets, fr, wi, wo, camera, led, normals, verts)
