"""Editing a face model: its texture, colour and BRDF moved towards another face's.

The three edits of Weyrich 2006, Sec. 8 (Fig. 17) on a :class:`FaceModel`:

- **texture**: the albedo map takes the steerable-pyramid histograms of the
  other face's (moles, freckles, pores), starting from the source albedo;
- **colour**: the albedo's colour distribution becomes the other face's,
  texel ranks kept;
- **BRDF**: every BRDF parameter map moves a fraction ``t`` towards the other
  face's histogram, region by region; or towards a population group's
  (:func:`edit_toward_group`, the histograms from
  :func:`skin_model.stats.group_target.group_target`).

Each can be limited to face regions through a region map (an integer label
per texel).  The subsurface parameters are never touched: "the translucency
values of the source and result models remain the same"; the modulation
texture M = alpha / alpha_avg (Eq. 7) follows the new albedo against the
unchanged alpha_avg.  The edit is recorded in the model's provenance.

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Sec. 8 and Eq. 7.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from skin_model.edit.parameter_transfer import (WHOLE_FACE, region_histograms, transfer_colour,
                                               transfer_maps)
from skin_model.edit.texture_transfer import transfer_texture
from skin_model.model.face_model import FaceModel

__all__ = ["EditRequest", "EditReport", "edit_face", "edit_toward_group"]


@dataclass(frozen=True)
class EditRequest:
    """What to take from the other face.

    Attributes
    ----------
    texture, colour, brdf : bool
        The edits to make (at least one).
    brdf_weight : float in [0, 1]
        Histogram interpolation weight of the BRDF edit (1: the other face's).
    colour_weight : float in [0, 1]
    regions : tuple of int, optional
        Edit only these labels of the region maps (default: the whole face).
    iterations : int
        Heeger-Bergen iterations of the texture edit.
    noise : float
        Noise added to the source albedo before its texture is matched, relative
        to each channel's standard deviation.
    seed : int
    """

    texture: bool = False
    colour: bool = False
    brdf: bool = False
    brdf_weight: float = 1.0
    colour_weight: float = 1.0
    regions: tuple | None = None
    iterations: int = 5
    noise: float = 0.05
    seed: int = 0

    def __post_init__(self):
        if not (self.texture or self.colour or self.brdf):
            raise ValueError("an edit must take at least one of texture, colour, brdf")
        for name in ("brdf_weight", "colour_weight"):
            w = getattr(self, name)
            if not 0.0 <= w <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {w}")


@dataclass
class EditReport:
    """What an edit did: the texture histogram distance before and after, and the BRDF
    medians per region before and after."""

    texture_distance_before: float | None = None
    texture_distance_after: float | None = None
    brdf_medians: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"texture_distance_before": self.texture_distance_before,
                "texture_distance_after": self.texture_distance_after,
                "brdf_medians": self.brdf_medians}


def _mask(regions, wanted, shape):
    if regions is None or wanted is None:
        return None
    regions = np.asarray(regions)
    if regions.shape != tuple(shape):
        raise ValueError(f"a region map of {regions.shape} for maps of {tuple(shape)}")
    return np.isin(regions, list(wanted))


def _medians(maps: dict, regions) -> dict:
    labels = np.zeros(next(iter(maps.values())).shape, np.int32) if regions is None else regions
    out = {}
    for name, v in maps.items():
        out[name] = {int(r): float(np.nanmedian(v[labels == r]))
                     for r in np.unique(labels[labels >= 0]) if np.isfinite(v[labels == r]).any()}
    return out


def edit_face(source: FaceModel, other: FaceModel, request: EditRequest, source_regions=None,
              other_regions=None) -> tuple[FaceModel, EditReport]:
    """``source`` with the requested properties of ``other``.

    Parameters
    ----------
    source, other : FaceModel
        Any map sizes; region maps are (H, W) integer labels of each (negative: none).
    request : EditRequest
    source_regions, other_regions : ndarray of int, optional
        Required when ``request.regions`` is given.

    Returns
    -------
    FaceModel, EditReport
    """
    if request.regions is not None and (source_regions is None or other_regions is None):
        raise ValueError("editing by region needs a region map of both faces")
    report = EditReport()
    albedo = source.albedo
    if request.colour:
        albedo = transfer_colour(albedo, other.albedo, request.colour_weight, source_regions,
                                 other_regions, request.regions)
    if request.texture:
        done = transfer_texture(
            albedo, other.albedo, iterations=request.iterations, noise=request.noise,
            source_mask=_mask(source_regions, request.regions, source.shape),
            target_mask=_mask(other_regions, request.regions, other.shape),
            rng=np.random.default_rng(request.seed))
        albedo = done.albedo
        report.texture_distance_before = done.distance_before
        report.texture_distance_after = done.distance_after
    brdf = source.brdf
    if request.brdf:
        if source.brdf_model != other.brdf_model:
            raise ValueError(f"the faces have different BRDF models ({source.brdf_model} and "
                             f"{other.brdf_model}): their parameters do not correspond")
        target = region_histograms(other.brdf, other_regions, request.regions)
        brdf = transfer_maps(source.brdf, target, request.brdf_weight, source_regions,
                             request.regions)
        report.brdf_medians = {"before": _medians(source.brdf, source_regions),
                               "after": _medians(brdf, source_regions),
                               "other": _medians(other.brdf, other_regions)}
    provenance = dict(source.provenance)
    provenance["edit"] = {
        "other": other.provenance.get("session", other.provenance.get("subject", "unknown")),
        "texture": request.texture, "colour": request.colour, "brdf": request.brdf,
        "brdf_weight": request.brdf_weight, "colour_weight": request.colour_weight,
        "regions": list(request.regions) if request.regions is not None else None,
        "iterations": request.iterations, "noise": request.noise, "seed": request.seed,
        "report": report.to_dict()}
    edited = replace(source, albedo=albedo, brdf=brdf, provenance=provenance, modulation=None)
    return edited, report


def _target_medians(target: dict) -> dict:
    return {name: {int(r): float(h.quantile(np.array([0.5]))[0]) for r, h in by_region.items()}
            for name, by_region in target.items()}


def edit_toward_group(source: FaceModel, target: dict, request: EditRequest, source_regions=None,
                      group: str = "", members=()) -> tuple[FaceModel, EditReport]:
    """``source`` with its BRDF maps moved towards a population group's histograms.

    Parameters
    ----------
    source : FaceModel
    target : dict of str -> dict of int -> Histogram
        The group's histogram per BRDF map and region label (``group_target(...).histograms``).
    request : EditRequest
        A BRDF edit only: a group has no albedo map to take texture or colour from.
    source_regions : ndarray of int, shape (H, W), optional
        The face's region map; without one, only a target of the whole face (label 0) fits.
    group, members : str, sequence of str
        The group in words and its subjects' codes, for the provenance.

    Raises
    ------
    ValueError
        A texture or colour edit asked for, a target by region for a face without a region
        map, or a target that names no BRDF map of the face.
    """
    if request.texture or request.colour or not request.brdf:
        raise ValueError("a group edit moves the BRDF only (the database holds no albedo maps "
                         "to take texture or colour from)")
    labels = {r for by_region in target.values() for r in by_region}
    if source_regions is None and (request.regions is not None or labels - {WHOLE_FACE}):
        raise ValueError(f"the group is described by region (labels {sorted(labels)}) and the "
                         "face has no region map (regions.exr) to match them with")
    if not set(target) & set(source.brdf):
        raise ValueError(f"the group describes {', '.join(sorted(target)) or 'no BRDF map'}, the "
                         f"face has {', '.join(sorted(source.brdf))}")
    brdf = transfer_maps(source.brdf, target, request.brdf_weight, source_regions, request.regions)
    report = EditReport(brdf_medians={"before": _medians(source.brdf, source_regions),
                                      "after": _medians(brdf, source_regions),
                                      "group": _target_medians(target)})
    provenance = dict(source.provenance)
    provenance["edit"] = {
        "toward_group": group, "group_subjects": list(members), "brdf": True,
        "brdf_weight": request.brdf_weight,
        "regions": list(request.regions) if request.regions is not None else None,
        "report": report.to_dict()}
    return replace(source, brdf=brdf, provenance=provenance), report
