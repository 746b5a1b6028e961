"""The simulated sensor head on its references: lens cap, flat, phantoms.

:class:`SimReferenceHead` implements ``dome_calibration.fiber_head.ReferenceHead``
for the *same* head that measures the subject: it is built from a
:class:`~dome_sim.sensor_head.head.SensorHeadSim` and shares its layout,
camera sensor, true fiber radii, throughput (response) and spot centres
(placement errors included). On a phantom the head is a ``SensorHeadSim``
whose media are the phantom's coefficients (g, eta of the phantom), so the
spots come from the independent Monte Carlo (:mod:`dome_sim.photon`,
core-averaged as on skin); a solid phantom does not compress
(``pressure_coeff_per_kpa = 0``). The flat lights every core with the same
collected fraction ``flat_fraction`` of the source. The cap gives dark
frames. Noise, dark current, black level and clipping follow
:class:`~dome_sim.sensor_head.head.FiberCamera`.

The certificates are the phantoms' true coefficients, optionally with a
relative error ``certificate_error`` (log-normal, per coefficient and
channel) as a certificate's uncertainty.
"""

from __future__ import annotations

import numpy as np

from dome_calibration.fiber_head import HeadDesign, PhantomCertificate
from dome_sim.sensor_head.head import SensorHeadSim
from dome_sim.sensor_head.media import SkinMedia
from skin_model.subsurface import scattering_from_albedo

__all__ = ["PHANTOMS", "SimReferenceHead", "phantom_media"]


def _phantom(alpha, sigma_tr, eta=1.38) -> SkinMedia:
    sa, ssp = scattering_from_albedo(np.asarray(alpha, float), np.asarray(sigma_tr, float))
    return SkinMedia(np.asarray(sa, float), np.asarray(ssp, float), 0.0, eta)


# Two silicone phantoms (g = 0), skin-like in sigma_tr but of lower albedo than fair skin
# (fewer scattering events: the Monte Carlo is several times cheaper than on skin).
PHANTOMS = {
    "phantom-a": ((0.45, 0.35, 0.28), (0.70, 1.05, 1.50)),
    "phantom-b": ((0.40, 0.30, 0.22), (0.90, 1.30, 1.80)),
}


def phantom_media(name: str) -> SkinMedia:
    """The true media of a simulated phantom."""
    alpha, st = PHANTOMS[name]
    return _phantom(alpha, st)


class SimReferenceHead:
    """A :class:`SensorHeadSim` on its references (``dome_calibration.fiber_head.ReferenceHead``).

    Parameters
    ----------
    head : SensorHeadSim
        The head used on the subject; its geometry, throughput and spot errors are shared.
    phantoms : dict of name -> SkinMedia, optional
        Default: :data:`PHANTOMS`.
    flat_fraction : float
        Fraction of the source each core collects on the flat reference.
    certificate_error : float
        Relative (log-normal) error of the certified coefficients.
    rng : int
        Seed of this head's frame noise (the subject head's generator is left alone).
    """

    def __init__(self, head: SensorHeadSim, phantoms: dict | None = None, flat_fraction: float = 5.0e-5,
                 certificate_error: float = 0.0, rng: int = 0):
        self.head = head
        self.phantoms = dict(phantoms) if phantoms is not None else {n: phantom_media(n) for n in PHANTOMS}
        self.flat_fraction = float(flat_fraction)
        self.rng = np.random.default_rng([rng, 0x5EF])
        lay, sen = head.layout, head.sensor
        self.design = HeadDesign(
            radius_mm=np.asarray(lay.radius_mm, float), core_diameter_mm=lay.core_diameter_mm,
            image_shape_px=tuple(lay.image_shape_px), spot_rc_px=lay.spot_rc_px,
            spot_sigma_px=lay.spot_sigma_px, aperture_radius_px=lay.aperture_radius_px,
            camera=sen.as_calibration(), channels=("r", "g", "b")[: head.response.shape[1]],
            eta_skin=float(head.media.eta))
        crng = np.random.default_rng([rng, 0xCE47])
        self._certs = {}
        for name, m in self.phantoms.items():
            e = np.exp(certificate_error * crng.standard_normal((2, np.asarray(m.sigma_a).size)))
            self._certs[name] = PhantomCertificate(name, np.asarray(m.sigma_a) * e[0],
                                                   np.asarray(m.sigma_s_prime) * e[1], m.g, m.eta)
        self._on_phantom: dict[str, SensorHeadSim] = {}
        self._rate: np.ndarray | None = None
        self.where = "cap"
        self.captures = 0

    # -- the head on a phantom: the same head, other media ----------------------------------
    def on_phantom(self, name: str) -> SensorHeadSim:
        """The subject head's twin whose media are phantom ``name`` (memoised)."""
        if name not in self._on_phantom:
            h = self.head
            sim = SensorHeadSim(media=self.phantoms[name], layout=h.layout, sensor=h.sensor,
                                n_photons=h.n_photons, mc_seed=h.mc_seed, cache_dir=h.cache_dir,
                                vacuum_nominal_kpa=h.vacuum_nominal_kpa, pressure_coeff_per_kpa=0.0,
                                noiseless=h.noiseless)
            sim.radius_true_mm = h.radius_true_mm.copy()
            sim.throughput = h.throughput.copy()
            sim.response = h.response.copy()
            sim.spot_rc_px = h.spot_rc_px.copy()
            self._on_phantom[name] = sim
        return self._on_phantom[name]

    def _flat_rate(self) -> np.ndarray:
        h = self.head
        img = np.zeros(h.camera.shape)
        for j in range(h.layout.n_fibers):
            rs, cs, w = h._spot_weights(j)
            img[rs, cs, :] += w[:, :, None] * (h.response[j] * self.flat_fraction)
        return img

    # -- ReferenceHead ------------------------------------------------------------------------
    def cap(self) -> None:
        self.where, self._rate = "cap", None

    def place(self, reference: str) -> None:
        if reference == "flat":
            self._rate = self._flat_rate()
        elif reference in self.phantoms:
            ph = self.on_phantom(reference)
            self._rate = ph.rate_image(ph.vacuum_nominal_kpa)
        else:
            raise ValueError(f"unknown reference {reference!r}; known: flat, {', '.join(self.phantoms)}")
        self.where = reference

    def certificate(self, phantom: str) -> PhantomCertificate:
        return self._certs[phantom]

    def capture(self, exposure_s: float, temperature_c: float) -> np.ndarray:
        if not 1e-6 <= exposure_s <= 120.0:
            raise ValueError(f"exposure {exposure_s} s outside [1e-6, 120] s")
        p, shape = self.head.sensor, self.head.camera.shape
        self.captures += 1
        signal_e = 0.0 if self._rate is None else self._rate * exposure_s * p.e_per_count
        mean_e = signal_e + np.full(shape, p.dark_e_per_s(temperature_c) * exposure_s)
        if self.head.noiseless:
            counts = mean_e / p.e_per_count + p.black_level_counts
        else:
            counts = self.rng.poisson(mean_e) / p.e_per_count + p.black_level_counts + \
                self.rng.normal(0.0, p.read_noise_counts, shape)
        return np.clip(np.rint(counts), 0, p.saturation_counts).astype(np.uint16)

    # -- truth --------------------------------------------------------------------------------
    def truth(self) -> dict:
        """What the calibration should find: response with the aperture fraction, radii, spots."""
        h = self.head
        rr, cc = np.indices(h.layout.image_shape_px)
        frac = np.empty(h.layout.n_fibers)
        for j in range(h.layout.n_fibers):
            rs, cs, w = h._spot_weights(j)
            d = np.hypot(rr[rs, cs] - h.spot_rc_px[j, 0], cc[rs, cs] - h.spot_rc_px[j, 1])
            frac[j] = w[d <= h.layout.aperture_radius_px].sum()
        return {"response_counts_per_s": h.response * frac[:, None], "radius_mm": h.radius_true_mm.copy(),
                "spot_rc_px": h.spot_rc_px.copy(), "throughput": h.throughput.copy(),
                "black_level_counts": h.sensor.black_level_counts,
                "read_noise_counts": h.sensor.read_noise_counts,
                "dark_doubling_c": h.sensor.dark_doubling_c}
