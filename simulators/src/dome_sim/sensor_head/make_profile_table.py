"""Build the tabulated unit-scale skin profiles of :mod:`dome_sim.sensor_head.profile_table`.

    python3 -m uv run --frozen python -m dome_sim.sensor_head.make_profile_table --photons 300000

The head's default skin (``media.nominal_media`` at g = 0.9) gives the three
reduced albedos traced; the table is written where ``unit_profile`` reads it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from dome_sim.sensor_head.media import SKIN_G, nominal_media
from dome_sim.sensor_head.profile_table import TABLE_PATH, build_table, reduced_albedo


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photons", type=int, default=300_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=TABLE_PATH)
    args = ap.parse_args(argv)
    m = nominal_media(g=SKIN_G)
    alphas = [reduced_albedo(a, s) for a, s in zip(m.sigma_a, m.sigma_s_prime)]
    build_table(alphas, m.g, m.eta, args.photons, args.seed, args.out)
    print(f"wrote {args.out}: alpha' = {alphas}, g = {m.g}, {args.photons} photons")


if __name__ == "__main__":
    main()
