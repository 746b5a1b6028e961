"""The subject pseudonym rule, declared once: what a subject code may look like.

Subjects are pseudonymous (design: "codes like S0042, no names").  The
default rule is one to three capital letters the lab chooses, then one to
six digits; anything else (``JohnSmith``, ``Jane Doe``, an e-mail address)
is refused before anything is stored.  The daemon's request model publishes
:data:`PSEUDONYM_PATTERN` in its OpenAPI document and checks every code with
:func:`validate_pseudonym`.
"""

from __future__ import annotations

import re

from dome_host.errors import UsageError

PSEUDONYM_PATTERN = r"^[A-Z]{1,3}[0-9]{1,6}$"
PSEUDONYM_MAX_CHARS = 9
_RULE = re.compile(PSEUDONYM_PATTERN)


def validate_pseudonym(code: str) -> str:
    """Return ``code`` if it is a pseudonym; UsageError saying what a pseudonym looks like if not.

    Parameters
    ----------
    code : str
        The subject code as given (no stripping: ``" S0042"`` is refused, not mended).
    """
    if not isinstance(code, str) or not _RULE.fullmatch(code):
        raise UsageError(f"subject {code!r} is not a pseudonym: a subject code is 1-3 capital "
                         "letters and 1-6 digits, such as S0042",
                         hint="use the study's pseudonym for this subject, never a name")
    return code
