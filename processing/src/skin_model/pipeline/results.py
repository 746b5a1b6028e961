"""The typed results of the chunk stages of ``dome process``, and their merge over a face.

A chunk of ``n`` vertices (:mod:`skin_model.pipeline.stages`, and the
specular pass of :mod:`skin_model.pipeline.specular_refit`) gives a
:class:`ChunkResult`: per-vertex arrays (the samples, the photometric
normals per camera, a :class:`LobePass` with the albedo, one
:class:`LobeFits` per lobe model and the per-view micro-normals), the
uniform fits' :class:`SamplePool` (a variable number of one-sample
pseudo-lumitexels) and the :class:`ChunkTimings`.  :class:`ChunkMerge`
gathers the chunks of a face into one ``ChunkResult`` of the face's size:
every per-vertex array at its chunk's rows, the pools concatenated in vertex
order, the timings summed.  What is per vertex, what is pooled and what is
a timing is said by each field's type, not by its name.

All of these are plain dataclasses of NumPy arrays: picklable, so a Dask
worker returns them as the process does (:mod:`skin_model.pipeline.scaleout`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, is_dataclass, replace
from typing import Iterator

import numpy as np

from skin_model.fit import FitStatus


@dataclass
class LobeFits:
    """One lobe model's per-lumitexel fit of Eq. 14 (Weyrich 2006), NaN and status -1 where not fitted.

    Attributes
    ----------
    rho_s, shape, rms : ndarray of shape (n,)
        Lobe scale, its shape parameter (Torrance-Sparrow ``m``, Blinn-Phong exponent), residual.
    status : ndarray of shape (n,) int8
        :class:`~skin_model.fit.FitStatus`, or -1 for a lumitexel with too few samples.
    n : ndarray of shape (n,) int32
        Samples in the fit.
    """

    rho_s: np.ndarray
    shape: np.ndarray
    rms: np.ndarray
    status: np.ndarray
    n: np.ndarray

    @classmethod
    def declined(cls, count: int) -> "LobeFits":
        """No lumitexel fitted (NaN, status -1)."""
        return cls(np.full(count, np.nan), np.full(count, np.nan), np.full(count, np.nan),
                   np.full(count, -1, np.int8), np.zeros(count, np.int32))

    @classmethod
    def of(cls, fit, usable: np.ndarray) -> "LobeFits":
        """A :class:`~skin_model.fit.result.BrdfFit`'s values at the ``usable`` lumitexels, declined elsewhere."""
        out = cls.declined(len(usable))
        out.rho_s[usable] = fit.rho_s[usable]
        out.shape[usable] = fit.shape_param[usable]
        out.rms[usable] = fit.rms[usable]
        out.status[usable] = fit.status[usable]
        out.n[usable] = fit.n_samples[usable]
        return out

    def trusted(self, rho_s_max: float) -> np.ndarray:
        """(n,) bool: FITTED and ``rho_s <= rho_s_max`` (physically plausible)."""
        return (self.status == FitStatus.FITTED) & (self.rho_s <= rho_s_max)

    def status_counts(self) -> dict:
        """How many lumitexels ended in each :class:`~skin_model.fit.FitStatus` (by its value, as text)."""
        return {str(int(s)): int(np.sum(self.status == s)) for s in FitStatus}


@dataclass
class SamplePool:
    """The pooled samples of the uniform fits: ``P`` one-sample pseudo-lumitexels (Weyrich 2006, Fig. 7d).

    Attributes
    ----------
    vertex : ndarray of shape (P,) int64
        The vertex (of the face) each sample belongs to.
    n, wi, wo : ndarray of shape (P, 3)
        Normal, light and view direction.
    fs : ndarray of shape (P,)
        The grey specular residual of Eq. 10.
    """

    vertex: np.ndarray
    n: np.ndarray
    wi: np.ndarray
    wo: np.ndarray
    fs: np.ndarray

    def __len__(self) -> int:
        return len(self.fs)

    @classmethod
    def concatenate(cls, parts: list["SamplePool"]) -> "SamplePool":
        """The parts' samples one after the other."""
        return cls(*(np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(cls)))


@dataclass
class Photometric:
    """Photometric stereo per camera (Weyrich 2006, Sec. 5.1) of ``n`` lumitexels and ``C`` cameras.

    Attributes
    ----------
    normals, view : ndarray of shape (n, C, 3)
    albedo, rms : ndarray of shape (n, C)
    """

    normals: np.ndarray
    view: np.ndarray
    albedo: np.ndarray
    rms: np.ndarray


@dataclass
class LobePass:
    """What one pass of albedo and lobe fits gives ``n`` lumitexels (:func:`skin_model.pipeline.stages.lobe_stage`).

    Attributes
    ----------
    albedo : ndarray of shape (n, 3)
        Eq. 9, refined.
    ts, bp : LobeFits
        Torrance-Sparrow (Eq. 12) and Blinn-Phong (Eq. 11; declined everywhere when not fitted).
    micro : ndarray of shape (n, C, 3)
        Per-view micro-normals (NaN where a camera saw nothing).
    micro_hit : ndarray of shape (n, C) bool
        Whether a view's micro-normal comes from a highlight.
    pool : SamplePool
        The samples this pass pooled for the uniform fits.
    """

    albedo: np.ndarray
    ts: LobeFits
    bp: LobeFits
    micro: np.ndarray
    micro_hit: np.ndarray
    pool: SamplePool


@dataclass
class ChunkTimings:
    """Seconds spent in a chunk's parts (summed over the chunks of a face; every thread's, not wall)."""

    read_s: float = 0.0
    albedo_s: float = 0.0
    brdf_s: float = 0.0
    normals_s: float = 0.0

    def __add__(self, other: "ChunkTimings") -> "ChunkTimings":
        return ChunkTimings(*(getattr(self, f.name) + getattr(other, f.name) for f in fields(self)))

    def as_dict(self) -> dict:
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


@dataclass
class ChunkResult:
    """One chunk's (or, merged, one face's) per-lumitexel results.

    Attributes
    ----------
    samples : ndarray of shape (n,) int32
        Usable samples per lumitexel.
    usable : ndarray of shape (n,) bool
        At least ``min_samples`` of them.
    photometric : Photometric or None
        The first pass's photometric stereo (None from the specular pass, which does not repeat it).
    lobes : LobePass or None
        Albedo, lobes, micro-normals and pool (None from a first pass with ``first_pass_lobes`` off).
    timings : ChunkTimings
    scheduler : str or None
        Where the chunks ran ("in-process" or the Dask scheduler's address), set by the map over a face.
    wall_s : float or None
        Wall seconds of that map.
    """

    samples: np.ndarray
    usable: np.ndarray
    photometric: Photometric | None = None
    lobes: LobePass | None = None
    timings: ChunkTimings = field(default_factory=ChunkTimings)
    scheduler: str | None = None
    wall_s: float | None = None

    def arrays(self) -> dict:
        """Every per-vertex and pooled array by its dotted field path (``"lobes.ts.rho_s"``), for comparisons."""
        return dict(_arrays(self, ""))


def _arrays(obj, prefix: str) -> Iterator[tuple[str, np.ndarray]]:
    for f in fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, np.ndarray):
            yield prefix + f.name, value
        elif is_dataclass(value) and not isinstance(value, ChunkTimings):
            yield from _arrays(value, f"{prefix}{f.name}.")


def _allocate(part, n: int):
    """A copy of ``part``'s structure with face-sized, uninitialised per-vertex arrays (pools left out)."""
    values = {}
    for f in fields(part):
        value = getattr(part, f.name)
        if isinstance(value, np.ndarray):
            values[f.name] = np.empty((n,) + value.shape[1:], value.dtype)
        elif isinstance(value, SamplePool):
            values[f.name] = None                                   # concatenated at the end
        elif is_dataclass(value) and not isinstance(value, ChunkTimings):
            values[f.name] = _allocate(value, n)
    return replace(part, **values)


def _place(face, part, start: int, stop: int, where: str) -> None:
    """Write ``part``'s per-vertex arrays into ``face``'s at rows ``start:stop``."""
    for f in fields(part):
        value, into = getattr(part, f.name), getattr(face, f.name)
        if isinstance(value, (SamplePool, ChunkTimings, str, float)):
            continue                                                # pooled, summed, or the map's own
        if (value is None) != (into is None):
            raise ValueError(f"chunk {start}:{stop} has {where}{f.name} {'missing' if value is None else 'extra'}; "
                             "every chunk of a face must be computed with the same settings")
        if isinstance(value, np.ndarray):
            if len(value) != stop - start:
                raise ValueError(f"chunk {start}:{stop} gave {where}{f.name} for {len(value)} vertices")
            into[start:stop] = value
        elif value is not None:
            _place(into, value, start, stop, f"{where}{f.name}.")


class ChunkMerge:
    """The chunk results of a face gathered as they come: per-vertex arrays written into face-sized arrays
    (so the chunks' copies are freed at once, and a merge never holds the face's results twice), the
    :class:`SamplePool` concatenated at the end in vertex order, timings summed.

    Parameters
    ----------
    n_vertices : int
    """

    def __init__(self, n_vertices: int):
        self.n = int(n_vertices)
        self.face: ChunkResult | None = None
        self.pools: dict[int, SamplePool] = {}
        self.timings = ChunkTimings()

    def add(self, start: int, stop: int, result: ChunkResult) -> None:
        """Add the result of the chunk of vertices ``start:stop`` (chunks in any order)."""
        if self.face is None:
            self.face = _allocate(result, self.n)
        _place(self.face, result, start, stop, "")
        self.timings = self.timings + result.timings
        if result.lobes is not None:
            self.pools[start] = result.lobes.pool

    def result(self) -> ChunkResult:
        """The merged result (as a chunk's, for the whole face)."""
        if self.face is None:
            raise ValueError("no chunk was added")
        face = replace(self.face, timings=self.timings)
        if face.lobes is not None:
            face.lobes = replace(face.lobes, pool=SamplePool.concatenate([self.pools[s] for s in sorted(self.pools)]))
        return face


# -- the face stage's results (skin_model.pipeline.face_stage) -------------------------------------------


@dataclass
class FaceNormals:
    """The face's normals (Weyrich 2006, Sec. 5.1; Nehab 2005), per vertex of the processed mesh.

    Attributes
    ----------
    avg : scipy.sparse.csr_matrix of shape (V, V)
        The mesh's vertex adjacency (neighbour averaging).
    mesh, photometric, corrected : ndarray of shape (V, 3)
        The scan's normals, the blended photometric normals, those corrected by the mesh's low frequencies.
    blend_weights : ndarray of shape (V, C)
        Each camera's weight in the blend.
    refined : RefinedPositions or None
        Nehab's refined positions (None when not solved).
    micro : ndarray of shape (V, C, 3) or None
        Per-view micro-normals of the pass that fitted the lobes (the corrected normal where a view saw
        no highlight, NaN where it saw nothing); None until the lobes are fitted.
    micro_blended : ndarray of shape (V, 3) or None
    """

    avg: object
    mesh: np.ndarray
    blend_weights: np.ndarray
    photometric: np.ndarray
    corrected: np.ndarray
    refined: object = None
    micro: np.ndarray | None = None
    micro_blended: np.ndarray | None = None


@dataclass
class FilledLobe:
    """One lobe model's per-vertex parameters with declined fits filled from their neighbours.

    Attributes
    ----------
    rho_s, shape : ndarray of shape (V,)
    filled : int
        Usable lumitexels whose values came from neighbours.
    """

    rho_s: np.ndarray
    shape: np.ndarray
    filled: int


@dataclass
class FaceTimings:
    """Wall seconds of the chunk and face stages."""

    chunk_stage_wall_s: float = 0.0
    normals_s: float = 0.0
    specular_pass_s: float = 0.0
    brdf_s: float = 0.0             # uniform fits, model choice per region, filling

    def as_dict(self) -> dict:
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


@dataclass
class FaceResult:
    """Everything stages 3-4 of ``dome process`` give (:func:`skin_model.pipeline.face_stage.process_face`).

    Attributes
    ----------
    chunks : ChunkResult
        Stage 3's merged chunks (the first pass).
    vertices : ChunkResult
        The final per-vertex results: the first pass's samples and photometric normals, the lobes of the
        pass that fitted them (the specular pass, or the first with ``specular_normals="mesh"``).
    normals : FaceNormals
    uniform : BrdfFit
        The spatially uniform Torrance-Sparrow fit over the face's pool (Fig. 7d).
    choices : list of RegionChoice
    ts, bp : FilledLobe
    model : ndarray of shape (V,) int8
        The chosen model's code per vertex (``MODEL_CODES``; -1 outside every chosen region).
    chunk_settings : dict
        The stage settings every chunk ran with (:data:`skin_model.pipeline.stages.DEFAULTS` and overrides).
    timings : FaceTimings
    settings : dict
        The face stage's own settings (:class:`~skin_model.pipeline.face_stage.FaceSettings` as a dict).
    """

    chunks: ChunkResult
    vertices: ChunkResult
    normals: FaceNormals
    uniform: object
    choices: list
    ts: FilledLobe
    bp: FilledLobe
    model: np.ndarray
    chunk_settings: dict
    timings: FaceTimings
    settings: dict = field(default_factory=dict)

    @property
    def lobes(self) -> LobePass:
        """The final albedo, lobes, micro-normals and pool."""
        return self.vertices.lobes

    @property
    def first_pass(self) -> LobePass | None:
        """The first pass's lobes where a specular pass fitted them again (else None)."""
        return self.chunks.lobes if self.chunks is not self.vertices else None
