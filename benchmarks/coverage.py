#!/usr/bin/env python
"""Do the reported intervals cover? Twin ensembles of synthetic experiment-6 records.

One noiseless truth curve, ``--n`` camera records drawn from it with the shipped corruption
(``fitting/make_synthetic.corrupt``: 20 kfps, 40 us exposure, 5 us jitter, 3 % baseline, 6 %
multiplicative and 0.5 % read noise; seeds ``--seed0``, ``--seed0 + 1``, ...), each fitted with the shipped
config (``fitting/exp6.toml`` for ``--model oh``, ``exp6_kv.toml`` for ``kv``) as ``diffsph fit`` runs it, in
``--mode`` (frozen: the frozen stage alone; coupled: the shipped frozen+coupled protocol, or coupled alone
with ``--start truth``). The truth is

* ``--truth frozen``: the frozen model's own curve at the true parameters (an exact twin of the frozen
  fit: it tests the intervals, not the model), or
* ``--truth coupled``: the full reactive run of ``make_synthetic.simulate`` at the data's resolution
  (the shipped data's generator, dx = 4 mm, finer than the fit's 8 mm), or its noiseless curve saved by
  ``make_synthetic.py --noiseless`` (``--truth-npz``): with ``--n 2 --seed0 S`` a twin-recovery test.

Per record and free parameter: is the truth inside the reported 1-sigma interval (``report["intervals"]``:
theta +- Gauss-Newton error, or the profile-likelihood interval where the fit computed one) and inside the
2-sigma one (theta +- 2 errors; for a profile interval each side doubled)? Also the GN-only coverage and,
``--profile-all``, the profile interval of every parameter at Delta chi^2 = 1 and 4 (frozen mode only).
Summary: the fractions (with their binomial standard error). Acceptance (issue 14): 55-80 % inside 1 sigma,
>= 90 % inside 2 sigma. Coverage is measured on the intervals as computed (``intervals_statistical`` where
the fit widened them); ``summary.inflation`` is the widening factor that meets the targets
(:func:`diffsph.fit.uncertainty.inflation_factor`), the figure ``COVERAGE_INFLATION`` quotes. The curves are synthetic (fitting/README.md); nothing here is measured data.

    python benchmarks/coverage.py --model oh --mode frozen --n 30      # ~1 min per record on 2 shared cores
    python benchmarks/coverage.py --model kv --mode coupled --n 10 --truth coupled

Split over processes with the launch options of ``diffsph grid`` (``--coordinator HOST:PORT
--num-processes N --process-id I``, or ``--distributed`` under SLURM's ``srun``; docs/fitting.md,
"Grids across machines"): every process computes the truth, process ``I`` fits the records ``k`` with
``k % N == I`` on its own devices, and after every round of ``N`` records the rows are gathered
(:func:`diffsph.fit.processes.gather_bytes`) to process 0, which alone logs and writes the results.
A row goes through JSON in one process too, so the rows are the same however many processes fitted
them (all but ``wall_s``: each record's fit is the same program on one process's devices; measured:
``--n 3 --set 'fit.overrides=["numerics.dx=16e-3"]'`` gave equal rows and summary in one process, 151
s, and in two over loopback, 113 s, on 2 shared cores).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(ROOT, "fitting"))

CASES = {"kv": ("exp6_kv", "exp6_kv.toml"), "oh": ("exp6", "exp6.toml")}


def main(argv=None):
    from diffsph.base.errors import DiffsphError
    from diffsph.cli.fit import add_launch_arguments, launch_from
    from diffsph.fit import processes

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", choices=sorted(CASES), default="oh")
    ap.add_argument("--mode", choices=("frozen", "coupled"), default="frozen")
    ap.add_argument("--truth", choices=("frozen", "coupled"), default=None,
                    help="default: the fit's mode")
    ap.add_argument("--start", choices=("config", "truth"), default="config")
    ap.add_argument("--n", type=int, default=30)
    ap.add_argument("--seed0", type=int, default=2000)
    ap.add_argument("--set", dest="extra", action="append", default=[], help="further fit-config overrides")
    ap.add_argument("--profile-all", action="store_true", help="frozen: profile every parameter at 1 and 2 sigma")
    ap.add_argument("--truth-npz", default=None, metavar="FILE",
                    help="--truth coupled from a noiseless curve written by make_synthetic.py --noiseless (its dx, "
                         "e.g. 4 mm: twins made finer than the fit) instead of a new run at the data's default dx")
    ap.add_argument("--tag", default="")
    ap.add_argument("--from-log", default=None, metavar="LOG",
                    help="rebuild the results of a stopped run from its log lines (no fits): what this script "
                         "wrote to stderr before it was stopped")
    add_launch_arguments(ap)
    a = ap.parse_args(argv)
    truth_kind = a.truth or a.mode
    if a.from_log:
        return from_log(a, truth_kind)
    try:
        launch = launch_from(a)
        processes.start(launch)  # before any JAX computation
    except DiffsphError as e:
        print(f"coverage: error: {e}", file=sys.stderr)
        return 2
    leader = processes.is_leader()

    import jax

    jax.config.update("jax_enable_x64", True)
    import numpy as np

    import _common as C
    import make_synthetic as MS
    from diffsph.fit.config import load_fit_config
    from diffsph.fit.data import Curve
    from diffsph.fit.driver import run_fit
    from diffsph.fit.experiment import burn_params
    from diffsph.fit.history import reflection_time
    from diffsph.fit.problem import Problem
    from diffsph.fit.profile import profile_intervals
    from diffsph.fit.uncertainty import coverage_fractions, inflation_factor, measured_inflation, widen_interval

    name, cfg_name = CASES[a.model]
    scene, model, truth, _ = MS.TRUTH[name]
    cfg_path = os.path.join(ROOT, "fitting", cfg_name)
    over = [f'fit.mode="{a.mode}"' if a.mode == "frozen" else 'fit.mode="frozen+coupled"'] + list(a.extra)
    if a.start == "truth":
        over = ['fit.mode="coupled"' if a.mode == "coupled" else 'fit.mode="frozen"'] + list(a.extra)
    fc0 = load_fit_config(cfg_path, over)
    names = fc0.names
    if a.start == "truth":
        fc0 = load_fit_config(cfg_path, over + [f"params.{n}.init={float(truth[n])!r}" for n in names])
    if launch.multi and fc0.start["method"] == "grid":
        print("coverage: error: start.method = \"grid\" lays its grid over every process's devices; records fitted "
              "one per process cannot use it", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    truth_dx = None
    if truth_kind == "coupled" and a.truth_npz:
        z = np.load(a.truth_npz)
        t_sim, rate, t_ref, burnt, truth_dx = z["t_sim"], z["burn_rate"], float(z["t_ref"]), float(z["burnt"]), float(z["dx"])
    elif truth_kind == "coupled":
        truth_dx = MS.DATA_DX
        cfg, smodel, t_sim, rate, p_sensors, burnt = MS.simulate(scene, MS.scene_overrides(model, truth),
                                                                 t_end=5.6e-3 + MS.T_DATA[1] + 0.3e-3)
        t_ref = reflection_time(t_sim, p_sensors, smodel, cfg)
    else:
        # the frozen model's curve at the truth on its record grid (nothing burns before the start record)
        prob0 = Problem(fc0, curves=None).prepare()
        e = prob0.experiments[0]
        g = e.grid_fn("frozen")
        vals = np.asarray([float(truth[n]) for n in names])
        I = np.asarray(g(burn_params(e.base_params, names, vals), e.frozen_data()))
        t_sim = np.concatenate([[0.0], e.t0 + e.history.dt_rec * np.arange(I.shape[0])])
        rate = np.concatenate([[0.0], I])
        t_ref = float(e.t_ref)
        burnt = math.nan
    if leader:
        C.log(f"{a.model}: {truth_kind} truth in {time.perf_counter() - t0:.0f} s; fits in {a.mode} mode, start "
              f"{a.start}" + (f"; {launch.num_processes} processes" if launch.multi else ""))
    def write(final):
        # the results so far (after every record: a stopped ensemble keeps what it measured)
        summ = dict(n=len(rows), converged=sum(bool(r["converged"]) for r in rows))
        for n in names:
            d = {}
            for key in ("one", "two", "gn_one", "gn_two", "profile_one", "profile_two"):
                vals = [r["inside"][n][key] for r in rows if key in r["inside"][n]]
                if vals:
                    f = sum(vals) / len(vals)
                    d[key] = dict(fraction=f, se=math.sqrt(max(f * (1 - f), 1e-12) / len(vals)), n=len(vals))
            pulls = np.asarray([r["inside"][n]["pull"] for r in rows])
            d["pull_mean"], d["pull_std"] = float(np.mean(pulls)), float(np.std(pulls, ddof=1)) if len(pulls) > 1 else None
            d["profiled"] = sum(r["inside"][n]["kind"] != "gauss-newton" for r in rows)
            summ[n] = d
            if final:
                C.log(f"{n}: inside 1 sigma {d['one']['fraction']:.2f}, 2 sigma {d['two']['fraction']:.2f} (GN only "
                  f"{d['gn_one']['fraction']:.2f} / {d['gn_two']['fraction']:.2f}); pulls {d['pull_mean']:+.2f} +- "
                  f"{d['pull_std']}; profiled on {d['profiled']}")
        k = inflation_factor(rows, names, truth) if rows else None
        summ["inflation"] = dict(
            factor=k, rule="diffsph.fit.uncertainty.inflation_factor (smallest k, steps of 0.05, with 2-sigma "
                           "coverage >= 90 % and 1-sigma <= 80 % for every parameter)",
            coverage_at_factor=coverage_fractions(rows, names, truth, k) if k else None,
            in_code=measured_inflation(a.model, a.mode))
        if final:
            C.log(f"widening factor for the coverage targets: {k} (diffsph.fit.uncertainty.COVERAGE_INFLATION has "
                  f"{summ['inflation']['in_code']})")
        out = dict(C.header(False), benchmark="coverage", definitions=__doc__, model=a.model, mode=a.mode,
                   truth_kind=truth_kind, start=a.start, truth=truth, truth_dx_m=truth_dx, truth_npz=a.truth_npz,
                   overrides=over, burnt_fraction=burnt, processes=launch.num_processes,
                   rows=rows, summary=summ, complete=final, n_requested=a.n,
                   loadavg_after=C.loadavg())
        tail = f"_{a.tag}" if a.tag else ""
        C.write_json(out, os.path.join(HERE, "results", f"coverage_{a.model}_{a.mode}_{truth_kind}_{a.start}{tail}.json"))

    def fit_record(k):
        seed = a.seed0 + k
        t, y, sd, _ = MS.corrupt(t_sim, rate, t_ref, np.random.default_rng(seed))
        curve = Curve(t=np.asarray(t, float), y=np.asarray(y, float), sigma=np.asarray(sd, float),
                      source=f"synthetic twin seed {seed}")
        t1 = time.perf_counter()
        prob = Problem(fc0, curves=[curve])
        out = run_fit(fc0, problem=prob)
        rep = out.report
        row = dict(seed=seed, loss=rep["loss"], converged=rep["converged"], reason=rep["reason"],
                   convergence=rep.get("convergence"), forward_evals=rep["forward_evals"],
                   wall_s=time.perf_counter() - t1, params=rep["params"], stderr=rep["stderr"],
                   # the intervals as computed (before any measured widening: the widening is derived from these)
                   intervals=rep.get("intervals_statistical") or rep.get("intervals"), screen=rep.get("profile_screen"),
                   issues=[i["kind"] for i in rep.get("issues", [])])
        inside = {}
        for n in names:
            v, se, tv = rep["params"][n], rep["stderr"][n], float(truth[n])
            iv = row["intervals"][n]
            lo1, up1 = iv["lower"], iv["upper"]
            lo2, up2 = widen_interval(v, lo1, up1, 2.0)  # each side doubled (GN: v +- 2 se)

            def within(lo, up):
                return bool((lo is None or lo <= tv) and (up is None or tv <= up))

            inside[n] = dict(one=within(lo1, up1), two=within(lo2, up2), kind=iv["kind"],
                             gn_one=abs(v - tv) <= se, gn_two=abs(v - tv) <= 2 * se, pull=(v - tv) / se)
            if a.profile_all and a.mode == "frozen":
                res, unc = out.result, out.uncertainty
                for tag, delta in (("one", 0.5), ("two", 2.0)):
                    pr = profile_intervals(prob.residual_fn("frozen"), res.z, float(res.loss), unc.cov_z,
                                           space=prob.space, args=prob.data("frozen"), delta=delta * unc.s2,
                                           which=[list(prob.names).index(n)], jac="fwd")[n]
                    inside[n][f"profile_{tag}"] = within(pr["lower"], pr["upper"])
        row["inside"] = inside
        return row

    # round r: process I fits record r * N + I; the rows go through JSON (numpy scalars as Python
    # ones, NaN kept) and, with several processes, to every process
    P = launch.num_processes
    rows = []
    for r in range(-(-a.n // P)):
        k = r * P + launch.process_id
        mine = fit_record(k) if k < a.n else None
        for got in processes.gather_bytes(json.dumps(mine, default=lambda o: np.asarray(o).tolist()).encode()):
            row = json.loads(got)
            if row is None:
                continue
            rows.append(row)
            if leader:
                C.log(f"seed {row['seed']}: " + ", ".join(
                    f"{n} = {row['params'][n]:.5g} +- {row['stderr'][n]:.3g} (pull {row['inside'][n]['pull']:+.2f}, "
                    f"{row['inside'][n]['kind']}, 1s {'in' if row['inside'][n]['one'] else 'OUT'})" for n in names)
                      + f"; {row['reason']}, {row['forward_evals']} evals, {row['wall_s']:.0f} s")
        if leader:
            write(False)
    if not leader:
        return 0
    write(True)
    return 0


def from_log(a, truth_kind):
    """The per-record lines of a stopped run -> the results file (``source: log``). The 1-sigma verdict is
    the logged one (the reported interval, GN or profile); the 2-sigma one is |pull| <= 2 with the
    Gauss-Newton error (``two_gn_only``: a profiled parameter's doubled profile interval is not in the log)."""
    import re

    import _common as C
    import make_synthetic as MS

    pat = re.compile(r"(\S+) = (\S+) \+- (\S+) \(pull ([+-]\S+), ([a-z -]+), 1s (in|OUT)\)")
    rows = []
    for line in open(a.from_log):
        if not line.startswith("seed "):
            continue
        seed = int(line.split(":")[0].split()[1])
        inside = {}
        for n, v, se, pull, kind, one in pat.findall(line):
            pull = float(pull)
            inside[n] = dict(one=one == "in", two=abs(pull) <= 2.0, kind=kind, gn_one=abs(pull) <= 1.0,
                             gn_two=abs(pull) <= 2.0, pull=pull, value=float(v), stderr=float(se))
        tail = line.rsplit(";", 1)[1].split(",")
        rows.append(dict(seed=seed, reason=tail[0].strip(), inside=inside))
    names = list(rows[0]["inside"]) if rows else []
    summ = dict(n=len(rows))
    for n in names:
        d = {}
        for key in ("one", "two", "gn_one", "gn_two"):
            vals = [r["inside"][n][key] for r in rows]
            f = sum(vals) / len(vals)
            d[key] = dict(fraction=f, se=math.sqrt(max(f * (1 - f), 1e-12) / len(vals)), n=len(vals))
        pulls = [r["inside"][n]["pull"] for r in rows]
        d["pull_mean"] = sum(pulls) / len(pulls)
        d["pull_std"] = (sum((q - d["pull_mean"]) ** 2 for q in pulls) / (len(pulls) - 1)) ** 0.5 if len(pulls) > 1 else None
        d["profiled"] = sum(r["inside"][n]["kind"] != "gauss-newton" for r in rows)
        summ[n] = d
        C.log(f"{n}: inside 1 sigma {d['one']['fraction']:.2f}, 2 sigma (GN) {d['two']['fraction']:.2f}; pulls "
              f"{d['pull_mean']:+.2f} +- {d['pull_std']}; profiled on {d['profiled']} of {len(rows)}")
    name, _ = CASES[a.model]
    out = dict(C.header(False), benchmark="coverage", source="log", log=a.from_log, two_gn_only=True,
               definitions=__doc__, model=a.model, mode=a.mode, truth_kind=truth_kind, start=a.start,
               truth=MS.TRUTH[name][2], rows=rows, summary=summ, complete=False, n_requested=a.n)
    tail = f"_{a.tag}" if a.tag else ""
    C.write_json(out, os.path.join(HERE, "results", f"coverage_{a.model}_{a.mode}_{truth_kind}_{a.start}{tail}.json"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
