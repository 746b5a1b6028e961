"""Errors processing raises for input it cannot use, each saying what was wrong.

They derive from ``ValueError`` so that library users can catch them plainly;
the ``dome`` command turns them into a message and exit code 3 (bad data).
"""


class ProcessingError(ValueError):
    """Bad input to a processing stage; nothing was written."""


class SessionDataError(ProcessingError):
    """A session that cannot be processed (missing frames, missing manifest entries)."""


class MeshError(ProcessingError):
    """A mesh that processing cannot use."""


class CalibrationError(ProcessingError):
    """A calibration file processing cannot trust."""
