"""Errors that speak to the person at the machine, and the exit codes they map to."""

from __future__ import annotations

EXIT_OK = 0
EXIT_INTERNAL = 1      # a bug: the traceback is saved to a file
EXIT_USAGE = 2
EXIT_DATA = 3          # bad input data (session, mesh, calibration file)
EXIT_HARDWARE = 10     # a device did not answer or answered wrongly
EXIT_PROTOCOL = 11     # host and firmware disagree on the protocol
EXIT_CAMERA = 12       # a camera returned nothing or garbage
EXIT_SAFETY = 13       # the controller latched a safety shutdown
EXIT_STORE = 14        # the session store cannot be written


class DomeError(Exception):
    """An error with a plain message, a hint of what to do, and an exit code."""

    code = EXIT_DATA

    def __init__(self, message: str, hint: str = "", code: int | None = None):
        super().__init__(message)
        self.message = message
        self.hint = hint
        if code is not None:
            self.code = code


class UsageError(DomeError):
    code = EXIT_USAGE


class HardwareError(DomeError):
    code = EXIT_HARDWARE


class ProtocolMismatch(DomeError):
    code = EXIT_PROTOCOL


class CameraError(DomeError):
    code = EXIT_CAMERA


class SafetyShutdown(DomeError):
    code = EXIT_SAFETY


class StoreError(DomeError):
    code = EXIT_STORE


class Verdict(DomeError):
    """A check that ran to its end and says no (doctor's NO-GO, a missing calibration).

    Its ``document`` is the command's full result, printed as the ``--json``
    line with ``ok`` false, so a script reads the reasons and the exit code
    tells it the answer is no.
    """

    def __init__(self, message: str, document: dict, hint: str = "", code: int = EXIT_DATA):
        super().__init__(message, hint, code)
        self.document = document
