"""The subject's pseudonymous code: one rule, configurable by the lab, enforced everywhere.

Subjects are known by a code the lab assigns (``S0042``), never by a name.
The rule is a regular expression the whole code must match: by default one
to three capital letters then one to six digits (``S0042``, ``HC012``).  A
lab sets its own with ``$DOME_PSEUDONYM_PATTERN``.  Whatever the pattern,
a code that holds a run of four or more letters is refused, since that is
what a name (``JohnSmith``, ``S0042Miller``) looks like and no lab code
needs.  The capture (terminal and daemon) and the catalog all call
:func:`validate_pseudonym`.
"""

from __future__ import annotations

import os
import re

from dome_host.errors import UsageError

PATTERN_ENV = "DOME_PSEUDONYM_PATTERN"
DEFAULT_PATTERN = r"[A-Z]{1,3}[0-9]{1,6}"
NAME_LIKE = re.compile(r"[^\W\d_]{4,}")       # four letters in a row, in any script
MAX_LENGTH = 32
# What the daemon's OpenAPI document publishes: the default format (a lab's own
# $DOME_PSEUDONYM_PATTERN is enforced by validate_pseudonym, which every path calls).
PSEUDONYM_PATTERN = f"^{DEFAULT_PATTERN}$"
PSEUDONYM_MAX_CHARS = MAX_LENGTH


def pseudonym_pattern() -> re.Pattern:
    """The lab's rule: ``$DOME_PSEUDONYM_PATTERN``, else :data:`DEFAULT_PATTERN`."""
    text = os.environ.get(PATTERN_ENV) or DEFAULT_PATTERN
    try:
        return re.compile(text)
    except re.error as exc:
        raise UsageError(f"${PATTERN_ENV} {text!r} is not a regular expression: {exc}",
                         hint=f"set it to the lab's code format, e.g. {DEFAULT_PATTERN!r}") from exc


def validate_pseudonym(code: str) -> str:
    """``code`` if it is a pseudonym by the lab's rule; UsageError saying why otherwise."""
    pattern = pseudonym_pattern()
    hint = (f"use the study's pseudonym (e.g. S0042), never a name; the format is {pattern.pattern!r}"
            f" (set by ${PATTERN_ENV})")
    if not isinstance(code, str) or not code:
        raise UsageError("no subject code was given: a session needs the subject's pseudonymous code",
                         hint=hint)
    shown = code if len(code) <= MAX_LENGTH else code[:MAX_LENGTH] + "..."
    if len(code) > MAX_LENGTH or not code.isascii() or not code.isalnum():
        raise UsageError(f"subject code {shown!r} is not a pseudonymous code: only letters and digits, "
                         f"at most {MAX_LENGTH}; nothing was recorded", hint=hint)
    if NAME_LIKE.search(code):
        raise UsageError(f"subject code {code!r} is not a pseudonymous code: it looks like a name "
                         "(four or more letters in a row); nothing was recorded", hint=hint)
    if not pattern.fullmatch(code):
        raise UsageError(f"subject code {code!r} is not a pseudonymous code of the lab's format "
                         f"{pattern.pattern!r}; nothing was recorded", hint=hint)
    return code
