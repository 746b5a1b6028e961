"""The simulated fiber sensor head: suction membrane, source LED, fiber camera.

:class:`SensorHeadSim` holds the ground truth and hands out the two device
objects the runtime sequence (``fiber_sensor.sequence``) drives:

* ``sim.head`` -- :class:`SimHead`: ``wait_settled(timeout_s)``,
  ``source_on()``, ``source_off()``, ``vacuum_ok()``. The pump loop itself
  lives in the controller firmware; here the vacuum is an input
  (``set_vacuum(kpa)``), and a loss can be scheduled at a given capture;
* ``sim.camera`` -- :class:`FiberCamera`: ``capture(exposure_s,
  temperature_c) -> uint16`` image of shape (rows, cols, 3).

Camera model (a cooled 12-bit colour sensor; effects modelled: spot
optics, per-fiber throughput, LED power per channel, dark current,
shot and read noise, black level, ADC saturation; not modelled: Bayer,
stray light, hot pixels). Electrons per pixel are Poisson with mean
``(signal + dark(T)) t``; dark current doubles every 6 degC; counts are
``e / e_per_count + black + N(0, read)``, rounded and clipped to 12 bit.
Each spot is a pixel-integrated Gaussian carrying
``response_j,c * A_core * R_inc,j,c`` counts per second, with ``R_inc`` the
core-averaged Monte Carlo profile (:mod:`.media`) per unit incident power.

Placement errors (unknown to the calibration): true fiber radii differ
from nominal by ``radius_error_mm`` (normal), the spot row on the camera
is shifted by ``spot_shift_px`` and each spot jitters by
``spot_jitter_px``.

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Sec. 5.4 (23 brackets, 2/3 stop,
   suction membrane, cooled camera).
.. [2] EMVA Standard 1288, release 4.0 (linear camera noise model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import erf

from dome_sim.sensor_head.layout import FiberLayout, default_layout, write_calibration_json
from dome_sim.sensor_head.media import FiberProfileTruth, SkinMedia, fiber_averaged_profile, nominal_media

__all__ = ["SensorParams", "SensorHeadSim", "SimHead", "FiberCamera", "HeadTruth", "VacuumState"]


@dataclass(frozen=True)
class SensorParams:
    """Fiber camera sensor: 12-bit, cooled, linear (EMVA 1288 model)."""

    bit_depth: int = 12
    black_level_counts: float = 64.0
    e_per_count: float = 4.0
    read_noise_counts: float = 2.0
    dark_e_per_s_ref: float = 5.0
    dark_ref_temperature_c: float = 25.0
    dark_doubling_c: float = 6.0
    readout_s: float = 0.05

    @property
    def saturation_counts(self) -> float:
        """Largest raw code (ADC full scale)."""
        return float(2**self.bit_depth - 1)

    def dark_e_per_s(self, temperature_c: float) -> float:
        """Dark current per pixel, electrons/s, at the sensor temperature."""
        return self.dark_e_per_s_ref * 2.0 ** (
            (temperature_c - self.dark_ref_temperature_c) / self.dark_doubling_c)

    def as_calibration(self) -> dict:
        """The figures a camera calibration would give."""
        return dict(black_level_counts=self.black_level_counts,
                    saturation_counts=self.saturation_counts, e_per_count=self.e_per_count,
                    read_noise_counts=self.read_noise_counts, bit_depth=self.bit_depth)


@dataclass
class VacuumState:
    """Shared state of the head: vacuum, source, virtual clock."""

    vacuum_kpa: float = 0.0
    setpoint_kpa: float = 5.0
    source_on: bool = False
    clock_s: float = 0.0
    captures: int = 0
    lose_at_capture: int | None = None


@dataclass(frozen=True)
class HeadTruth:
    """Ground truth of a simulated measurement.

    Attributes
    ----------
    media : SkinMedia
        Uncompressed skin coefficients, per channel.
    layout : FiberLayout
        Nominal geometry.
    radius_true_mm : ndarray of shape (N,)
        Actual fiber radii, mm.
    throughput : ndarray of shape (N,)
        Relative fiber throughput.
    response_counts_per_s : ndarray of shape (N, C)
        Spot counts/s per unit collected fraction of the source power.
    spot_rc_px : ndarray of shape (N, 2)
        Actual spot centres, px.
    profile : FiberProfileTruth
        Core-averaged MC profile at the nominal vacuum.
    k_density : float
        Compression factor at the nominal vacuum (1).
    """

    media: SkinMedia
    layout: FiberLayout
    radius_true_mm: np.ndarray
    throughput: np.ndarray
    response_counts_per_s: np.ndarray
    spot_rc_px: np.ndarray
    profile: FiberProfileTruth
    k_density: float


class SimHead:
    """Head-side controls the measurement sequence uses."""

    def __init__(self, state: VacuumState, settle_s: float = 1.5, min_ok_kpa: float = 2.0):
        self._s, self.settle_s, self.min_ok_kpa = state, settle_s, min_ok_kpa

    def set_vacuum(self, kpa: float) -> None:
        """Pump setpoint, kPa below ambient (the firmware's loop in reality)."""
        self._s.setpoint_kpa = float(kpa)

    def lose_vacuum_at_capture(self, n: int | None) -> None:
        """Schedule a membrane leak: vacuum drops to 0 during capture ``n`` (0-based)."""
        self._s.lose_at_capture = n

    @property
    def vacuum_kpa(self) -> float:
        """Present vacuum, kPa."""
        return self._s.vacuum_kpa

    def wait_settled(self, timeout_s: float) -> bool:
        """Run the (abstract) pump until the vacuum settles; False on timeout."""
        if self._s.setpoint_kpa < self.min_ok_kpa or timeout_s < self.settle_s:
            self._s.clock_s += timeout_s
            return False
        self._s.clock_s += self.settle_s
        self._s.vacuum_kpa = self._s.setpoint_kpa
        return True

    def vacuum_ok(self) -> bool:
        """True while the membrane holds."""
        return self._s.vacuum_kpa >= self.min_ok_kpa

    def source_on(self) -> None:
        """Switch the source LED on."""
        self._s.source_on = True

    def source_off(self) -> None:
        """Switch the source LED off."""
        self._s.source_on = False

    @property
    def source_is_on(self) -> bool:
        """Whether the source LED is lit (for tests)."""
        return self._s.source_on


class FiberCamera:
    """The camera at the end of the fiber bundle."""

    def __init__(self, sim: "SensorHeadSim"):
        self._sim = sim
        self.sensor = sim.sensor
        self.shape = (*sim.layout.image_shape_px, 3)

    def capture(self, exposure_s: float, temperature_c: float) -> np.ndarray:
        """One frame, uint16 of shape (rows, cols, 3), raw 12-bit codes."""
        if not 1e-6 <= exposure_s <= 120.0:
            raise ValueError(f"exposure {exposure_s} s outside [1e-6, 120] s")
        s, sim, p = self._sim.state, self._sim, self.sensor
        if s.lose_at_capture is not None and s.captures == s.lose_at_capture:
            s.vacuum_kpa = 0.0  # the membrane lets go during this frame
        s.captures += 1
        s.clock_s += exposure_s + p.readout_s
        signal_e = np.zeros(self.shape)
        if s.source_on:
            signal_e = sim.rate_image(s.vacuum_kpa) * exposure_s * p.e_per_count
        mean_e = signal_e + p.dark_e_per_s(temperature_c) * exposure_s
        if sim.noiseless:
            counts = mean_e / p.e_per_count + p.black_level_counts
        else:
            e = sim.rng.poisson(mean_e)
            counts = e / p.e_per_count + p.black_level_counts + sim.rng.normal(
                0.0, p.read_noise_counts, self.shape)
        return np.clip(np.rint(counts), 0, p.saturation_counts).astype(np.uint16)


class SensorHeadSim:
    """Simulated sensor head on skin, with ground truth.

    Parameters
    ----------
    media : SkinMedia, optional
        Skin under the head (default :func:`nominal_media`, g = 0.9).
    layout : FiberLayout, optional
    rng : int
        Seed for throughput, placement errors and noise.
    n_photons : int
        Monte Carlo photons per channel, at least (the default skin's are
        tabulated at 300 000: :mod:`dome_sim.sensor_head.profile_table`).
    vacuum_nominal_kpa : float
        Vacuum at which the skin has ``media`` (k = 1).
    pressure_coeff_per_kpa : float
        ``k = 1 + c (p - p_nominal)``.
    radius_error_mm, spot_shift_px, spot_jitter_px : float, (float, float), float
        Placement errors unknown to the calibration.
    throughput_spread : float
        Log-normal sigma of fiber throughput.
    led_counts_per_s : tuple of float
        Spot counts/s per unit collected fraction, per channel, for a
        fiber of throughput 1 (LED power times camera responsivity).
    noiseless : bool
        No shot or read noise (quantisation stays).
    mc_seed : int
        Seed of the Monte Carlo (the "skin").
    """

    def __init__(self, media: SkinMedia | None = None, layout: FiberLayout | None = None,
                 rng: int = 0, n_photons: int = 300_000, vacuum_nominal_kpa: float = 5.0,
                 pressure_coeff_per_kpa: float = 0.02, radius_error_mm: float = 0.01,
                 spot_shift_px=(0.0, 0.0), spot_jitter_px: float = 0.0,
                 throughput_spread: float = 0.1, led_counts_per_s=(5.0e9, 5.5e9, 6.5e9),
                 noiseless: bool = False, sensor: SensorParams | None = None,
                 mc_seed: int = 0, cache_dir=None):
        self.media = media if media is not None else nominal_media()
        self.layout = layout if layout is not None else default_layout()
        self.sensor = sensor if sensor is not None else SensorParams()
        self.rng = np.random.default_rng(rng)
        self.noiseless = noiseless
        self.n_photons, self.mc_seed, self.cache_dir = n_photons, mc_seed, cache_dir
        self.vacuum_nominal_kpa, self.pressure_coeff = vacuum_nominal_kpa, pressure_coeff_per_kpa
        n = self.layout.n_fibers
        self.radius_true_mm = np.asarray(self.layout.radius_mm) + radius_error_mm * \
            self.rng.standard_normal(n)
        self.throughput = np.exp(throughput_spread * self.rng.standard_normal(n))
        self.response = self.throughput[:, None] * np.asarray(led_counts_per_s)[None, :]
        self.spot_rc_px = self.layout.spot_rc_px + np.asarray(spot_shift_px) + \
            spot_jitter_px * self.rng.standard_normal((n, 2))
        self.state = VacuumState(setpoint_kpa=vacuum_nominal_kpa)
        self.head = SimHead(self.state)
        self.camera = FiberCamera(self)
        self._profiles: dict[float, FiberProfileTruth] = {}
        self._rates: dict[float, np.ndarray] = {}

    def k_density(self, vacuum_kpa: float) -> float:
        """Compression factor of the skin at a vacuum."""
        return 1.0 + self.pressure_coeff * (vacuum_kpa - self.vacuum_nominal_kpa)

    def profile(self, vacuum_kpa: float) -> FiberProfileTruth:
        """Core-averaged MC profile of the skin at a vacuum (memoised)."""
        k = round(self.k_density(vacuum_kpa), 12)
        if k not in self._profiles:
            self._profiles[k] = fiber_averaged_profile(
                self.media, self.radius_true_mm, 0.5 * self.layout.core_diameter_mm, k,
                self.n_photons, self.mc_seed, self.cache_dir)
        return self._profiles[k]

    def _spot_weights(self, j: int) -> tuple[slice, slice, np.ndarray]:
        """Pixel-integrated unit Gaussian of spot j in its window."""
        rows, cols = self.layout.image_shape_px
        sig = self.layout.spot_sigma_px
        (r0, c0), h = self.spot_rc_px[j], int(np.ceil(6 * sig))
        rs = slice(max(int(r0) - h, 0), min(int(r0) + h + 2, rows))
        cs = slice(max(int(c0) - h, 0), min(int(c0) + h + 2, cols))

        def cdf1(lo, n, mu):
            e = np.arange(lo, lo + n + 1) - 0.5  # pixel edges
            return np.diff(0.5 * erf((e - mu) / (np.sqrt(2.0) * sig)))

        w = np.outer(cdf1(rs.start, rs.stop - rs.start, r0), cdf1(cs.start, cs.stop - cs.start, c0))
        return rs, cs, w

    def rate_image(self, vacuum_kpa: float) -> np.ndarray:
        """Noiseless signal, counts/s, ndarray of shape (rows, cols, C)."""
        k = round(self.k_density(vacuum_kpa), 12)
        if k not in self._rates:
            prof = self.profile(vacuum_kpa)
            img = np.zeros(self.camera.shape)
            flux = self.response * self.layout.core_area_mm2 * prof.reflectance_mm2
            for j in range(self.layout.n_fibers):
                rs, cs, w = self._spot_weights(j)
                img[rs, cs, :] += w[:, :, None] * flux[j]
            self._rates[k] = img
        return self._rates[k]

    def truth(self) -> HeadTruth:
        """Ground truth at the nominal vacuum."""
        return HeadTruth(self.media, self.layout, self.radius_true_mm.copy(),
                         self.throughput.copy(), self.response.copy(), self.spot_rc_px.copy(),
                         self.profile(self.vacuum_nominal_kpa), 1.0)

    def write_calibration(self, path, response_error: float = 0.0, rng: int = 1) -> None:
        """Write the fiber calibration file a daily calibration would produce.

        The response includes the fraction of each spot inside the
        calibration's aperture (as a phantom calibration measures it); the
        radii are the nominal ones and the spot centres those of the
        flat-field before any shift. ``response_error`` adds a relative
        log-normal calibration error.
        """
        frac = np.empty(self.layout.n_fibers)
        rr, cc = np.indices(self.layout.image_shape_px)
        for j in range(self.layout.n_fibers):
            rs, cs, w = self._spot_weights(j)
            d = np.hypot(rr[rs, cs] - self.spot_rc_px[j, 0], cc[rs, cs] - self.spot_rc_px[j, 1])
            frac[j] = w[d <= self.layout.aperture_radius_px].sum()
        err = np.exp(response_error * np.random.default_rng(rng).standard_normal(self.response.shape))
        write_calibration_json(path, self.layout, self.response * frac[:, None] * err,
                               self.sensor.as_calibration(), self.media.eta, "dome_sim.sensor_head")
