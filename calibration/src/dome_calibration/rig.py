"""What the daily calibration needs from the dome: a small protocol, and how a provider is found.

The routine asks a :class:`CalibrationRig` to put a target somewhere and to
capture frames; it never knows whether a technician moved a real target on
the fixture or a simulator changed its scene.  A real dome's rig drives the
host's capture engine and prompts the technician; the simulated dome's rig
lives in the simulators package and reaches the ``dome`` command through the
``dome.calibration_rigs`` entry-point group (runtime code never imports the simulators).

Targets (``place``): ``"cap"`` (lens caps on: dark frames), ``"flat"`` (the
diffuser caps: a flat field), ``"charuco"``, ``"chart"``, ``"fluorilon"``
(at a :class:`~dome_calibration.targets.TargetPose`), ``"empty"``.
Light (``capture``): ``None`` for the work light, an LED channel otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib.metadata import EntryPoint, entry_points
from typing import Protocol, Sequence

import numpy as np

from dome_calibration.targets import TargetPose

RIG_GROUP = "dome.calibration_rigs"


class CameraUnavailable(RuntimeError):
    """A camera delivered no frames (unplugged, not powered, not triggered)."""

    def __init__(self, camera: str, why: str = "no frames arrived"):
        super().__init__(f"camera {camera}: {why}")
        self.camera = camera


@dataclass
class RigDesign:
    """What the dome's drawings say, before calibration.

    Attributes
    ----------
    cameras : dict of name -> dict with ``width``, ``height``, ``bit_depth``, ``trigger_line``
    led_positions_mm : dict of channel -> ndarray of shape (3,), nominal mounting positions
    reference_camera : str, the camera whose units the light calibration uses
    fiber : bool, whether the rig has a fiber sensor head to calibrate
    """

    cameras: dict[str, dict]
    led_positions_mm: dict[int, np.ndarray]
    reference_camera: str
    fiber: bool = False
    meta: dict = field(default_factory=dict)


class FiberRig(Protocol):
    """The fiber sensor head's camera, as the fiber calibration drives it."""

    def dark(self, exposure_s: float, temperature_c: float) -> np.ndarray:
        """One lens-capped frame (rows, cols, C) uint16."""

    def reference(self, name: str, exposure_s: float) -> np.ndarray:
        """One frame with the head on reference ``name`` (``"flat"`` or a phantom)."""

    def phantom_profile(self, name: str, radius_mm: np.ndarray) -> np.ndarray:
        """The certified R(r) (N, C) of phantom ``name`` at ``radius_mm`` (N,)."""


class CalibrationRig(Protocol):
    def design(self) -> RigDesign:
        """The dome's nominal description."""

    def place(self, target: str, where: TargetPose | None = None) -> None:
        """Put ``target`` at ``where`` (a fixture position) or take it away."""

    def capture(self, camera: str, exposures_s: Sequence[float], light: int | None) -> np.ndarray:
        """Raw frames (E, H, W, C) uint16 at each exposure; raises :class:`CameraUnavailable`."""

    def fiber_rig(self) -> FiberRig | None:
        """The fiber sensor head, or None when the rig has none."""


class RigNotFound(LookupError):
    pass


def load_rig(name: str, **options) -> CalibrationRig:
    """Build the rig provider ``name``: an entry point of group ``dome.calibration_rigs``, or ``module:factory``.

    The factory is called with ``options`` and returns a :class:`CalibrationRig`.
    """
    if ":" in name:
        ep = EntryPoint(name="explicit", value=name, group=RIG_GROUP)
    else:
        found = [e for e in entry_points(group=RIG_GROUP) if e.name == name]
        if not found:
            known = sorted(e.name for e in entry_points(group=RIG_GROUP))
            raise RigNotFound(
                f"no rig provider '{name}' in entry-point group {RIG_GROUP} (installed: "
                f"{', '.join(known) or 'none'}); name one as module:factory with --rig, e.g. "
                "--rig dome_sim.targets.provider:sim_rig")
        ep = found[0]
    try:
        factory = ep.load()
    except (ImportError, AttributeError) as exc:
        raise RigNotFound(f"rig provider {ep.value} cannot be loaded: {exc}") from exc
    return factory(**options)
