"""``dome bench tradeoff``: time against parameter error for every knob of the presets.

On the simulated subject of :mod:`dome_sim.tradeoff.subject` (known truth),
each knob of :class:`skin_model.pipeline.presets.Preset` is moved alone
from the default, and the three presets are run whole
(:func:`dome_sim.tradeoff.process_run.run_setting`): LEDs (150/75/38),
exposures (two, or one short or one long), HDR weights, lumitexel density
(head grid), the fits' coarse grid and albedo iterations, Blinn-Phong on or
off, the specular refit pass, Nehab's position refinement.  Every setting
is timed after a warm-up run that compiles the numba kernels, so the times
are steady-state; ``time_s`` is the capture (frames at the rig's 12 Hz,
modelled) plus ``process_s`` (measured wall time of the HDR merge and every
fit stage).

The fiber sensor's rows come from :mod:`dome_sim.sensor_head.bracket_study`
on Table 1's sites: full, adaptive and sparse bracketing (sequence time on
the head's virtual clock, sigma_tr change against the full 23 brackets,
both profile models), the sparse plan at the fast preset's budget too, and
the two profile models (fit time, sigma_tr error against the Monte Carlo
truth).

The Pareto front is computed over ``cost_s`` (the capture plus the
processing's *CPU* seconds: on the shared 2-core machine the wall time of
the same setting moves by tens of percent with the other users' load, the
CPU time much less; both are in the table) against the *parameter
error*, the mean of the median relative errors of albedo, rho_s and m; a
second mask marks the settings no other beats in time and every error
(albedo, rho_s, m, normal angle) at once.  ``--out DIR`` writes
``tradeoff.json``, ``tradeoff.svg`` and ``tradeoff.md`` (the tables of
docs/accuracy-speed.md).
"""

from __future__ import annotations

import json
import platform
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from skin_model.bench.pareto import front_svg, pareto_front
from skin_model.pipeline.presets import DEFAULT, PRESETS, PROFILE_MODELS

GRID = {"full": {"default": (45, 57), "coarse": (32, 41), "dense": (63, 81), "warm": (24, 31)},
        "quick": {"default": (32, 41), "coarse": (24, 31), "dense": (45, 57), "warm": (16, 21)}}
DETERMINED_REL_STD = 0.10
FIBER_SITES = {"full": "SITE_TYPES of dome_sim.sensor_head.bracket_study", "quick": (("forehead", 1), ("cheek", 0))}


def add_arguments(parser) -> None:
    parser.add_argument("--quick", action="store_true",
                        help="tiny meshes and two fiber sites (about a minute): a smoke run, not the figures")
    parser.add_argument("--out", type=Path, default=None,
                        help="folder for tradeoff.json, tradeoff.svg and tradeoff.md")
    parser.add_argument("--parts", default="processing,fiber,render",
                        help="comma-separated parts to run: processing, fiber, render (default all three)")


def settings_list() -> list[tuple[str, object, str]]:
    """(name, preset, grid key) of every setting: one knob moved at a time, then the presets whole."""
    d = DEFAULT
    rows = [("default", d, "default"),
            ("leds=75", replace(d, leds=75), "default"), ("leds=38", replace(d, leds=38), "default"),
            ("1 exposure 24 ms", replace(d, exposures_us=(24000,)), "default"),
            ("1 exposure 4 ms", replace(d, exposures_us=(4000,)), "default"),
            ("hdr min-variance", replace(d, hdr_weights="min_variance"), "default"),
            ("density coarse", d, "coarse"), ("density dense", d, "dense"),
            ("grid=4", replace(d, brdf_grid=4), "default"), ("grid=12", replace(d, brdf_grid=12), "default"),
            ("albedo iter=0", replace(d, albedo_refine=0), "default"),
            ("albedo iter=2", replace(d, albedo_refine=2), "default"),
            ("no Blinn-Phong", replace(d, blinn_phong=False), "default"),
            ("no refit pass", replace(d, specular_normals="mesh"), "default"),
            ("no position refine", replace(d, refine_positions=False), "default"),
            ("preset fast", PRESETS["fast"], "default"), ("preset accurate", PRESETS["accurate"], "default"),
            ("default (again)", d, "default")]                      # the run-to-run spread of the times
    return rows


def parameter_error(errors: dict) -> float:
    """The front's error: mean of the median relative errors of albedo, rho_s and m."""
    return float(np.mean([errors["albedo"], errors["rho_s"], errors["m"]]))


def run_processing(scale: str, folder: Path, say) -> list[dict]:
    from dome_sim.tradeoff.process_run import run_setting      # the simulated subject: imported when run
    from dome_sim.tradeoff.subject import make_subject

    grids = GRID[scale]
    reference = make_subject(*grids["dense"])
    warm = make_subject(*grids["warm"])
    t = time.perf_counter()
    for p in (DEFAULT, PRESETS["fast"], PRESETS["accurate"], replace(DEFAULT, brdf_grid=12)):
        run_setting(warm, warm, p, folder / "warm")                   # compile every kernel path once
    say(f"warm-up (numba compilation) {time.perf_counter() - t:.1f} s")
    rows = []
    for name, p, grid in settings_list():
        sub = make_subject(*grids[grid])
        r = run_setting(sub, reference, p, folder / "run")
        r.update(name=name, preset=p.as_dict(), grid=list(grids[grid]),
                 time_s=r["capture_s"] + r["process_s"], cost_s=r["capture_s"] + r["process_cpu_s"],
                 parameter_error=parameter_error(r["errors"]))
        e = r["errors"]
        say(f"  {name:<20} V={r['vertices']:>6} process {r['process_s']:7.2f} s ({r['process_cpu_s']:6.2f} CPU s) "
            f"albedo {e['albedo']:.4f} rho_s {e['rho_s']:.4f} m {e['m']:.4f} normal {e['normal_deg']:.2f} deg  "
            f"lobe {e['lobe_ts']:.3f}")
        rows.append(r)
    t_ = [r["cost_s"] for r in rows]          # CPU, not wall: the shared machine's load moves the wall time
    front = pareto_front(t_, [r["parameter_error"] for r in rows])
    front_all = pareto_front(t_, [[r["errors"][k] for k in ("albedo", "rho_s", "m", "normal_deg")] for r in rows])
    for r, f, fa in zip(rows, front, front_all):
        r["on_front"], r["on_front_all_errors"] = bool(f), bool(fa)
    return rows


def run_fiber(scale: str, folder: Path, say) -> dict:
    from dome_sim.sensor_head.bracket_study import SITE_TYPES, change, measure_plans

    fast_budget = PRESETS["fast"].fiber_budget_s
    sites = []
    for site, subject in (SITE_TYPES if scale == "full" else FIBER_SITES["quick"]):
        runs = measure_plans(site, subject, folder)
        runs["sparse_fast"] = measure_plans(site, subject, folder, plans=("sparse",),
                                            budget_s=fast_budget)["sparse"]
        full_rel_std = runs["full"]["sigma_tr_std"]["pbd"] / runs["full"]["sigma_tr"]["pbd"]
        row = {"site": site, "subject": subject, "truth_sigma_tr": runs["full"]["truth_sigma_tr"].tolist(),
               # a channel whose full-ladder PBD fit has a standard error over DETERMINED_REL_STD is not
               # measured by the full ladder either: a change against it says nothing about a plan
               "determined": (full_rel_std < DETERMINED_REL_STD).tolist(), "full_rel_std_pbd": full_rel_std.tolist()}
        for plan, r in runs.items():
            row[plan] = {"sequence_s": r["sequence_s"], "brackets": r["brackets"],
                         "exposures_s": r["exposures_s"], "fit_s": r["fit_s"],
                         "sigma_tr": {m: v.tolist() for m, v in r["sigma_tr"].items()},
                         "change_vs_full": {m: change(runs, plan, m).tolist() for m in ("pbd", "dipole")},
                         "error_vs_truth": {m: (v / r["truth_sigma_tr"] - 1).tolist()
                                            for m, v in r["sigma_tr"].items()}}
        say(f"  fiber {site} {subject}: " + "; ".join(
            f"{p} {row[p]['brackets']} br {row[p]['sequence_s']:.1f} s max|d PBD| "
            f"{100 * np.max(np.abs(row[p]['change_vs_full']['pbd'])):.2f}%"
            for p in ("full", "adaptive", "sparse", "sparse_fast", "full_repeat")))
        sites.append(row)
    plans = {}
    for p in ("full", "adaptive", "sparse", "sparse_fast", "full_repeat"):
        det = [np.abs(np.asarray(s[p]["change_vs_full"]["pbd"]))[np.asarray(s["determined"])] for s in sites]
        plans[p] = {"sequence_s_mean": float(np.mean([s[p]["sequence_s"] for s in sites])),
                    "max_abs_change_pbd_determined": float(np.max(np.concatenate(det))),
                    "sequence_s_max": float(np.max([s[p]["sequence_s"] for s in sites])),
                    "brackets_mean": float(np.mean([s[p]["brackets"] for s in sites])),
                    "max_abs_change_pbd": float(np.max([np.abs(s[p]["change_vs_full"]["pbd"]) for s in sites])),
                    "max_abs_change_dipole": float(np.max([np.abs(s[p]["change_vs_full"]["dipole"])
                                                           for s in sites]))}
    models = {m: {"fit_s_median": float(np.median([s[p]["fit_s"][m] for s in sites for p in ("full", "sparse")])),
                  "median_abs_error_vs_truth": float(np.median([np.abs(s["full"]["error_vs_truth"][m])
                                                                for s in sites]))}
              for m in PROFILE_MODELS}
    return {"sites": sites, "plans": plans, "profile_models": models, "fast_budget_s": fast_budget,
            "undetermined_channels": [f"{s['site']} {s['subject']} {'rgb'[c]}" for s in sites
                                      for c in range(3) if not s["determined"][c]]}


def run_render(say) -> dict:
    """``dome bench render`` with its defaults (1024^2, 1/4/16/32/64/256 samples) and the front of its rows."""
    import argparse

    from skin_model.bench import render

    parser = argparse.ArgumentParser()
    render.add_arguments(parser)
    result = render.run(parser.parse_args([]))
    rows = [r for r in result["rows"] if r["samples"] != max(x["samples"] for x in result["rows"])]
    front = pareto_front([r["seconds"] for r in rows], [r["rel_rms_vs_reference"] for r in rows])
    for r, f in zip(rows, front):
        r["on_front"] = bool(f)
    say("  render: " + "; ".join(f"{r['samples']} samples {r['seconds']:.2f} s "
                                 f"{100 * r['rel_rms_vs_reference']:.2f}%" for r in rows))
    return {**result, "front_rows": rows}


def preset_totals(rows: list[dict], fiber: dict | None) -> dict:
    """End to end per preset: capture + three fiber sites + processing (with the measured fiber figures)."""
    by_name = {r["name"]: r for r in rows}
    out = {}
    for name, key, plan in (("default", "default", "full"), ("fast", "preset fast", "sparse_fast"),
                            ("accurate", "preset accurate", "full")):
        r = by_name[key]
        fiber_s = 3 * fiber["plans"][plan]["sequence_s_mean"] if fiber else float("nan")
        fit_s = 3 * fiber["profile_models"][PRESETS[name].profile_model]["fit_s_median"] if fiber else 0.0
        out[name] = {"capture_s": r["capture_s"], "fiber_s": fiber_s, "process_s": r["process_s"] + fit_s,
                     "end_to_end_s": r["capture_s"] + fiber_s + r["process_s"] + fit_s,
                     "parameter_error": r["parameter_error"], "errors": r["errors"],
                     "fiber_max_abs_change_pbd": (fiber["plans"][plan]["max_abs_change_pbd_determined"]
                                                  if fiber else None)}
    out["accurate_over_fast"] = out["accurate"]["end_to_end_s"] / out["fast"]["end_to_end_s"]
    return out


def markdown(rows: list[dict], fiber: dict | None, totals: dict, rendered: dict | None = None) -> str:
    lines = []
    if rendered:
        ref = max(r["samples"] for r in rendered["rows"])
        lines += [f"| render samples | 1024^2 render s | image error vs {ref} samples | front |", "|---|---|---|---|",
                  f"| none (no subsurface) | {rendered['no_subsurface_s']:.2f} | - | |"]
        for r in rendered["front_rows"]:
            lines.append(f"| {r['samples']} | {r['seconds']:.2f} | {100 * r['rel_rms_vs_reference']:.2f}% | "
                         f"{'**yes**' if r['on_front'] else ''} |")
        lines.append("")
    if not rows:
        return "\n".join(lines) + "\n"
    lines += ["| setting | vertices | median samples | capture s | process s | process CPU s | albedo | rho_s | m | "
             "normal deg | lobe TS | lobe BP | param error | front | front (all errors) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        e = r["errors"]
        bp = f"{e['lobe_bp']:.3f}" if "lobe_bp" in e else "-"
        lines.append(f"| {r['name']} | {r['vertices']} | {r['samples_median']:.0f} | {r['capture_s']:.1f} | "
                     f"{r['process_s']:.2f} | {r['process_cpu_s']:.2f} | {e['albedo']:.4f} | {e['rho_s']:.4f} | "
                     f"{e['m']:.4f} | {e['normal_deg']:.2f} | {e['lobe_ts']:.3f} | {bp} | {r['parameter_error']:.4f} | "
                     f"{'**yes**' if r['on_front'] else ''} | {'yes' if r['on_front_all_errors'] else ''} |")
    if fiber:
        lines += ["", "| site | subject | true sigma_tr r/g/b | full fit rel. std PBD | plan | brackets | "
                  "sequence s | d sigma_tr PBD r/g/b vs full | d sigma_tr dipole r/g/b |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for st in fiber["sites"]:
            for p in ("adaptive", "sparse", "sparse_fast", "full_repeat"):
                v = st[p]

                def pct(xs, fmt="+.2f"):
                    return "/".join(f"{100 * x:{fmt}}%" for x in xs)

                lines.append(f"| {st['site']} | {st['subject']} | {'/'.join(f'{x:.2f}' for x in st['truth_sigma_tr'])}"
                             f" | {pct(st['full_rel_std_pbd'], '.1f')} | {p} | {v['brackets']} | "
                             f"{v['sequence_s']:.1f} | {pct(v['change_vs_full']['pbd'])} | "
                             f"{pct(v['change_vs_full']['dipole'])} |")
        lines += ["", "| fiber plan | brackets (mean) | sequence s (mean / max) | max abs d sigma_tr PBD, determined "
                  "channels | same, all channels | max abs d sigma_tr dipole |", "|---|---|---|---|---|---|"]
        for p, v in fiber["plans"].items():
            label = {"sparse_fast": f"sparse, {fiber['fast_budget_s']:g} s budget",
                     "full_repeat": "full, other camera noise"}.get(p, p)
            lines.append(f"| {label} | {v['brackets_mean']:.1f} | {v['sequence_s_mean']:.1f} / "
                         f"{v['sequence_s_max']:.1f} | {100 * v['max_abs_change_pbd_determined']:.2f}% | "
                         f"{100 * v['max_abs_change_pbd']:.2f}% | "
                         f"{100 * v['max_abs_change_dipole']:.2f}% |")
        lines.append(f"\nnot determined by the full ladder (PBD fit rel. std >= {100 * DETERMINED_REL_STD:.0f}%): "
                     + (", ".join(fiber["undetermined_channels"]) or "none"))
        lines += ["", "| profile model | fit s (median) | median abs sigma_tr error vs Monte Carlo truth |",
                  "|---|---|---|"]
        for m, v in fiber["profile_models"].items():
            lines.append(f"| {m} | {v['fit_s_median']:.2f} | {100 * v['median_abs_error_vs_truth']:.2f}% |")
    lines += ["", "| preset | capture s | fiber s (3 sites) | process s | end to end s | param error | "
              "max abs d sigma_tr PBD (determined) |", "|---|---|---|---|---|---|---|"]
    for name in ("fast", "default", "accurate"):
        v = totals[name]
        d = "-" if v["fiber_max_abs_change_pbd"] is None else f"{100 * v['fiber_max_abs_change_pbd']:.2f}%"
        lines.append(f"| {name} | {v['capture_s']:.1f} | {v['fiber_s']:.1f} | {v['process_s']:.2f} | "
                     f"{v['end_to_end_s']:.1f} | {v['parameter_error']:.4f} | {d} |")
    lines.append(f"\naccurate / fast end to end: {totals['accurate_over_fast']:.1f}x")
    return "\n".join(lines) + "\n"


def run(args) -> dict:
    out = sys.stderr if getattr(args, "json", False) else sys.stdout

    def say(text):
        print(text, file=out, flush=True)

    scale = "quick" if args.quick else "full"
    parts = {p.strip() for p in str(args.parts).split(",") if p.strip()}
    if not parts or parts - {"processing", "fiber", "render"}:
        raise ValueError(f"--parts {args.parts}: choose among processing, fiber, render")
    t0 = time.perf_counter()
    rows, fiber, rendered = [], None, None
    with tempfile.TemporaryDirectory() as tmp:
        if "processing" in parts:
            say(f"trade study ({scale}): processing settings on the simulated head, grids {GRID[scale]}")
            rows = run_processing(scale, Path(tmp), say)
        if "fiber" in parts:
            say("fiber sensor: full, adaptive, sparse and repeated 23 brackets on simulated sites")
            fiber = run_fiber(scale, Path(tmp), say)
    if "render" in parts:
        say("render: dome bench render's face at its sample counts")
        rendered = run_render(say)
    totals = preset_totals(rows, fiber) if rows else {}
    result = {"scale": scale, "grids": GRID[scale], "settings": rows, "fiber": fiber, "presets": totals,
              "render": rendered, "wall_s": time.perf_counter() - t0,
              "machine": platform.processor() or platform.machine()}
    table = markdown(rows, fiber, totals, rendered)
    say(table)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "tradeoff.json").write_text(json.dumps(result, indent=1))
        (args.out / "tradeoff.md").write_text(table)
    if args.out is not None and rows:
        (args.out / "tradeoff.svg").write_text(front_svg(
            [r["name"] for r in rows], [r["cost_s"] for r in rows], [r["parameter_error"] for r in rows],
            [r["on_front"] for r in rows], "Trade study: time against parameter error (front in red)",
            "capture s (12 Hz) + processing CPU s (log)", "mean median rel. error of albedo, rho_s, m (log)"))
        say(f"wrote {args.out}/tradeoff.json, tradeoff.md, tradeoff.svg")
    say(f"total {result['wall_s']:.0f} s")
    return result
