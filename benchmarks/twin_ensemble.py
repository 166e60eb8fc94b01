#!/usr/bin/env python
"""How well can one synthetic experiment-6 curve determine a burn parameter? An ensemble of twins.

``fit_acceptance.py --parts twin_kv`` fits the one shipped K&V curve (seed 66) and misses "K within
10 %" (K = 2.16e5 against 3.0e5). One data set cannot say whether that is the fit or the data. This
benchmark separates them: it simulates the twin's noiseless truth once (the full reactive run of
``fitting/make_synthetic.py``, K&V, K = 3e5 s/m^2, T_ign = 730 K, at ``--data-dx``: default the shipped data's 4 mm), draws ``--n`` camera
records from it with ``make_synthetic.corrupt`` (the same corruption as the shipped file: 20 kfps,
40 us exposure, 5 us jitter, 3 % baseline, 6 % multiplicative and 0.5 % read noise; seeds 1000,
1001, ...), and fits each in ``coupled`` mode with ``fitting/exp6_kv.toml``'s settings, started *at the
truth* (``--start truth``: the spread of the estimator around the truth, not the optimiser's path from
Table 3), or with the shipped config unchanged but for the curve (``--start config``: the acceptance
protocol itself, frozen fit from Table 3 then the coupled polish). Reported: every fitted K and T_ign with its Gauss-Newton error, the share of records
with K within 10 %, the spread of K over the ensemble, and the share with the truth inside two
Gauss-Newton errors. ``--model oh`` does the same for the O&H twin (c2; tau_b2 scales with c2).

The curves are synthetic (fitting/README.md); nothing here is measured data.

    python benchmarks/twin_ensemble.py --n 10                   # ~15-20 min on 2 cores
    python benchmarks/twin_ensemble.py --n 6 --start config     # ~4 min per record
    python benchmarks/twin_ensemble.py --n 10 --start config --data-dx 8e-3 --set 'model_error.method="none"' \
        --tag dx8_no_term        # the protocol alone: twins at the fit's dx, no resolution error to model
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(ROOT, "fitting"))

CASES = {"kv": ("exp6_kv", "exp6_kv.toml", "K"), "oh": ("exp6", "exp6.toml", "c2")}


def _config(path, curve, truth, free, start="truth", extra=()):
    """The shipped config with the curve replaced; ``start="truth"``: coupled mode started at the truth,
    its one stage with the polish's settings (jac, max_iter); ``extra``: further ``--set`` overrides."""
    import re

    from diffsph.fit.config import load_fit_config

    txt = re.sub(r'curve = "[^"]*"', f'curve = "{curve}"', open(path).read())
    tmp = os.path.join(os.path.dirname(curve), os.path.basename(curve) + ".toml")
    with open(tmp, "w") as f:
        f.write(txt)
    over = []
    if start == "truth":
        pol = load_fit_config(tmp).polish
        over = ['fit.mode="coupled"', f"params.{free}.init={float(truth[free])!r}",
                f"params.T_ign.init={float(truth['T_ign'])!r}", f'optimizer.jac="{pol["jac"]}"',
                f"optimizer.max_iter={pol['max_iter']}"]
    return load_fit_config(tmp, over + list(extra))


def main(argv=None):
    import jax
    import numpy as np

    jax.config.update("jax_enable_x64", True)
    import _common as C
    import make_synthetic as MS
    from diffsph.fit.driver import run_fit
    from diffsph.fit.history import reflection_time

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", choices=sorted(CASES), default="kv")
    ap.add_argument("--n", type=int, default=10)
    ap.add_argument("--seed0", type=int, default=1000)
    ap.add_argument("--start", choices=("truth", "config"), default="truth",
                    help="truth: coupled fit started at the truth; config: the shipped config as it is")
    ap.add_argument("--set", dest="extra", action="append", default=[],
                    help="a fit-config override for every record, e.g. 'model_error.method=\"none\"' (with "
                         "--data-dx at the fit's dx the twins carry no resolution error, and a term estimated "
                         "at each protocol's own start point would make their losses incomparable)")
    ap.add_argument("--data-dx", type=float, default=MS.DATA_DX,
                    help=f"the twins' resolution [m] (default {MS.DATA_DX:g}, the shipped data's; the fits run at "
                         f"{MS.FIT_DX:g}: give that to test the optimiser alone, without a resolution error)")
    ap.add_argument("--tag", default="", help="suffix of the results file")
    a = ap.parse_args(argv)
    name, cfg_name, free = CASES[a.model]
    scene, model, truth, _ = MS.TRUTH[name]
    t0 = time.perf_counter()
    cfg, smodel, t_sim, rate, p_sensors, burnt = MS.simulate(scene, MS.scene_overrides(model, truth, a.data_dx),
                                                             t_end=5.6e-3 + MS.T_DATA[1] + 0.3e-3)
    t_ref = reflection_time(t_sim, p_sensors, smodel, cfg)
    C.log(f"truth simulated in {time.perf_counter() - t0:.0f} s (burnt {burnt:.3f})")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(a.n):
            seed = a.seed0 + k
            t, y, sd, _ = MS.corrupt(t_sim, rate, t_ref, np.random.default_rng(seed))
            csv = os.path.join(tmp, f"{name}_{seed}.csv")
            with open(csv, "w") as f:
                f.write("# SYNTHETIC (benchmarks/twin_ensemble.py)\ntime_s,intensity,sigma\n")
                f.writelines(f"{u!r},{v!r},{w!r}\n" for u, v, w in zip(t.tolist(), y.tolist(), sd.tolist()))
            fc = _config(os.path.join(ROOT, "fitting", cfg_name), csv, truth, free, a.start, a.extra)
            t1 = time.perf_counter()
            out = run_fit(fc)
            rep = out.report
            v, s = rep["params"][free], rep["stderr"][free]
            ti, si = rep["params"]["T_ign"], rep["stderr"]["T_ign"]
            row = dict(seed=seed, **{free: v, f"{free}_stderr": s, "T_ign": ti, "T_ign_stderr": si},
                       rel_err=v / truth[free] - 1.0, loss=rep["loss"], converged=rep["converged"],
                       forward_evals=rep["forward_evals"], wall_s=time.perf_counter() - t1,
                       within_10pct=abs(v / truth[free] - 1.0) < 0.10,
                       within_2_stderr=bool(s and abs(v - truth[free]) <= 2 * s and si
                                            and abs(ti - truth["T_ign"]) <= 2 * si))
            rows.append(row)
            C.log(f"seed {seed}: {free} = {v:.4g} ({100 * row['rel_err']:+.1f} %, stderr {100 * s / v:.1f} %), "
                  f"T_ign = {ti:.2f} +- {si:.2f} K, loss {rep['loss']:.4f}, {rep['forward_evals']} evals, "
                  f"{row['wall_s']:.0f} s, converged {rep['converged']} ({rep['reason']})")
    rel = [r["rel_err"] for r in rows]
    logs = [float(np.log(r[free] / truth[free])) for r in rows]
    summary = dict(n=len(rows), within_10pct=sum(r["within_10pct"] for r in rows),
                   within_2_stderr=sum(r["within_2_stderr"] for r in rows),
                   converged=sum(bool(r["converged"]) for r in rows),
                   rel_err_median=statistics.median(rel), log_std=statistics.stdev(logs) if len(logs) > 1 else None,
                   rel_stderr_median=statistics.median(r[f"{free}_stderr"] / r[free] for r in rows))
    C.log(f"{free}: within 10 % in {summary['within_10pct']}/{len(rows)}, truth within 2 stderr in "
          f"{summary['within_2_stderr']}/{len(rows)}, spread (std of log) {summary['log_std']}, median GN "
          f"rel. stderr {summary['rel_stderr_median']:.3f}")
    out = dict(C.header(False), benchmark="twin_ensemble", definitions=__doc__, model=a.model, truth=truth,
               start=a.start, free=[free, "T_ign"], data_dx_m=a.data_dx, overrides=a.extra, rows=rows,
               summary=summary)
    tail = ("" if a.seed0 == 1000 else f"_seed{a.seed0}") + (f"_{a.tag}" if a.tag else "")
    C.write_json(out, os.path.join(HERE, "results", f"twin_ensemble_{a.model}_{a.start}{tail}.json"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
