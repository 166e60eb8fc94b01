"""Measure the wall-time cost model behind the estimate `diffsph run` / `diffsph fit` print before long
work (:func:`diffsph.host.cost.estimate_run`), and its accuracy.

The model: wall = compile + steps * per_step, per_step = a + b * N_gas + c * N_cloud (+ d * N_cloud with a
burn model), compile = e (+ f with a cloud, + g with a burn model). Its coefficients are fitted (least
squares on the per-step times, means for the compile times) over short runs of a set of scenes
("fit" rows), and the estimate with those coefficients is then compared with the measured wall time of
other, longer runs ("check" rows), whose estimates use the fitted coefficients. Every run is a fresh process-level `diffsph.run` in this process
(the compiled code of one row is not reused by another: every row has its own model).

    python benchmarks/cost_model.py [--out benchmarks/results/cost_model.json]

Writes machine, date, command, every row (particles, steps, wall, compile, estimate) and the fitted
coefficients; docs/design.md quotes them and `diffsph.host.cost` holds the coefficients.
"""
from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import header, loadavg, log, write_json  # noqa: E402

FIT_ROWS = [
    ("sod", ["numerics.particles=2000", "run.t_end=0.1"]),
    ("sod", ["numerics.particles=8000", "run.t_end=0.05"]),
    ("exp6", ["numerics.dx=8e-3", "run.t_end=2e-3"]),
    ("exp6", ["numerics.dx=2e-3", "run.t_end=1e-3"]),
    ("exp6_inert", ["numerics.dx=8e-3", "run.t_end=2e-3"]),
    ("exp6_inert", ["numerics.dx=8e-3", "numerics.cloud_particles=640", "run.t_end=2e-3"]),
    ("exp6_burn", ["numerics.dx=8e-3", "run.t_end=2e-3"]),
    ("exp6_burn", ["numerics.dx=8e-3", "numerics.cloud_particles=640", "run.t_end=2e-3"]),
]
CHECK_ROWS = [
    ("sod", []),
    ("strong", []),
    ("exp6", ["numerics.dx=4e-3", "run.t_end=6e-3"]),
    ("exp6_inert", ["numerics.dx=8e-3", "run.t_end=6e-3"]),
    ("exp6_burn", ["numerics.dx=8e-3", "run.t_end=7e-3"]),
    ("exp28_inert", ["numerics.dx=4e-3", "run.t_end=3e-3"]),
]


def measure(scene, overrides, coefficients=None):
    from diffsph.host.api import run
    from diffsph.host.cost import estimate_run
    from diffsph.scenes import build, load_scene

    cfg = load_scene(scene, overrides)
    setup = build(cfg)
    est = estimate_run(setup, coefficients)
    res = run(cfg, setup=setup)
    s = res.summary
    row = dict(scene=scene, overrides=overrides, particles=s["particles"], cloud_particles=s["cloud_particles"],
               burn=cfg["burn"]["model"] != "none", steps=s["steps"], wall_s=s["wall_s"], compile_s=s["compile_s"],
               estimate_s=est["wall_s"], estimate_compile_s=est["compile_s"])
    row["per_step_us"] = 1e6 * (s["wall_s"] - s["compile_s"]) / s["steps"]
    row["estimate_ratio"] = est["wall_s"] / s["wall_s"]
    log(f"{scene} {overrides}: N={row['particles']} M={row['cloud_particles']} steps={row['steps']} "
        f"wall {s['wall_s']:.2f} s (compile {s['compile_s']:.2f}) estimate {est['wall_s']:.2f} s")
    return row


def fit_history(coefficients):
    """The estimate a fit prints before its inert history (``Experiment.inert_plan``: steps from the ideal
    reflection time, the cost model's time) against the history's run (cache off)."""
    from diffsph.fit.config import load_fit_config
    from diffsph.fit.problem import Problem
    from diffsph.host.cost import estimate_steps

    fc = load_fit_config(os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "fitting",
                                      "exp6.toml"), ['fit.mode="frozen"', 'fit.overrides=["numerics.dx=16e-3"]',
                                                     "fit.cache=false"])
    prob = Problem(fc)
    e = prob.experiments[0]
    plan = e.inert_plan()
    est = estimate_steps(plan["steps"], plan["particles"], plan["cloud_particles"], coefficients=coefficients)
    prob.prepare()
    h = e.history
    steps = int(round(float(h.t[-1]) / float(e.model.dt)))
    row = dict(what="exp6 fit inert history, dx = 16 mm", planned_steps=plan["steps"], steps=steps,
               estimate_s=est["wall_s"], wall_s=float(h.wall_s), estimate_ratio=est["wall_s"] / float(h.wall_s),
               steps_ratio=plan["steps"] / steps)
    log(f"fit history: planned {plan['steps']} steps, ran {steps}; estimate {est['wall_s']:.1f} s, took {h.wall_s:.1f} s")
    return row


def fit(rows):
    A = np.array([[1.0, r["particles"], r["cloud_particles"], r["cloud_particles"] * r["burn"]] for r in rows])
    y = np.array([r["per_step_us"] for r in rows])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    comp = {}
    for key, sel in (("gas", lambda r: not r["cloud_particles"]), ("cloud", lambda r: r["cloud_particles"] and not r["burn"]),
                     ("burn", lambda r: r["burn"])):
        v = [r["compile_s"] for r in rows if sel(r)]
        comp[key] = float(np.mean(v)) if v else None
    return dict(step_us=float(coef[0]), gas_particle_step_us=float(coef[1]), cloud_particle_step_us=float(coef[2]),
                burning_cloud_particle_step_us=float(coef[3]), compile_s=comp)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "results",
                                                  "cost_model.json"))
    a = ap.parse_args()
    out = header(False) | dict(benchmark="cost_model", command=" ".join(["python"] + sys.argv))
    fit_rows = [measure(s, o) for s, o in FIT_ROWS]
    out["fit_rows"] = fit_rows
    out["coefficients_fitted"] = fit(fit_rows)
    check = [measure(s, o, out["coefficients_fitted"]) for s, o in CHECK_ROWS]
    out["check_rows"] = check
    out["fit_history_check"] = fit_history(out["coefficients_fitted"])
    ratios = np.array([r["estimate_ratio"] for r in check])
    out["accuracy"] = dict(estimate_over_measured=[float(v) for v in ratios], min=float(ratios.min()),
                           max=float(ratios.max()), median=float(np.median(ratios)),
                           note="estimate / measured wall time on the check rows, with the coefficients fitted on "
                                "the fit rows (the ones diffsph.host.cost.COST_MODEL holds, rounded)")
    out["loadavg_after"] = loadavg()
    write_json(out, a.out)
    log(f"wrote {a.out}")


if __name__ == "__main__":
    main()
