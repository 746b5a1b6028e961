"""One camera's radiometric model: from raw counts to linear, flat-fielded counts per second.

The chain (each step the inverse of one stage of the sensor; Weyrich 2006,
Sec. 5 needs radiance "on the same footing" for every camera and pixel in
Eq. 8)::

    x_e   = lut[raw_e]                 black level and response linearisation (response.py)
    L_lin = merge_hdr(x_e, t_e)        the exposure bracket merged, saturated exposures dropped
    L     = L_lin / V(r)               flat field / vignetting divided out (vignetting.py)

``usable_max_dn`` is the raw code above which a pixel counts as saturated:
the response step measures it below the plateau of full well or ADC.  The
colour matrix is not part of one camera's model but of the set
(:mod:`skin_model.radiometry.colour`): it maps between cameras.

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Sec. 5, Eq. 8.
.. [EMVA 1288] EMVA Standard 1288, release 3.1 (2016).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skin_model.errors import CalibrationError
from skin_model.hdr import merge_hdr
from skin_model.radiometry.response import inverse_response_lut, response_dn
from skin_model.radiometry.vignetting import is_flat, vignetting_model


@dataclass(frozen=True)
class CameraRadiometry:
    """One camera's radiometric calibration.

    Attributes
    ----------
    black_level : ndarray of shape (C,), raw DN of no light
    response_b : ndarray of shape (J,), y = sum_j b_j x^j (b_1 = 1), DN above black of linear x
    usable_max_dn : float, raw DN above which a pixel is treated as saturated
    vignetting_k : (k1, k2); vignetting_centre_rc : (row, col) px; shape_hw : (H, W)
    linearity_error : float, EMVA-style max |y - x| / y over the usable range (before correction)
    response_residual : float, relative rms of the bracket means against the fit
    vignetting_residual : float, relative rms of the flat field against the vignetting fit
    bit_depth : int, ADC bits
    """

    black_level: np.ndarray
    response_b: np.ndarray
    usable_max_dn: float
    vignetting_k: tuple[float, float] = (0.0, 0.0)
    vignetting_centre_rc: tuple[float, float] = (0.0, 0.0)
    shape_hw: tuple[int, int] = (0, 0)
    linearity_error: float = 0.0
    response_residual: float = 0.0
    vignetting_residual: float = 0.0
    bit_depth: int = 12

    @classmethod
    def linear(cls, black_level_dn: float, saturation_dn: float, shape_hw, bit_depth: int = 12,
               channels: int = 3) -> "CameraRadiometry":
        """The model of an ideal sensor: linear, no vignetting (for a rig whose cameras are)."""
        return cls(np.full(channels, float(black_level_dn)), np.array([1.0]), float(saturation_dn),
                   shape_hw=tuple(int(x) for x in shape_hw), bit_depth=int(bit_depth))

    def response(self, x: np.ndarray) -> np.ndarray:
        """DN above black (same shape) of linear counts ``x``."""
        return response_dn(x, self.response_b)

    def inverse_lut(self) -> np.ndarray:
        """Linear counts above black (2^bits,) for each raw code (``merge_hdr``'s ``response``).

        Computed once per model (the model is frozen): processing asks for it for every
        (camera, LED) bracket of a session, the daily calibration for every Fluorilon image."""
        return self._derived("inverse_lut", lambda: inverse_response_lut(
            self.response_b, float(np.mean(self.black_level)), self.usable_max_dn, self.bit_depth))

    def vignetting_map(self) -> np.ndarray:
        """Relative flat-field response (H, W), 1 at the optical centre (computed once per model)."""
        return self._derived("vignetting_map", lambda: vignetting_model(
            self.shape_hw, self.vignetting_centre_rc, self.vignetting_k))

    def _derived(self, name: str, make) -> np.ndarray:
        cache = self.__dict__.setdefault("_derived_tables", {})
        if name not in cache:
            table = np.asarray(make())
            table.flags.writeable = False            # shared by every caller: nobody may edit it
            cache[name] = table
        return cache[name]

    def hdr_pixels(self, frames: np.ndarray, exposures_s, pixels: np.ndarray) -> np.ndarray:
        """:meth:`hdr` of the pixels ``pixels`` (flat indices into H x W) only: (P, C) counts/s.

        Pixel for pixel the same numbers as ``hdr(frames, exposures_s).reshape(-1, C)[pixels]``
        (the merge, the response and the flat field are per pixel), for a caller that reads a
        few blocks of a frame (the Fluorilon target under one LED) and not the whole of it."""
        frames = np.asarray(frames)
        if tuple(frames.shape[1:3]) != tuple(self.shape_hw):
            raise CalibrationError(f"frames of {frames.shape[1]} x {frames.shape[2]} px against a radiometric "
                                   f"calibration of {self.shape_hw[0]} x {self.shape_hw[1]} px")
        pixels = np.asarray(pixels, np.intp).ravel()
        flat_frames = frames.reshape(frames.shape[0], -1, *frames.shape[3:])[:, pixels]
        picked = flat_frames[:, :, None] if flat_frames.ndim == 3 else flat_frames[:, :, None, :]
        image = merge_hdr(picked, exposures_s, float(np.mean(self.black_level)), self.usable_max_dn,
                          response=self.inverse_lut())[:, 0]
        if is_flat(self.vignetting_k):
            return image
        flat = self.vignetting_map().ravel()[pixels]
        return image / (flat[:, None] if image.ndim == 2 else flat)

    def hdr(self, frames: np.ndarray, exposures_s) -> np.ndarray:
        """Linear, flat-fielded radiance (H, W, C) in counts/s of a bracket (E, H, W, C); NaN unusable."""
        frames = np.asarray(frames)
        if tuple(frames.shape[1:3]) != tuple(self.shape_hw):
            raise CalibrationError(f"frames of {frames.shape[1]} x {frames.shape[2]} px against a radiometric "
                                   f"calibration of {self.shape_hw[0]} x {self.shape_hw[1]} px")
        image = merge_hdr(frames, exposures_s, float(np.mean(self.black_level)), self.usable_max_dn,
                          response=self.inverse_lut())
        if is_flat(self.vignetting_k):
            return image
        flat = self.vignetting_map()
        return image / (flat[..., None] if image.ndim == 3 else flat)

    def to_json(self) -> dict:
        return {"black_level": np.asarray(self.black_level).tolist(),
                "response_b": np.asarray(self.response_b).tolist(),
                "usable_max_dn": float(self.usable_max_dn), "vignetting_k": list(self.vignetting_k),
                "vignetting_centre_rc": list(self.vignetting_centre_rc), "shape_hw": list(self.shape_hw),
                "linearity_error": self.linearity_error, "response_residual": self.response_residual,
                "vignetting_residual": self.vignetting_residual, "bit_depth": self.bit_depth}

    @classmethod
    def from_json(cls, d: dict, where: str = "radiometry") -> "CameraRadiometry":
        try:
            radio = cls(np.asarray(d["black_level"], float).reshape(-1), np.asarray(d["response_b"], float),
                        float(d["usable_max_dn"]), tuple(float(x) for x in d["vignetting_k"]),
                        tuple(float(x) for x in d["vignetting_centre_rc"]),
                        tuple(int(x) for x in d["shape_hw"]), float(d.get("linearity_error", 0.0)),
                        float(d.get("response_residual", 0.0)), float(d.get("vignetting_residual", 0.0)),
                        int(d.get("bit_depth", 12)))
        except (KeyError, TypeError, ValueError) as exc:
            raise CalibrationError(f"{where}: not a camera radiometry ({exc!r} missing or malformed); "
                                   "run `dome calibrate daily` to measure it again") from exc
        numbers = np.concatenate([radio.black_level, radio.response_b, [radio.usable_max_dn],
                                  radio.vignetting_k, radio.vignetting_centre_rc])
        if not np.all(np.isfinite(numbers)) or radio.response_b.size == 0 or radio.response_b[0] <= 0:
            raise CalibrationError(f"{where}: the radiometry has non-finite numbers or a response without "
                                   "a positive linear term; run `dome calibrate daily` to measure it again")
        if not radio.usable_max_dn > float(np.max(radio.black_level)):
            raise CalibrationError(f"{where}: the usable maximum {radio.usable_max_dn} DN is not above the "
                                   f"black level {radio.black_level.tolist()} DN")
        return radio
