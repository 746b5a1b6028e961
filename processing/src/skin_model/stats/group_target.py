"""A population group's BRDF histograms per face region: the target of ``dome edit --toward-group``.

Weyrich 2006, Sec. 8, moves a face's BRDF parameters towards "another
parameter histogram" region by region with histogram interpolation (Matusik
et al. 2005).  For a group of the database (e.g. women of 20-40 with skin
type II) the target of each region and parameter is the members' histograms
combined the same way: the mean of their inverse CDFs
(:func:`skin_model.edit.histograms.barycentre`), so the target is the
group's typical face, with the spread of one face rather than the spread of
all of them pooled.

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Sec. 8.
.. [2] W. Matusik, M. Zwicker, F. Durand, SIGGRAPH 2005, Sec. 4.
"""

from __future__ import annotations

from dataclasses import dataclass

from skin_model.edit.histograms import Histogram, barycentre
from skin_model.stats.query import Query, select

__all__ = ["GroupTarget", "group_target"]


@dataclass(frozen=True)
class GroupTarget:
    """The group's histograms (``histograms[name][region]``), who is in it, and how it was asked."""

    histograms: dict
    members: tuple[str, ...]
    description: str


def group_target(records: list, query: Query, brdf_model: str, only=None) -> GroupTarget:
    """The group ``query`` picks from ``records``, as one histogram per BRDF map and region.

    Parameters
    ----------
    records : list of SubjectRecord
    query : Query
    brdf_model : str
        The BRDF model of the face to edit; members fitted with another are left out.
    only : iterable of int, optional
        The regions wanted (default: every region a member describes).

    Raises
    ------
    ValueError
        No subject of the database is in the group, none of them has the face's BRDF
        model, or the database holds no parameter histograms (built before they were kept).
    """
    group = select(records, query)
    what = query.describe()
    if not group:
        raise ValueError(f"no subject of the {len(records)} in the database is in the group "
                         f"({what})")
    same = [r for r in group if r.brdf_model == brdf_model]
    if not same:
        models = sorted({r.brdf_model for r in group})
        raise ValueError(f"the {len(group)} subjects of the group ({what}) were fitted with "
                         f"{', '.join(models)}, the face with {brdf_model}: their parameters "
                         "do not correspond")
    if not any(r.parameter_histograms for r in same):
        raise ValueError("the database holds no parameter histograms (it was built before they "
                         "were kept); build it again with dome stats build")
    wanted = None if only is None else {str(r) for r in only}
    keyed: dict[str, dict[int, list[Histogram]]] = {}
    for r in same:
        for region, params in r.parameter_histograms.items():
            if wanted is not None and region not in wanted:
                continue
            for name in params:
                h = r.parameter_histogram(region, name)
                if h is not None and h.total > 0:
                    keyed.setdefault(name, {}).setdefault(int(region), []).append(h)
    histograms = {name: {region: barycentre(hs) for region, hs in sorted(by_region.items())}
                  for name, by_region in sorted(keyed.items())}
    return GroupTarget(histograms, tuple(r.subject for r in same), what)
