"""A few processing rows of the trade study, for paired runs of two checkouts.

    uv run --frozen python bench/tradeoff_rows.py OUT_FOLDER

Runs ``dome bench tradeoff``'s processing part (:func:`dome_sim.tradeoff.process_run.run_setting`) on
its full grids for four settings only (default, the fast and accurate presets, no refit pass), after
the same warm-up, and prints one JSON line with which ``skin_model`` ran and each row's times and
errors.  Run it in two checkouts side by side to pair them (docs/accuracy-speed.md).
"""

import json
import sys
from dataclasses import replace
from pathlib import Path

import skin_model
from dome_sim.tradeoff.bench import GRID
from dome_sim.tradeoff.process_run import run_setting
from dome_sim.tradeoff.subject import make_subject
from skin_model.pipeline.presets import DEFAULT, PRESETS

ROWS = (("default", DEFAULT), ("preset fast", PRESETS["fast"]), ("preset accurate", PRESETS["accurate"]),
        ("no refit pass", replace(DEFAULT, specular_normals="mesh")))


def main(folder: Path) -> dict:
    grids = GRID["full"]
    reference = make_subject(*grids["dense"])
    warm = make_subject(*grids["warm"])
    for _, p in ROWS:
        run_setting(warm, warm, p, folder / "warm")                # compile every kernel path once
    sub = make_subject(*grids["default"])
    rows = {}
    for name, p in ROWS:
        r = run_setting(sub, reference, p, folder / "run")
        rows[name] = {k: r[k] for k in ("vertices", "samples_median", "process_s", "process_cpu_s", "errors",
                                        "seconds")}
    return {"skin_model": skin_model.__file__, "rows": rows}


if __name__ == "__main__":
    print(json.dumps(main(Path(sys.argv[1]))))
