"""``dome bench brdf --against REV``: an earlier commit's fitter timed beside today's, in the same run.

The machine the benches run on is shared and its load changes from minute to
minute, so a figure measured last week says little about a regression.  Here
REV's ``skin_model`` is extracted from git (``git archive``) into a temporary
folder and each tree's ``fit_brdf`` runs in its own fresh process
(:mod:`skin_model.bench.fit_timer`) on the same saved inputs, the two
alternating for ``rounds`` rounds; the ratio of their medians is reported, in
wall time (what a user waits) and in CPU time (all threads; what the load
disturbs least).  Against ``HEAD`` with an unchanged fitter the ratio is 1 up
to the machine's noise.
"""

from __future__ import annotations

import io
import json
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

import numpy as np

PACKAGE = "processing/src/skin_model"
TIMER = Path(__file__).with_name("fit_timer.py")
TODAY_SRC = Path(__file__).resolve().parents[2]   # the folder holding today's skin_model


def _git(*args, cwd) -> str:
    done = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"git {' '.join(args)} failed in {cwd}: {done.stderr.strip()}; "
                           "--against needs a git checkout of facedome that has that revision "
                           "(a shallow clone may lack it: git fetch --unshallow)")
    return done.stdout.strip()


def extract(rev: str, into: Path) -> tuple[str, Path]:
    """REV's ``skin_model`` under ``into``; returns ``(commit, folder holding skin_model)``."""
    root = _git("rev-parse", "--show-toplevel", cwd=TODAY_SRC)
    commit = _git("rev-parse", "--verify", f"{rev}^{{commit}}", cwd=root)
    archive = subprocess.run(["git", "archive", "--format=tar", commit, PACKAGE], cwd=root, capture_output=True)
    if archive.returncode != 0:
        raise RuntimeError(f"git archive {commit} {PACKAGE} failed: {archive.stderr.decode().strip()}")
    with tarfile.open(fileobj=io.BytesIO(archive.stdout)) as tar:
        tar.extractall(into, filter="data")
    return commit, into / Path(PACKAGE).parent


def _time_tree(src: Path, inputs: Path, reps: int) -> dict:
    done = subprocess.run([sys.executable, str(TIMER), str(src), str(inputs), str(reps)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"timing the fitter of {src} failed (exit {done.returncode}):\n{done.stderr[-2000:]}")
    out = json.loads(done.stdout.strip().splitlines()[-1])
    if not Path(out["package"]).resolve().is_relative_to(src.resolve()):
        raise RuntimeError(f"the child imported skin_model from {out['package']}, not from {src}")
    return out


def paired(rev: str, data, eta: float, rounds: int = 3, reps: int = 3) -> dict:
    """Time REV's and today's ``fit_brdf`` on ``data`` (``n, wi, wo, fs``), alternating; figures as a dict."""
    if rounds < 1 or reps < 1:
        raise ValueError(f"rounds and reps must be at least 1, got {rounds}, {reps}")
    with tempfile.TemporaryDirectory(prefix="dome-bench-against-") as tmp:
        tmp = Path(tmp)
        commit, rev_src = extract(rev, tmp / "rev")
        inputs = tmp / "inputs.npz"
        np.savez(inputs, n=data.n, wi=data.wi, wo=data.wo, fs=data.fs, eta=eta)
        runs = {"rev": [], "today": []}
        for r in range(rounds):   # alternate, and swap who goes first each round
            order = ("rev", "today") if r % 2 == 0 else ("today", "rev")
            for who in order:
                runs[who].append(_time_tree(rev_src if who == "rev" else TODAY_SRC, inputs, reps))
    n_lt = len(data.fs)

    def median(who, key):
        return float(np.median([t for run in runs[who] for t in run[key]]))

    rho_rev, rho_today = (np.asarray(runs[w][-1]["rho_s"], float) for w in ("rev", "today"))
    both = np.isfinite(rho_rev) & np.isfinite(rho_today) & (rho_today != 0)
    return {
        "rev": rev, "commit": commit, "rounds": rounds, "reps": reps,
        "lumitexels_per_s_rev": n_lt / median("rev", "wall_s"),
        "lumitexels_per_s_today": n_lt / median("today", "wall_s"),
        "speedup_vs_rev": median("rev", "wall_s") / median("today", "wall_s"),
        "speedup_vs_rev_cpu": median("rev", "cpu_s") / median("today", "cpu_s"),
        "rho_s_max_rel_diff": float(np.max(np.abs(rho_rev[both] / rho_today[both] - 1.0), initial=0.0)),
        "rho_s_fitted_rev": int(np.isfinite(rho_rev).sum()),
        "rho_s_fitted_today": int(np.isfinite(rho_today).sum()),
    }
