#!/usr/bin/env python
"""The README's main job, ``diffsph fit fitting/exp6.toml``: does it converge, and where does its time go?

Part ``cli`` runs the command as a new user would (a subprocess, ``--json``) twice: with an empty
inert-history cache (``DIFFSPH_CACHE`` pointing at a fresh directory: cold) and again with the cache it
wrote (warm). Recorded per run: the process wall time, the fit's own ``wall_s`` (everything after the
config is read: inert run or cache load, compilation, the stages, the uncertainty), the inert run's wall
time, every stage's wall time, iterations, forward-run equivalents and stop reason, the convergence test
and its number, and the fitted values.

Part ``parts`` (in this process, warm cache) times the pieces one by one: the first call (compile + run)
and the median of 3 further calls of the frozen residual and its forward-mode Jacobian, and of the coupled
residual and its central-difference batch (the polish's Jacobian and the stopping test's); then
``time model = calls x per-call + compiles`` from the warm run's counts, to show what a stage spends on
compilation and what on evaluations.

Part ``ab`` is an A/B of the cold run against the same run with the environment ``--ab-env`` (e.g.
``DIFFSPH_LOOP_THREADS=1``: the coupled runs of a finite-difference batch one after another instead of on
two threads), ``--rounds`` alternations, each run with its own empty cache; it records every run's fit
and stage times and the medians and ratio of each side (side by side in one run: these machines are shared
and noisy).

Writes ``results/main_job.json`` (``--config`` another fit config, ``--tag`` a suffix). The curves are
synthetic (fitting/README.md).

    python benchmarks/main_job.py                  # ~10-20 min on 2 shared cores
    python benchmarks/main_job.py --parts cli
    python benchmarks/main_job.py --parts ab --ab-env DIFFSPH_LOOP_THREADS=1 --rounds 3 \
        --set 'uncertainty.profile="never"' --tag threads_ab
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)


def _summary(rep):
    st = {k: dict(reason=v["reason"], iterations=v["iterations"], forward_evals=v["forward_evals"],
                  n_residual=v["n_residual"], n_jacobian=v["n_jacobian"], wall_s=v["wall_s"],
                  convergence=v.get("convergence")) for k, v in rep["stages"].items()}
    e = next(iter(rep["experiments"].values()))
    return dict(converged=rep["converged"], reason=rep["reason"], convergence=rep.get("convergence"),
                fit_wall_s=rep["wall_s"], inert_wall_s=e["inert_wall_s"], inert_cached=e["inert_cached"],
                profile_wall_s=rep.get("profile_wall_s"), start=rep.get("start"), stages=st, params=rep["params"],
                stderr=rep["stderr"], loss=rep["loss"], forward_evals=rep["forward_evals"],
                issues=[i["kind"] for i in rep.get("issues", [])], screen=rep.get("profile_screen"),
                intervals=rep.get("intervals"), reduced_chi2=rep.get("reduced_chi2"))


def part_cli(C, config, extra, cache):
    out = {}
    for label in ("cold", "warm"):
        args = ["-m", "diffsph", "fit", config, "--json", "--no-progress"] + sum((["--set", s] for s in extra), [])
        rc, so, se, wall = C.run_python(args, env_extra={"DIFFSPH_CACHE": cache})
        row = dict(rc=rc, process_wall_s=wall, loadavg=C.loadavg())
        if rc == 0:
            row.update(_summary(json.loads(so)))
        else:
            row["stderr_tail"] = C.last_lines(se, 6)
        out[label] = row
        C.log(f"{label}: rc {rc}, process {wall:.0f} s, fit {row.get('fit_wall_s', float('nan')):.1f} s, "
              f"inert {row.get('inert_wall_s', float('nan')):.1f} s, {row.get('reason')} "
              f"(converged {row.get('converged')})")
    return out


def part_ab(C, config, extra, env_b: dict, rounds: int):
    rows = []
    for i in range(rounds):
        for side, env in (("a", {}), ("b", env_b)):
            with tempfile.TemporaryDirectory() as cache:
                args = ["-m", "diffsph", "fit", config, "--json", "--no-progress"] + sum((["--set", s] for s in extra), [])
                rc, so, se, wall = C.run_python(args, env_extra=dict(env, DIFFSPH_CACHE=cache))
            row = dict(side=side, round=i, env=env, rc=rc, process_wall_s=wall, loadavg=C.loadavg())
            if rc == 0:
                row.update(_summary(json.loads(so)))
            else:
                row["stderr_tail"] = C.last_lines(se)
            rows.append(row)
            C.log(f"ab {side}{i}: rc {rc}, fit {row.get('fit_wall_s', float('nan')):.1f} s, coupled stage "
                  f"{(row.get('stages') or {}).get('coupled', {}).get('wall_s', float('nan')):.1f} s")

    def med(side, get):
        v = [get(r) for r in rows if r["side"] == side and r["rc"] == 0]
        return statistics.median(v) if v else None

    summ = {}
    for name, get in (("fit_wall_s", lambda r: r["fit_wall_s"]),
                      ("coupled_stage_s", lambda r: r["stages"]["coupled"]["wall_s"]),
                      ("frozen_stage_s", lambda r: r["stages"]["frozen"]["wall_s"])):
        a, b = med("a", get), med("b", get)
        summ[name] = dict(a_median=a, b_median=b, a_over_b=(a / b) if a and b else None)
    return dict(env_a={}, env_b=env_b, rounds=rounds, rows=rows, medians=summ)


def part_parts(C, config, extra, counts):
    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    from diffsph.fit.config import load_fit_config
    from diffsph.fit.problem import Problem

    fc = load_fit_config(config, extra)
    t0 = time.perf_counter()
    prob = Problem(fc).prepare()
    t_prep = time.perf_counter() - t0
    z = jnp.asarray(prob.space.z0())
    out = dict(prepare_s=t_prep, inert_cached=bool(prob.experiments[0].history.cached))
    p = prob.space.size
    for mode in ("frozen", "coupled"):
        r = jax.jit(prob.residual_fn(mode))
        data = prob.data(mode)
        jac = jax.jit(jax.jacfwd(lambda zz, d: prob.residual_fn(mode)(zz, d)[0])) if mode == "frozen" else None
        fd = prob.resolution_jac(mode)
        h = jnp.full((p,), 1e-3)
        fns = {"residual": lambda: r(z, data)[0].block_until_ready(),
               "central_differences": lambda: fd(z, data, h).block_until_ready()}
        if jac is not None:
            fns["jacfwd"] = lambda: jac(z, data).block_until_ready()
        for name, fn in fns.items():
            first, times, _ = C.timed(fn, 3, long_s=60.0)
            med = statistics.median(times)
            out[f"{mode}_{name}"] = dict(first_s=first, median_s=med, compile_s=max(first - med, 0.0))
            C.log(f"{mode} {name}: first call {first:.2f} s, then {med:.3f} s")
    if counts:
        model = {}
        for mode, st in counts.items():
            per_res = out[f"{mode}_residual"]["median_s"]
            per_jac = out[f"{mode}_jacfwd"]["median_s"] if mode == "frozen" else out[f"{mode}_central_differences"]["median_s"]
            evals = st["n_residual"] * per_res + st["n_jacobian"] * per_jac
            comp = out[f"{mode}_residual"]["compile_s"] + (out[f"{mode}_jacfwd"]["compile_s"] if mode == "frozen" else 0.0) \
                + out[f"{mode}_central_differences"]["compile_s"]
            model[mode] = dict(evaluations_s=evals, compile_s=comp, measured_wall_s=st["wall_s"])
        out["time_model"] = model
    return out


def main(argv=None):
    import _common as C

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default=os.path.join(ROOT, "fitting", "exp6.toml"))
    ap.add_argument("--set", dest="extra", action="append", default=[])
    ap.add_argument("--parts", default="cli,parts")
    ap.add_argument("--tag", default="")
    ap.add_argument("--ab-env", action="append", default=[], help="part ab: NAME=VALUE of side b (repeatable)")
    ap.add_argument("--rounds", type=int, default=3, help="part ab: alternations of the two sides")
    a = ap.parse_args(argv)
    parts = a.parts.split(",")
    if "ab" in parts and not a.ab_env:
        ap.error("part ab needs --ab-env NAME=VALUE")
    out = dict(C.header(False), benchmark="main_job", definitions=__doc__, config=os.path.relpath(a.config, ROOT),
               overrides=a.extra)
    with tempfile.TemporaryDirectory() as cache:
        if "cli" in parts:
            out["cli"] = part_cli(C, a.config, a.extra, cache)
        if "ab" in parts:
            out["ab"] = part_ab(C, a.config, a.extra, dict(kv.split("=", 1) for kv in a.ab_env), a.rounds)
        if "parts" in parts:
            os.environ["DIFFSPH_CACHE"] = cache  # the cache the cli part wrote (before diffsph is imported)
            warm = (out.get("cli") or {}).get("warm") or {}
            out["parts"] = part_parts(C, a.config, a.extra, warm.get("stages"))
    out["loadavg_after"] = C.loadavg()
    tail = f"_{a.tag}" if a.tag else ""
    C.write_json(out, os.path.join(HERE, "results", f"main_job{tail}.json"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
