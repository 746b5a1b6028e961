"""What a capture records of its subject: external condition, age, gender, Fitzpatrick skin type.

Weyrich 2006, Sec. 7, records for each of its 149 subjects "age, gender, and
skin type", and the external condition the skin was measured in ("normal,
cold, hot, sweaty, with makeup, with lotion, and with powder").  The
vocabulary is declared here once: the session manifest's
``subject_at_capture`` document (:mod:`dome_formats.session`), the capture
command and daemon that fill it, and the reflectance database that reads it
all take it from this module.  Nothing here names a person: the subject is
its pseudonymous code, and these are the only facts kept beside it.
"""

from __future__ import annotations

__all__ = ["CONDITIONS", "GENDERS", "SKIN_TYPES", "AGE_MAX_YEARS", "ROMAN", "parse_skin_type",
           "parse_gender", "skin_type_text"]

CONDITIONS = ("normal", "cold", "hot", "sweaty", "makeup", "lotion", "powder")   # Sec. 7
GENDERS = ("F", "M")                     # as the paper's Table 2 counts them
SKIN_TYPES = (1, 2, 3, 4, 5, 6)          # Fitzpatrick I-VI, recorded as integers
AGE_MAX_YEARS = 130                      # whole years, 0..130
ROMAN = {"I": 1, "II": 2, "III": 3, "IV": 4, "V": 5, "VI": 6}


def parse_skin_type(value) -> int:
    """A Fitzpatrick skin type from ``"II"``, ``"ii"``, ``"2"`` or ``2``; ValueError naming the value."""
    text = str(value).strip().upper()
    if text in ROMAN:
        return ROMAN[text]
    if text.isdigit() and int(text) in SKIN_TYPES:
        return int(text)
    raise ValueError(f"skin type {value!r} is not a Fitzpatrick type: give I-VI or 1-6")


def skin_type_text(value: int) -> str:
    """The Roman numeral of a skin type (``2`` -> ``"II"``)."""
    return next(k for k, v in ROMAN.items() if v == value)


def parse_gender(value) -> str:
    """``"F"`` or ``"M"`` from either case; ValueError naming the value."""
    text = str(value).strip().upper()
    if text not in GENDERS:
        raise ValueError(f"gender {value!r} is not one of {', '.join(GENDERS)} (either case)")
    return text
