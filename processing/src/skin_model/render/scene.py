"""What one render is asked for: the camera, the light, the BRDF and which passes to run.

A scene names only what it wants computed: ``subsurface=False`` skips the
dipole pass (the diffuse term is then the local ``alpha/pi Ft_i Ft_o E`` of
Eq. 10), ``shadows="auto"`` casts shadows only when the mesh can occlude
itself (not a plane), and ``"off"`` never.  :func:`scene_for_dome` builds the
scene of camera ``c`` and LED ``k`` of a calibration set, so that the render
is in the units of that camera's HDR frames and lines up with them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from skin_model.geometry.camera import PinholeCamera
from skin_model.render.lights import point_light_of_led
from skin_model.render.specular import BRDF_CHOICES

__all__ = ["RenderScene", "scaled_camera", "scene_for_dome", "DEFAULT_SUBSURFACE_SAMPLES"]

DEFAULT_SUBSURFACE_SAMPLES = 32
SHADOW_CHOICES = ("auto", "on", "off")


@dataclass(frozen=True)
class RenderScene:
    """One render.

    Attributes
    ----------
    camera : PinholeCamera
    lights : tuple of PointLight or DistantLight
    brdf : {"ts", "bp", "uniform-ts"}
    subsurface : bool, run the dipole pass
    subsurface_samples : int, samples per texel and channel of the dipole integral
    subsurface_texture_px : int or None, texel grid of the dipole pass (default: the maps' size)
    shadows : {"auto", "on", "off"}
    shadow_map_px : int
    gain : float, the camera's radiometric gain (lights.json): the image is in its HDR units
    camera_dirs : dict of str -> (3,), unit directions from the face to every dome camera (micro-normal views)
    """

    camera: PinholeCamera
    lights: tuple
    brdf: str = "ts"
    subsurface: bool = True
    subsurface_samples: int = DEFAULT_SUBSURFACE_SAMPLES
    subsurface_texture_px: int | None = None
    shadows: str = "auto"
    shadow_map_px: int = 1024
    gain: float = 1.0
    camera_dirs: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.brdf not in BRDF_CHOICES:
            raise ValueError(f"brdf must be one of {BRDF_CHOICES}, got {self.brdf!r}")
        if self.shadows not in SHADOW_CHOICES:
            raise ValueError(f"shadows must be one of {SHADOW_CHOICES}, got {self.shadows!r}")
        if int(self.subsurface_samples) < 1:
            raise ValueError(f"subsurface_samples must be >= 1, got {self.subsurface_samples}")
        if not self.lights:
            raise ValueError("a scene needs at least one light")
        if not (np.isfinite(self.gain) and self.gain > 0):
            raise ValueError(f"gain must be a positive number, got {self.gain}")

    def with_(self, **changes) -> "RenderScene":
        return replace(self, **changes)


def scaled_camera(camera: PinholeCamera, width: int | None) -> PinholeCamera:
    """``camera`` resampled to ``width`` pixels across (same field of view, pixel centres at integers)."""
    if width is None or int(width) == camera.width:
        return camera
    if int(width) < 1:
        raise ValueError(f"render width must be >= 1 pixel, got {width}")
    s = int(width) / camera.width
    K = camera.K.copy()
    K[0, 0] *= s
    K[1, 1] *= s
    K[0, 1] *= s
    K[0, 2] = s * (camera.K[0, 2] + 0.5) - 0.5
    K[1, 2] = s * (camera.K[1, 2] + 0.5) - 0.5
    # the lens acts on normalised coordinates: the same dist at any resolution
    return PinholeCamera(camera.name, K, camera.R, camera.t_mm, int(width), max(1, int(round(camera.height * s))),
                         camera.dist)


def scene_for_dome(cameras: dict, lights, camera: str, led: int, face_centre_mm, width: int | None = None,
                   **options) -> RenderScene:
    """The scene of dome camera ``camera`` under LED ``led`` of a calibration set.

    Parameters
    ----------
    cameras : dict of str -> PinholeCamera (``cameras.json``)
    lights : LightCalibration (``lights.json``)
    face_centre_mm : (3,), where the micro-normal views' directions are taken from
    width : int, optional, render width in pixels (default the camera's)
    **options : further :class:`RenderScene` fields
    """
    if camera not in cameras:
        raise KeyError(f"camera {camera!r} is not in the calibration (it has {sorted(cameras)})")
    gain = lights.camera_gain.get(camera)
    if gain is None:
        raise KeyError(f"lights.json has no radiometric gain for camera {camera!r}; "
                       f"it has {sorted(lights.camera_gain)}")
    centre = np.asarray(face_centre_mm, float)
    dirs = {}
    for name, cam in cameras.items():
        d = cam.center_mm - centre
        dirs[name] = d / np.linalg.norm(d)
    return RenderScene(scaled_camera(cameras[camera], width), (point_light_of_led(lights, led),),
                       gain=float(gain), camera_dirs=dirs, **options)
