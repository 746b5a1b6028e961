"""Time one tree's ``fit_brdf`` on saved inputs: the child process of ``dome bench brdf --against``.

Run as ``python fit_timer.py SRC INPUTS.npz REPS``: ``SRC`` (a folder holding a
``skin_model`` package, today's or an earlier commit's) goes first on
``sys.path``, so ``import skin_model`` is that tree's.  One warm-up call
(numba compilation or its cache), then ``REPS`` timed calls of
``fit_brdf(n, wi, wo, fs, eta=eta)`` on the inputs.  Prints one JSON line: the
wall and CPU seconds of each call, the package file imported, and the fitted
``rho_s`` and ``m`` (so the caller can check both trees fitted the same).
"""

import json
import sys
import time


def main(argv) -> None:
    src, inputs, reps = argv[1], argv[2], int(argv[3])
    sys.path[0] = src  # instead of this file's folder: the tree under test, ahead of the installed one
    import numpy as np
    import skin_model
    from skin_model.fit import fit_brdf

    d = np.load(inputs)
    eta = float(d["eta"])
    fit_brdf(d["n"][:4], d["wi"][:4], d["wo"][:4], d["fs"][:4], eta=eta)  # warm-up: compile / load cache
    wall, cpu = [], []
    for _ in range(reps):
        w0, c0 = time.perf_counter(), time.process_time()
        fit = fit_brdf(d["n"], d["wi"], d["wo"], d["fs"], eta=eta)
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
    print(json.dumps({"package": skin_model.__file__, "wall_s": wall, "cpu_s": cpu,
                      "rho_s": np.asarray(fit.rho_s).tolist(), "m": np.asarray(fit.m).tolist()}))


if __name__ == "__main__":
    main(sys.argv)
