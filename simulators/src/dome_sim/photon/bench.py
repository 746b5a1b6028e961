"""Cost of the photon transport: ``python -m dome_sim.photon.bench``.

Traces skin-like media (Weyrich 2006 sigma_tr_avg, green channel, albedo
0.42) with isotropic and forward (g = 0.9) scattering, bypassing the
cache, and prints seconds per million photons and per million scattering
events on this machine's threads.

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Sec. 5.4 (sigma_tr_avg).
"""

from __future__ import annotations

import argparse

import numba

from dome_sim.photon.transport import simulate_pencil_beam

# sigma_a, sigma_s' of skin at sigma_tr = 0.9791 mm^-1 and alpha_avg = 0.42
# (skin_model.scattering_from_albedo), mm^-1.
SKIN_GREEN = (0.11304, 2.71385)


def main(argv: list[str] | None = None) -> None:
    """Print the cost per million photons for g = 0 and g = 0.9."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photons", type=int, default=1_000_000, help="photons per medium")
    args = ap.parse_args(argv)
    sigma_a, sigma_s_prime = SKIN_GREEN
    simulate_pencil_beam(sigma_a, sigma_s_prime, n_photons=64, use_cache=False)  # compile
    print(f"threads: {numba.get_num_threads()}")
    for g in (0.0, 0.9):
        n = args.photons if g == 0.0 else max(args.photons // 10, 64)
        sigma_s = sigma_s_prime / (1 - g)
        p = simulate_pencil_beam(sigma_a, sigma_s, g=g, n_photons=n, use_cache=False)
        print(
            f"g={g:.1f}: {p.seconds / n * 1e6:7.2f} s per million photons "
            f"({p.events_per_photon:7.1f} events/photon, "
            f"{p.seconds / (n * p.events_per_photon) * 1e6 * 1e3:6.1f} ms per million events), "
            f"R_diffuse={p.diffuse:.4f}, balance={p.energy_balance:.6f}"
        )


if __name__ == "__main__":
    main()
