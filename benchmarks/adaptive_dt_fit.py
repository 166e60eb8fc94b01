#!/usr/bin/env python
"""The fit path with adaptive steps (issue 18): the coupled exp6 loss along T_ign with the inert run's step
schedule held (``fit.step_schedule = "held"``, the default: the coupled window replays the inert history's
accepted steps) and with the steps chosen afresh from every reactive run (``"free"``), and the cost of one
coupled evaluation, fixed step against adaptive/replayed.

Parts (``--parts``, all by default):

``scan``  ``fitting/exp6.toml`` (its resolution, dx = 8 mm), c2 at the start value, T_ign on ``--points``
          points over ``--span`` K around the start (718 K): the coupled loss with the held and with the free
          schedule (``--schedules``; ``fixed``: the fixed step of today's main, cfl 0.2, as the reference). Smoothness figure: the largest residual of a quadratic fit through the points, relative to
          the loss range over the scan (a smooth loss over 0.1 K is a quadratic to ~1e-6; a loss with steps
          from a flipping step count is not); also the largest jump of neighbouring second differences.
``eval``  One coupled loss evaluation (value only, compiled; the median of ``--repeats``) and one forward-mode
          gradient, with ``numerics.dt_mode = "fixed"`` (cfl 0.2, the fixed step the tube needs) and with the
          adaptive step (cfl 0.5, replayed schedule), plus the inert history's run time (cache off).

The curve is SYNTHETIC (``fitting/README.md``). Writes ``benchmarks/results/adaptive_dt_fit.json``.

Usage: ``python benchmarks/adaptive_dt_fit.py [--parts scan,eval] [--points 21] [--span 0.1]
[--eval-variants fixed,adaptive,hancock_adaptive,hancock_fixed] [--set OVERRIDE ...] [--out FILE]``
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as C  # noqa: E402

CONFIG = os.path.join(C.ROOT, "fitting", "exp6.toml")
OUT = os.path.join(C.HERE, "results", "adaptive_dt_fit.json")
FIXED = ['numerics.dt_mode="fixed"', "numerics.cfl=0.2"]  # the fixed step of today's main (cfl 0.2 in the tube)
ADAPTIVE = ['numerics.dt_mode="adaptive"', "numerics.cfl=0.5", "numerics.cfl_limit=0.75"]  # as adaptive_dt.py
# the MUSCL-Hancock gas predictor (numerics.predictor; docs/design.md): adaptive at a measured Courant number of
# 0.9, or the fixed a-priori step at twice today's cfl (measured up to ~0.8 in the tube)
EVAL = {"fixed": FIXED, "adaptive": ADAPTIVE,
        "hancock_adaptive": ['numerics.predictor="hancock"', 'numerics.dt_mode="adaptive"', "numerics.cfl=0.9",
                             "numerics.cfl_limit=1.2"],
        "hancock_fixed": ['numerics.predictor="hancock"', 'numerics.dt_mode="fixed"', "numerics.cfl=0.4",
                          "numerics.cfl_limit=1.0"]}


def _problem(schedule="held", scene_extra=(), cache=True):
    from diffsph.fit.config import load_fit_config
    from diffsph.fit.driver import Problem

    fc = load_fit_config(CONFIG, [f'fit.step_schedule="{schedule}"'])
    fc.fit["overrides"] = list(fc.fit["overrides"]) + list(scene_extra)
    fc.fit["cache"] = cache
    t0 = time.perf_counter()
    prob = Problem(fc).prepare()
    return prob, time.perf_counter() - t0


def _loss_fn(prob):
    import jax
    import jax.numpy as jnp

    f = prob.theta_loss_fn("coupled")
    data = prob.data("coupled")
    L = jax.jit(lambda th: f(th[None, :], data)[0])
    return L, (lambda th: float(L(jnp.asarray(th))))


def _smoothness(T, L):
    import numpy as np

    T, L = np.asarray(T), np.asarray(L)
    x = T - T.mean()
    c = np.polyfit(x, L, 2)
    res = L - np.polyval(c, x)
    span = float(np.ptp(L)) or 1.0
    d2 = np.diff(L, 2)
    return dict(quadratic_residual_max=float(np.max(np.abs(res))), loss_range=float(np.ptp(L)),
                quadratic_residual_rel_range=float(np.max(np.abs(res)) / span),
                second_difference_max=float(np.max(np.abs(d2))),
                second_difference_median=float(np.median(np.abs(d2))),
                slope_sign_changes=int(np.sum(np.diff(np.sign(np.diff(L))) != 0)))


def part_scan(points, span, schedules=("held", "free"), tag="", extra=()):
    import numpy as np

    out = {}
    for schedule in schedules:
        # "fixed": today's fixed step (cfl 0.2), the reference without any step-size change
        # "fixed_set": the fixed step with the --set overrides (e.g. the Hancock predictor at a larger cfl)
        if schedule in ("fixed", "fixed_set"):
            prob, prep = _problem("held", FIXED + (list(extra) if schedule == "fixed_set" else []))
        else:
            prob, prep = _problem(schedule, ADAPTIVE + list(extra))
        c2, T0 = (float(v) for v in prob.space.theta0[:2])
        _, Lf = _loss_fn(prob)
        T = T0 + np.linspace(-span / 2, span / 2, points)
        t0 = time.perf_counter()
        Lv = [Lf(np.array([c2, t])) for t in T]
        wall = time.perf_counter() - t0
        e = prob.experiments[0]
        out[schedule + tag] = dict(T_ign=T.tolist(), loss=Lv, c2=c2, span_K=span, wall_s=wall, prepare_s=prep,
                                   extra_overrides=list(extra) if schedule != "fixed" else [],  # noqa
                             history_steps=None if e.history.steps is None else int(e.history.steps.size),
                             **_smoothness(T, Lv))
        C.log(f"scan {schedule + tag}: {json.dumps({k: v for k, v in out[schedule + tag].items() if not isinstance(v, list)})}")
    return out


def part_eval(repeats, variants=("fixed", "adaptive")):
    import jax
    import jax.numpy as jnp
    import numpy as np

    out = {}
    for name in ("fixed",) + tuple(v for v in variants if v != "fixed"):
        extra = EVAL[name]
        prob, prep = _problem("held", extra, cache=False)
        e = prob.experiments[0]
        L, _ = _loss_fn(prob)
        th = jnp.asarray(prob.space.theta0[:2])
        t0 = time.perf_counter()
        v = float(L(th))
        first = time.perf_counter() - t0
        walls = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(L(th))
            walls.append(time.perf_counter() - t0)
        G = jax.jit(jax.jacfwd(L))
        t0 = time.perf_counter()
        g = np.asarray(G(th))
        g_first = time.perf_counter() - t0
        t0 = time.perf_counter()
        jax.block_until_ready(G(th))
        g_wall = time.perf_counter() - t0
        h = e.history
        steps_window = (int(h.steps.size) - int(np.asarray(h.states.step)[e.b0])) if h.adaptive else \
            int(e.n_rec * h.n_sub)
        out[name] = dict(loss=v, eval_s=C.median(walls), eval_walls_s=walls, eval_first_s=first,
                         jacfwd_s=g_wall, jacfwd_first_s=g_first, grad=g.tolist(), history_wall_s=h.wall_s,
                         prepare_s=prep, window_records=int(e.n_rec), window_steps=steps_window,
                         history_records=int(h.n), dt_mode=e.model.dt_mode)
        C.log(f"eval {name}: {json.dumps({k: v for k, v in out[name].items() if not isinstance(v, list)})}")
    for name in [v for v in variants if v != "fixed"]:
        sfx = "" if name == "adaptive" else f"_{name}"
        out["speedup_eval" + sfx] = out["fixed"]["eval_s"] / out[name]["eval_s"]
        out["speedup_jacfwd" + sfx] = out["fixed"]["jacfwd_s"] / out[name]["jacfwd_s"]
        out["speedup_history" + sfx] = out["fixed"]["history_wall_s"] / out[name]["history_wall_s"]
        out["loss_rel_diff" + sfx] = abs(out[name]["loss"] - out["fixed"]["loss"]) / abs(out["fixed"]["loss"])
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument("--parts", default="scan,eval")
    ap.add_argument("--points", type=int, default=21)
    ap.add_argument("--span", type=float, default=0.1, help="T_ign span of the scan [K]")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--schedules", default="held,free", help="scan: held, free, fixed (the fixed step) and/or fixed_set (fixed with --set)")
    ap.add_argument("--tag", default="", help="scan: suffix of the result keys (e.g. _fine for a second span)")
    ap.add_argument("--set", action="append", default=[], help="scan: scene overrides after the adaptive ones")
    ap.add_argument("--eval-variants", default="fixed,adaptive", help=f"eval: of {sorted(EVAL)}")
    ap.add_argument("--out", default=OUT)
    a = ap.parse_args(argv)
    import jax

    jax.config.update("jax_enable_x64", True)
    res = C.header(False)
    res["what"] = ("coupled exp6 loss (SYNTHETIC curve, fitting/exp6.toml, dx = 8 mm): T_ign line scan with the "
                   "step schedule held vs free; one coupled evaluation fixed vs adaptive")
    if os.path.exists(a.out):
        with open(a.out) as f:
            old = json.load(f)
        res.update({k: v for k, v in old.items() if k in ("scan", "eval")})
    parts = a.parts.split(",")
    if "scan" in parts:
        res["scan"] = dict(res.get("scan", {}), **part_scan(a.points, a.span, a.schedules.split(","), a.tag, a.set))
    if "eval" in parts:
        res["eval"] = part_eval(a.repeats, tuple(a.eval_variants.split(",")))
    res["loadavg_after"] = C.loadavg()
    C.write_json(res, a.out)
    C.log(f"wrote {a.out}")


if __name__ == "__main__":
    main()
