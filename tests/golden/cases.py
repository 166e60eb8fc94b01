"""The behaviour-preservation cases of the layered redesign (issue 13): command lines whose numbers
must not change when code moves.

Each case is a ``diffsph`` command line. ``record.py`` runs them and writes ``golden.json``; the test
``tests/test_golden_behaviour.py`` runs them again and compares every number. Only the command line
interface is used, so the cases survive any change of import paths.

Timing and provenance entries (wall time, compile time, versions, dates, file paths) are not
behaviour and are skipped (:data:`SKIP_KEYS`).
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SHORT = ["--set", "numerics.dx=8e-3"]

#: name -> (argv after ``diffsph``, what to capture: "json" (stdout) or "curve" (a CSV export))
CASES = {
    "sod": (["run", "sod", *SHORT, "--json", "--no-progress"], "json"),
    "strong": (["run", "strong", *SHORT, "--json", "--no-progress"], "json"),
    "exp6": (["run", "exp6", *SHORT, "--set", "run.t_end=6e-3", "--set", "run.n_snapshots=3", "--json",
              "--no-progress"], "json"),
    "exp6_inert": (["run", "exp6_inert", *SHORT, "--set", "run.t_end=6e-3", "--set", "run.n_snapshots=3",
                    "--json", "--no-progress"], "json"),
    "exp6_burn": (["run", "exp6_burn", *SHORT, "--set", "run.t_end=7.5e-3", "--set", "run.n_snapshots=3",
                   "--json", "--no-progress", "--out", "{tmp}/burn.h5"], "json+curve"),
    # uncertainty.inflate = "none": the intervals as computed, as when the golden file was recorded (the measured
    # widening of issue 14 came later and is a reporting change, tested in tests/test_fit_inflation.py)
    # and the model as it was recorded: the cloud's own density, no model-error term (both came with the
    # roughness and resolution work of issue 14, tests/test_fit_model_error.py); and the stopping test's
    # confirming differences along the coordinates, as recorded (the principal axes came with the joint fit's
    # convergence, issue 14, tests/test_fit_stopping.py)
    "fit_exp6_frozen": (["fit", "fitting/exp6.toml", "--set", 'fit.mode="frozen"', "--set", 'uncertainty.inflate="none"',
                         "--set", 'fit.overrides=["numerics.dx=8e-3"]', "--set", 'model_error.method="none"',
                         "--set", 'optimizer.stop_axes="coordinate"',
                         "--json", "--no-progress", "--no-cache"], "json"),
}

#: entries that are not behaviour: timings, versions, dates, paths
SKIP_KEYS = {"wall_s", "compile_s", "points_per_s", "version", "created", "date", "path", "file", "cache",
             "cache_path", "inert_wall_s", "profile_wall_s", "source_hash", "diffsph_version", "jax_version", "host", "machine"}


def run_case(name: str) -> dict:
    argv, kind = CASES[name]
    with tempfile.TemporaryDirectory() as tmp:
        argv = [a.replace("{tmp}", tmp) for a in argv]
        env = dict(os.environ, PYTHONHASHSEED="0")
        p = subprocess.run([sys.executable, "-m", "diffsph", *argv], cwd=ROOT, capture_output=True, text=True,
                           env=env, timeout=900)
        if p.returncode != 0:
            raise RuntimeError(f"diffsph {' '.join(argv)} exited {p.returncode}: {p.stderr[-2000:]}")
        out = {"json": json.loads(p.stdout)}
        if "curve" in kind:
            q = subprocess.run([sys.executable, "-m", "diffsph", "export", f"{tmp}/burn.h5", "--curve", "intensity"],
                               cwd=ROOT, capture_output=True, text=True, env=env, timeout=300)
            if q.returncode != 0:
                raise RuntimeError(f"export --curve exited {q.returncode}: {q.stderr[-2000:]}")
            rows = [r.split(",") for r in q.stdout.strip().splitlines()[1:]]
            out["curve"] = {"time_s": [float(a) for a, _ in rows], "intensity": [float(b) for _, b in rows]}
    return out


def flatten(obj, prefix=""):
    """``{path: number}`` of every numeric leaf (bools and strings as themselves), timing keys skipped."""
    out = {}
    if isinstance(obj, dict):
        for k, v in obj.items():
            if k in SKIP_KEYS:
                continue
            out.update(flatten(v, f"{prefix}/{k}"))
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            out.update(flatten(v, f"{prefix}[{i}]"))
    else:
        out[prefix] = obj
    return out


def compare(golden: dict, now: dict, rtol: float) -> list[str]:
    """Differences between two flattened results: missing/extra keys and numbers apart by > rtol."""
    g, n = flatten(golden), flatten(now)
    bad = [f"missing {k}" for k in g if k not in n] + [f"new {k}" for k in n if k not in g]
    for k in g.keys() & n.keys():
        a, b = g[k], n[k]
        if isinstance(a, bool) or isinstance(b, bool) or not isinstance(a, (int, float)) or not isinstance(b, (int, float)):
            if a != b:
                bad.append(f"{k}: {a!r} -> {b!r}")
            continue
        if math.isnan(a) and math.isnan(b):
            continue
        if a == b:
            continue
        if abs(a - b) > rtol * max(abs(a), abs(b)):
            bad.append(f"{k}: {a!r} -> {b!r} (rel {abs(a - b) / max(abs(a), abs(b)):.2e})")
    return sorted(bad)
