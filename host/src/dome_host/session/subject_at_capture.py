"""The subject's condition, age, gender and skin type as a capture records them.

``dome capture run --condition cold --age 34 --gender f --skin-type III``
and the daemon's ``POST /api/capture`` give these optional facts; the
session manifest keeps them as ``subject_at_capture``
(:data:`dome_formats.session.SUBJECT_AT_CAPTURE`), and ``dome stats build``
reads them from there.  They sit beside the subject's pseudonymous code:
nothing here can hold a name.  The vocabulary is
:mod:`dome_formats.subject`'s.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from dome_formats.subject import (AGE_MAX_YEARS, CONDITIONS, GENDERS, SKIN_TYPES, parse_gender,
                                  parse_skin_type)
from dome_host.errors import UsageError

__all__ = ["SubjectAtCapture", "from_options"]


@dataclass(frozen=True)
class SubjectAtCapture:
    """Each field ``None`` when not recorded; a bad value is a UsageError saying what was wrong."""

    condition: str | None = None
    age_years: int | None = None
    gender: str | None = None
    skin_type: int | None = None

    def __post_init__(self):
        if self.condition is not None and self.condition not in CONDITIONS:
            raise UsageError(f"condition {self.condition!r} is not one of {', '.join(CONDITIONS)}",
                             hint="nothing was captured; give one of those, or leave it out")
        age = self.age_years
        if age is not None and (isinstance(age, bool) or not isinstance(age, int)
                                or not 0 <= age <= AGE_MAX_YEARS):
            raise UsageError(f"age {age!r} is not a whole number of years in 0-{AGE_MAX_YEARS}",
                             hint="nothing was captured; give the age in whole years, or leave it out")
        if self.gender is not None and self.gender not in GENDERS:
            raise UsageError(f"gender {self.gender!r} is not one of {', '.join(GENDERS)}",
                             hint="nothing was captured")
        if self.skin_type is not None and self.skin_type not in SKIN_TYPES:
            raise UsageError(f"skin type {self.skin_type!r} is not a Fitzpatrick type 1-6 (I-VI)",
                             hint="nothing was captured")

    def to_json(self) -> dict:
        """The manifest's ``subject_at_capture`` document."""
        return asdict(self)


def from_options(condition=None, age=None, gender=None, skin_type=None) -> SubjectAtCapture | None:
    """From command-line text (``--gender f``, ``--skin-type II``, ``--age 34``); None when all are absent."""
    if condition is None and age is None and gender is None and skin_type is None:
        return None
    try:
        age_years = None if age is None else int(str(age).strip())
    except ValueError:
        raise UsageError(f"--age {age!r} is not a whole number of years",
                         hint="nothing was captured; give e.g. --age 34") from None
    try:
        g = None if gender is None else parse_gender(gender)
        st = None if skin_type is None else parse_skin_type(skin_type)
    except ValueError as err:
        raise UsageError(str(err), hint="nothing was captured") from None
    c = None if condition is None else str(condition).strip().lower()
    return SubjectAtCapture(condition=c, age_years=age_years, gender=g, skin_type=st)
