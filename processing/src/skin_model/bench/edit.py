"""``dome bench edit``: skin texture transfer on a 2048 x 2048 albedo map.

Two synthetic albedo maps (smooth colour variation; few or many freckles of
about 2 px) stand in for two subjects' maps at the paper's map size.  The
transfer (Weyrich 2006, Sec. 8: 7 levels x 4 orientations, 256-bin
histograms, from the source albedo plus noise) is timed against its own
irreducible part measured in the same run: one steerable-pyramid round trip
(build and reconstruct) of one channel, which the transfer must repeat at
least ``3 x (iterations + 1)`` times.  The issue's budget is 30 s for a
2048 x 2048 map.  The histogram distance to the target before and after is
reported beside the time, so speed and result are read together.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.ndimage import gaussian_filter

BUDGET_S = 30.0


def add_arguments(parser) -> None:
    parser.add_argument("--size", type=int, default=2048, help="map side in texels (default 2048)")
    parser.add_argument("--iterations", type=int, default=5, help="matching iterations (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="random seed")


def synthetic_albedo(n: int, freckle_density: float, seed: int) -> np.ndarray:
    """A skin-like (n, n, 3) albedo map with dark freckles; float32."""
    g = np.random.default_rng(seed)
    low = np.stack([gaussian_filter(g.standard_normal((n, n)).astype(np.float32), n / 128)
                    for _ in range(3)], -1) * 4
    spots = np.clip(gaussian_filter((g.random((n, n)) < freckle_density).astype(np.float32), 2)
                    * 12, 0, 1)
    base = np.array([0.62, 0.45, 0.36], np.float32) * (1 + 0.1 * low)
    return (base * (1 - np.array([0.35, 0.45, 0.5], np.float32) * spots[..., None])).astype(
        np.float32)


def run(args) -> dict:
    from skin_model.edit import steerable_pyramid as sp
    from skin_model.edit.texture_transfer import N_LEVELS, transfer_texture

    src = synthetic_albedo(args.size, 0.0003, args.seed)
    tgt = synthetic_albedo(args.size, 0.004, args.seed + 1)
    warm = synthetic_albedo(256, 0.001, 0)
    transfer_texture(warm, warm, iterations=1)                 # numba compile and FFT plans
    channel = src[..., 0]
    t0 = time.perf_counter()
    sp.reconstruct(sp.build(channel, N_LEVELS))
    roundtrip_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = transfer_texture(src, tgt, iterations=args.iterations,
                           rng=np.random.default_rng(args.seed))
    transfer_s = time.perf_counter() - t0
    result = {"size": args.size, "iterations": args.iterations, "transfer_s": transfer_s,
              "pyramid_roundtrip_s": roundtrip_s,
              "ratio_vs_pyramid_roundtrip": transfer_s / roundtrip_s,
              "budget_s": BUDGET_S, "within_budget": transfer_s < BUDGET_S,
              "distance_before": out.distance_before, "distance_after": out.distance_after}
    print(f"texture transfer {args.size}^2, {args.iterations} iterations: {transfer_s:.1f} s "
          f"({transfer_s / roundtrip_s:.1f} pyramid round trips of {roundtrip_s:.2f} s; "
          f"budget {BUDGET_S:.0f} s); histogram distance {out.distance_before:.4f} -> "
          f"{out.distance_after:.4f}")
    return result
