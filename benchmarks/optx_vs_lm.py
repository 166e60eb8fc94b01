"""The optional optimistix Levenberg-Marquardt (``optimizer.method = "optx-lm"``, extra ``diffsph[optx]``)
against the built-in LM (``"lm"``), same residuals, same starts, same tolerance.

Problems:

* ``toy2``, ``toy4``: the burn-pulse toys of ``benchmarks/lm_settings.py`` (p = 2 from 9 starts, p = 4 from
  13 starts, 5 % noise, sigma known);
* ``exp6_frozen``: the shipped O&H fit of experiment 6 (``fitting/exp6.toml``) in frozen mode at the test
  resolution (dx = 16 mm), from the config's start (the inert history is run once, or read from the cache).

Per (problem, start, method): final loss, parameters, converged, reason, iterations, forward-run
equivalents (``diffsph.fit.optimize`` counts), wall time after a warm-up call. Summary per method: starts
that reached within 1e-6 (relative) of the best loss any method found from that start, median forward
evaluations and wall time.

    pip install "diffsph[optx]"; python benchmarks/optx_vs_lm.py [--out benchmarks/results/optx_vs_lm.json]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import jax
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "tests"))
import _common as C  # noqa: E402

jax.config.update("jax_enable_x64", True)

from diffsph.base.extras import available, require  # noqa: E402
from diffsph.fit.optimize import minimize  # noqa: E402

METHODS = ("lm", "optx-lm")
TOL = 1e-8


def _run(method, fn, z0, space, **kw):
    minimize(method, fn, z0, space=space, max_iter=2, tol=TOL, **kw)  # warm-up: compile
    t0 = time.perf_counter()
    r = minimize(method, fn, z0, space=space, max_iter=200, tol=TOL, **kw)
    wall = time.perf_counter() - t0
    return dict(method=method, loss=float(r.loss), theta=[float(v) for v in r.theta], converged=bool(r.converged),
                reason=r.reason, iterations=int(r.iterations), forward_evals=int(r.forward_evals), wall_s=wall)


def toys():
    import lm_settings as L

    out = []
    for p in (2, 4):
        space, residual, starts = L.problem(p)
        for k, z0 in enumerate(starts):
            for m in METHODS:
                row = _run(m, residual, z0, space) | dict(problem=f"toy{p}", start=k)
                out.append(row)
                C.log(f"toy{p} start {k} {m}: loss {row['loss']:.6g} evals {row['forward_evals']} {row['reason']}")
    return out


def exp6():
    from diffsph.fit.config import load_fit_config
    from diffsph.fit.problem import Problem

    fc = load_fit_config(os.path.join(C.ROOT, "fitting", "exp6.toml"),
                         ['fit.mode="frozen"', 'fit.overrides=["numerics.dx=16e-3"]'])
    prob = Problem(fc).prepare()
    fn, data = prob.residual_fn("frozen"), prob.data("frozen")
    out = []
    for m in METHODS:
        row = _run(m, fn, prob.space.z0(), prob.space, has_aux=True, args=data) | dict(problem="exp6_frozen", start=0)
        out.append(row)
        C.log(f"exp6_frozen {m}: loss {row['loss']:.8g} theta {row['theta']} evals {row['forward_evals']} "
              f"{row['wall_s']:.2f} s {row['reason']}")
    return out


def summary(rows):
    best = {}
    for r in rows:
        k = (r["problem"], r["start"])
        best[k] = min(best.get(k, np.inf), r["loss"])
    out = {}
    for prob in sorted({r["problem"] for r in rows}):
        for m in METHODS:
            rs = [r for r in rows if r["problem"] == prob and r["method"] == m]
            ok = [r for r in rs if r["loss"] <= best[(prob, r["start"])] * (1 + 1e-6)]
            out[f"{prob}/{m}"] = dict(starts=len(rs), reached_best=len(ok),
                                      median_forward_evals=statistics.median(r["forward_evals"] for r in rs),
                                      median_wall_s=statistics.median(r["wall_s"] for r in rs))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=os.path.join(HERE, "results", "optx_vs_lm.json"))
    a = ap.parse_args()
    require("optx", "benchmarks/optx_vs_lm.py")
    out = C.header(False) | dict(benchmark="optx_vs_lm", tol=TOL, optx_available=available("optx"),
                                 optimistix=C._version("optimistix"), equinox=C._version("equinox"))
    rows = toys() + exp6()
    out["rows"] = rows
    out["summary"] = summary(rows)
    ex = {r["method"]: r for r in rows if r["problem"] == "exp6_frozen"}
    out["exp6_frozen_theta_rel_diff"] = [abs(a - b) / abs(b) for a, b in zip(ex["optx-lm"]["theta"], ex["lm"]["theta"])]
    out["loadavg_after"] = C.loadavg()
    C.write_json(out, a.out)
    C.log(f"wrote {a.out}")
    for k, v in out["summary"].items():
        C.log(k, v)


if __name__ == "__main__":
    main()
