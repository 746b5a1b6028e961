"""The sensor-head measurement sequence (Weyrich 2006, Sec. 5.4).

Wait for the suction membrane to settle, light the source fiber, capture
23 exposures bracketed by 2/3 f-stop (``t_k = t0 2^(2k/3)``), switch the
source off. The vacuum is checked before and after every frame; if it is
lost the source goes off at once and :class:`VacuumLostError` names the
bracket, so the operator knows the head moved and which data are gone.
The source is switched off on every exit path (``finally``).

The devices are small protocols: a camera with ``capture(exposure_s,
temperature_c) -> uint16 image`` and a head with ``wait_settled(timeout_s)
-> bool``, ``source_on()``, ``source_off()``, ``vacuum_ok() -> bool``. The
pump loop itself runs in the controller firmware; the head object is the
host's view of it (or the simulator's).

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Sec. 5.4 (23 images, 2/3 f-stop,
   suction membrane at constant pressure).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

__all__ = ["FiberCameraProtocol", "HeadProtocol", "Brackets", "VacuumError", "VacuumLostError",
           "bracket_exposures_s", "run_brackets", "capture_darks", "N_BRACKETS", "T0_S"]

N_BRACKETS = 23
T0_S = 1.2e-3  # shortest exposure; 23 brackets then sum to ~84 s (paper: ~88 s)


class FiberCameraProtocol(Protocol):
    def capture(self, exposure_s: float, temperature_c: float) -> np.ndarray: ...


class HeadProtocol(Protocol):
    def wait_settled(self, timeout_s: float) -> bool: ...
    def source_on(self) -> None: ...
    def source_off(self) -> None: ...
    def vacuum_ok(self) -> bool: ...


class VacuumError(RuntimeError):
    """The membrane vacuum did not settle before the sequence."""


class VacuumLostError(RuntimeError):
    """The vacuum was lost during bracket ``bracket`` (0-based)."""

    def __init__(self, bracket: int, exposure_s: float, n_brackets: int):
        self.bracket, self.exposure_s = bracket, exposure_s
        super().__init__(
            f"vacuum lost during bracket {bracket + 1} of {n_brackets} "
            f"(exposure {exposure_s:.4g} s); source switched off, brackets "
            f"{bracket + 1}..{n_brackets} not captured: re-seat the head and repeat the site")


@dataclass
class Brackets:
    """Captured frames of one sequence.

    Attributes
    ----------
    frames : ndarray of uint16, shape (E, H, W, C)
        Raw frames in capture order.
    exposures_s : ndarray of shape (E,)
        Exposure of each frame, s.
    temperature_c : float
        Sensor temperature the frames were taken at, degC.
    source_on : bool
        True for lit frames, False for dark frames.
    n_per_exposure : int
        Frames averaged per exposure (dark frames).
    elapsed_s : float
        Wall time of the capture loop, s (the simulator's is ~0).
    stopped_early : bool
        True when a stop rule ended the sequence before the last bracket.
    """

    frames: np.ndarray
    exposures_s: np.ndarray
    temperature_c: float
    source_on: bool = True
    n_per_exposure: int = 1
    elapsed_s: float = 0.0
    stopped_early: bool = False
    meta: dict = field(default_factory=dict)

    @property
    def exposure_total_s(self) -> float:
        """Sum of exposure times, s."""
        return float(np.sum(self.exposures_s) * self.n_per_exposure)


def bracket_exposures_s(t0_s: float = T0_S, n: int = N_BRACKETS, stop_f: float = 2.0 / 3.0):
    """``t_k = t0 2^(k stop_f)``, k = 0..n-1, ndarray of shape (n,), s."""
    return t0_s * 2.0 ** (stop_f * np.arange(n))


def run_brackets(
    camera: FiberCameraProtocol,
    head: HeadProtocol,
    exposures_s=None,
    temperature_c: float = 20.0,
    settle_timeout_s: float = 10.0,
    stop: Callable[[int, np.ndarray], bool] | None = None,
    next_bracket: Callable[[int, np.ndarray], int | None] | None = None,
) -> Brackets:
    """Run the lit sequence: settle, source on, brackets, source off.

    Parameters
    ----------
    camera, head
        Devices (see the module docstring).
    exposures_s : array_like of shape (E,), optional
        Default :func:`bracket_exposures_s` (23 brackets, 2/3 stop).
    temperature_c : float
        Sensor temperature, degC, passed to ``capture``.
    settle_timeout_s : float
        Longest wait for the vacuum to settle, s.
    stop : callable(k, frame) -> bool, optional
        Called after each frame; True ends the sequence early (adaptive
        bracketing).
    next_bracket : callable(k, frame) -> int or None, optional
        Called after each frame instead of stepping to ``k + 1``: the index
        of the next bracket to capture (greater than ``k``), or None to end
        (sparse bracketing, :class:`fiber_sensor.bracket_plan.DynamicRangePlan`).
        The frames come back in capture order, with their exposures.

    Returns
    -------
    Brackets

    Raises
    ------
    VacuumError
        The vacuum did not settle (nothing captured, source never lit).
    VacuumLostError
        The vacuum was lost before or during a bracket (source off).
    """
    exposures = bracket_exposures_s() if exposures_s is None else np.asarray(exposures_s, float)
    if not head.wait_settled(settle_timeout_s):
        raise VacuumError(f"vacuum did not settle within {settle_timeout_s} s: check the "
                          "membrane seal and the pump; nothing was captured")
    if stop is not None and next_bracket is not None:
        raise ValueError("give either a stop rule or a next-bracket rule, not both")
    frames, taken, start, early = [], [], time.perf_counter(), False
    head.source_on()
    try:
        k = 0
        while k is not None:
            t = exposures[k]
            if not head.vacuum_ok():
                raise VacuumLostError(k, float(t), exposures.size)
            frame = camera.capture(float(t), temperature_c)
            if not head.vacuum_ok():  # lost during the exposure: the frame is invalid
                raise VacuumLostError(k, float(t), exposures.size)
            frames.append(frame)
            taken.append(k)
            if next_bracket is not None:
                nxt = next_bracket(k, frame)
                if nxt is not None and not k < nxt < exposures.size:
                    raise ValueError(f"the next-bracket rule chose bracket {nxt} after {k} of "
                                     f"{exposures.size}; it must move forward within the ladder")
                early = nxt is None and k + 1 < exposures.size
                k = nxt
            elif k + 1 >= exposures.size:
                k = None
            elif stop is not None and stop(k, frame):
                early, k = True, None
            else:
                k += 1
    finally:
        head.source_off()
    return Brackets(np.stack(frames), exposures[taken].copy(), float(temperature_c),
                    True, 1, time.perf_counter() - start, early)


def capture_darks(
    camera: FiberCameraProtocol,
    head: HeadProtocol,
    exposures_s,
    temperature_c: float = 20.0,
    n_frames: int = 1,
) -> Brackets:
    """Dark frames with the source off, ``n_frames`` averaged per exposure.

    Returns
    -------
    Brackets
        ``frames`` is float64 of shape (E, H, W, C): the mean raw dark
        frame per exposure (black level included); ``source_on`` False.
    """
    head.source_off()
    start = time.perf_counter()
    darks = [np.mean([camera.capture(float(t), temperature_c) for _ in range(n_frames)], axis=0)
             for t in np.asarray(exposures_s, float)]
    return Brackets(np.stack(darks), np.asarray(exposures_s, float).copy(), float(temperature_c),
                    False, int(n_frames), time.perf_counter() - start)
