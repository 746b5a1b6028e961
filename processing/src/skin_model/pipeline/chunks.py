"""Chunked lumitexel storage: a face's BRDF samples in Zarr, in chunks of vertices.

A paper-scale face has 800k lumitexels of ~900 samples from 16 cameras x 150
LEDs, 3 colour channels: several GB even in float32, more than a stage
should hold at once.  The samples are stored factored by what they depend on
(Weyrich 2006, Sec. 5, Eq. 8):

``fr`` (V, C, L, 3) float32
    BRDF sample per vertex, camera, LED and colour; NaN = no sample (not
    seen, shadowed, no usable HDR exposure).  Chunks are
    ``(chunk_vertices, 1, L, 3)``: one camera's block of a vertex chunk,
    so lumitexel assembly writes one camera at a time and a stage reads one
    vertex chunk.
``wi`` (V, L, 3) float32
    Unit direction to each LED (independent of the camera).
``wo`` (V, C, 3) float32
    Unit direction to each camera (independent of the LED).
``normals``, ``vertices`` (V, 3) float64
    The mesh normals used for the irradiance of Eq. 8, and positions.
``samples`` (V,) int32
    Samples per lumitexel, kept up to date by the writers.

Group attributes: ``cameras``, ``leds``, ``chunk_vertices``,
``hdr_unusable`` (per ``"camera/led"``).  Slot ``k`` of a lumitexel is
camera ``k // L``, LED ``k % L`` (camera-major, as
:func:`skin_model.pipeline.lumitexels.build_lumitexels`).  Zarr's default
Zstandard codec compresses the NaN runs of unseen cameras to almost
nothing.

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Sec. 5.
.. [Lensch 2001] H. Lensch et al., "Image-based reconstruction of spatially
   varying materials", EGWR 2001 (lumitexels).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import zarr

from skin_model.errors import ProcessingError
from skin_model.pipeline.lumitexels import Lumitexels


class LumitexelStore:
    """A Zarr group of lumitexels, read and written in vertex chunks.

    Open an existing store with ``LumitexelStore(path)``; make a new one
    with :meth:`create`.
    """

    def __init__(self, path, mode: str = "r"):
        self.path = Path(path)
        try:
            self.group = zarr.open_group(str(self.path), mode=mode)
            self.fr = self.group["fr"]
        except (FileNotFoundError, KeyError) as exc:
            raise ProcessingError(f"{self.path} is not a lumitexel store (no 'fr' array)") from exc
        self.cameras = list(self.group.attrs["cameras"])
        self.leds = [int(x) for x in self.group.attrs["leds"]]
        self.chunk_vertices = int(self.group.attrs["chunk_vertices"])

    @classmethod
    def create(cls, path, vertices: np.ndarray, normals: np.ndarray, cameras: list, leds: list,
               chunk_vertices: int = 4096, channels: int = 3) -> "LumitexelStore":
        """Make an empty store (all samples NaN) for ``V`` vertices, ``C`` cameras, ``L`` LEDs."""
        if Path(path).exists():
            raise ProcessingError(f"lumitexel store {path} exists already; it is never overwritten")
        V, C, L = len(vertices), len(cameras), len(leds)
        cv = int(max(1, min(chunk_vertices, V)))
        g = zarr.open_group(str(path), mode="w-")
        g.create_array("fr", shape=(V, C, L, channels), chunks=(cv, 1, L, channels), dtype="f4",
                       fill_value=np.nan)
        g.create_array("wi", shape=(V, L, 3), chunks=(cv, L, 3), dtype="f4", fill_value=np.nan)
        g.create_array("wo", shape=(V, C, 3), chunks=(cv, C, 3), dtype="f4", fill_value=np.nan)
        g.create_array("samples", shape=(V,), chunks=(cv,), dtype="i4", fill_value=0)
        for name, arr in (("vertices", vertices), ("normals", normals)):
            a = g.create_array(name, shape=(V, 3), chunks=(cv, 3), dtype="f8", fill_value=np.nan)
            a[:] = np.asarray(arr, dtype=np.float64)
        g.attrs.update({"cameras": list(cameras), "leds": [int(x) for x in leds],
                        "chunk_vertices": cv, "hdr_unusable": {}, "layout": "fr[v, camera, led, rgb]"})
        return cls(path, mode="r+")

    @property
    def n_vertices(self) -> int:
        return int(self.fr.shape[0])

    @property
    def slots(self) -> list:
        """(camera, led) of every lumitexel slot, camera-major."""
        return [(c, l) for c in self.cameras for l in self.leds]

    @property
    def cam_start(self) -> np.ndarray:
        """Slot offsets (C + 1,) of each camera's samples."""
        return np.arange(len(self.cameras) + 1, dtype=np.int64) * len(self.leds)

    def ranges(self) -> list[tuple[int, int]]:
        """``(start, stop)`` of every vertex chunk."""
        V, cv = self.n_vertices, self.chunk_vertices
        return [(s, min(s + cv, V)) for s in range(0, V, cv)]

    def write_camera(self, camera_index: int, fr: np.ndarray, wo: np.ndarray) -> None:
        """Write one camera's samples (V, L, 3) and view directions (V, 3) for all vertices."""
        for s, e in self.ranges():
            self.fr[s:e, camera_index] = np.asarray(fr[s:e], dtype=np.float32)
            self.group["wo"][s:e, camera_index] = np.asarray(wo[s:e], dtype=np.float32)
        seen = np.sum(np.all(np.isfinite(fr), axis=-1), axis=1).astype(np.int32)
        self.group["samples"][:] = self.group["samples"][:] + seen

    def write_lights(self, wi: np.ndarray) -> None:
        """Write the light directions (V, L, 3)."""
        self.group["wi"][:] = np.asarray(wi, dtype=np.float32)

    def write_block(self, start: int, fr: np.ndarray, wi: np.ndarray, wo: np.ndarray) -> None:
        """Write a block of vertices: fr (n, C, L, 3), wi (n, L, 3), wo (n, C, 3)."""
        stop = start + len(fr)
        self.fr[start:stop] = np.asarray(fr, dtype=np.float32)
        self.group["wi"][start:stop] = np.asarray(wi, dtype=np.float32)
        self.group["wo"][start:stop] = np.asarray(wo, dtype=np.float32)
        self.group["samples"][start:stop] = np.sum(np.all(np.isfinite(fr), axis=-1), axis=(1, 2))

    def samples(self) -> np.ndarray:
        """Samples (V,) per lumitexel (all colour channels finite)."""
        return np.asarray(self.group["samples"][:])

    def set_hdr_unusable(self, fractions: dict) -> None:
        self.group.attrs["hdr_unusable"] = {f"{c}/{l}": float(v) for (c, l), v in fractions.items()}

    def hdr_unusable(self) -> dict:
        return dict(self.group.attrs.get("hdr_unusable", {}))

    def read(self, start: int, stop: int) -> Lumitexels:
        """Lumitexels of vertices ``start:stop`` in the dense layout of the fit functions.

        Returns
        -------
        Lumitexels
            ``normals`` (n, 3), ``wi``/``wo`` (n, K, 3) float64 with NaN
            where ``fr`` (n, K, 3) has no sample, ``K = C L``.
        """
        fr = np.asarray(self.fr[start:stop], dtype=np.float64)               # (n, C, L, 3)
        n, C, L, ch = fr.shape
        wi = np.asarray(self.group["wi"][start:stop], dtype=np.float64)       # (n, L, 3)
        wo = np.asarray(self.group["wo"][start:stop], dtype=np.float64)       # (n, C, 3)
        missing = ~np.all(np.isfinite(fr), axis=-1)                          # (n, C, L)
        wi_k = np.where(missing[..., None], np.nan, wi[:, None, :, :])
        wo_k = np.where(missing[..., None], np.nan, wo[:, :, None, :])
        normals = np.asarray(self.group["normals"][start:stop])
        return Lumitexels(normals, wi_k.reshape(n, C * L, 3), wo_k.reshape(n, C * L, 3),
                          fr.reshape(n, C * L, ch), self.slots, {})
