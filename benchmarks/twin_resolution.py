#!/usr/bin/env python
"""Twin recovery with data made at a finer resolution than the fit (issue 14 item 5): does the fitted T_ign
and tau_b2 (O&H; K for K&V) land on the truth, with and without the resolution model-error term?

One SYNTHETIC twin per call: the full reactive run of ``fitting/make_synthetic.simulate`` (from the
membrane, the scene's own time step) at ``--dx`` with the truth ``--truth`` (default the shipped one of
``make_synthetic.TRUTH``), corrupted like the shipped curves (``make_synthetic.corrupt``) with noise seed
``--seed``, then fitted with the shipped config (``fitting/exp6.toml`` or ``exp6_kv.toml``, started from
Table 3 as shipped; its resolution dx = 8 mm) once per ``--model-error`` setting (``none``: the model
treated as exact; ``resolution``: diffsph.fit.model_error at dx/2). The noiseless run is kept in
``--cache`` (one per model, dx and truth) so other seeds cost only the fits.

Reported per fit: the end (converged, reason), the parameters and their reported 1-sigma errors and
intervals, T_ign - truth [K], the relative error of c2 (tau_b2 = c2 exp(E_a2 / (R T_5)) at the cloud, with
E_a2 and T_5 fixed, so its relative error is c2's) or K and whether the truth lies in the reported 2-sigma
interval, reduced chi^2, the fit's wall time. Nothing here is measured data.

    python benchmarks/twin_resolution.py --model oh --dx 2e-3 --seed 1234 --truth c2=1.6e-5 T_ign=745
    python benchmarks/twin_resolution.py --model kv --dx 4e-3 --seed 66            # the shipped K&V record's twin
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(ROOT, "fitting"))

CASES = {"oh": ("exp6", "exp6.toml", "c2"), "kv": ("exp6_kv", "exp6_kv.toml", "K")}


def _noiseless(model, dx, truth, cache):
    import numpy as np

    import make_synthetic as MS
    from diffsph.fit.history import reflection_time

    name = CASES[model][0]
    scene, burn_model, _t, _seed = MS.TRUTH[name]
    key = hashlib.sha256(json.dumps([name, dx, sorted(truth.items())]).encode()).hexdigest()[:16]
    path = Path(cache) / f"twin_{name}_dx{dx * 1e3:g}mm_{key}.npz"
    if path.is_file():
        z = np.load(path)
        return z["t_sim"], z["rate"], float(z["t_ref"]), float(z["wall_s"]), True
    t0 = time.perf_counter()
    ov = MS.scene_overrides(burn_model, truth, dx)
    cfg, smodel, t_sim, rate, p_sensors, _burnt = MS.simulate(scene, ov, t_end=5.6e-3 + MS.T_DATA[1] + 0.3e-3)
    t_ref = reflection_time(t_sim, p_sensors, smodel, cfg)
    wall = time.perf_counter() - t0
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, t_sim=t_sim, rate=rate, t_ref=t_ref, wall_s=wall)
    return t_sim, rate, t_ref, wall, False


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", choices=sorted(CASES), default="oh")
    ap.add_argument("--dx", type=float, default=4e-3, help="the data's resolution [m]")
    ap.add_argument("--seed", type=int, default=1234)
    ap.add_argument("--truth", nargs="*", default=[], metavar="NAME=VALUE", help="true parameters (default shipped)")
    ap.add_argument("--model-error", nargs="+", default=["none", "resolution"], choices=["none", "resolution"])
    ap.add_argument("--set", dest="extra", action="append", default=[], help="further fit-config overrides")
    ap.add_argument("--cache", default=os.path.join(os.path.expanduser("~"), ".cache", "diffsph-twins"))
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    import jax

    jax.config.update("jax_enable_x64", True)
    import numpy as np

    import _common as C
    import make_synthetic as MS
    from diffsph.fit import driver
    from diffsph.fit.config import load_fit_config
    from diffsph.fit.data import load_curve

    name, cfg_name, kparam = CASES[a.model]
    truth = dict(MS.TRUTH[name][2])
    for kv in a.truth:
        k, v = kv.split("=", 1)
        truth[k] = float(v)
    res = C.header(False)
    res.update(benchmark="twin_resolution", definitions=__doc__, model=a.model, config=f"fitting/{cfg_name}",
               data_dx_m=a.dx, seed=a.seed, truth=truth, extra=a.extra, fits={})
    t_sim, rate, t_ref, wall_sim, cached = _noiseless(a.model, a.dx, truth, a.cache)
    res["simulation"] = dict(wall_s=wall_sim, cached=cached, t_reflection_s=t_ref)
    C.log(f"twin {name} dx {a.dx * 1e3:g} mm truth {truth}: simulated in {wall_sim:.0f} s (cached: {cached})")
    rng = np.random.default_rng(a.seed)
    t, y, sd, _extra = MS.corrupt(t_sim, rate, t_ref, rng)
    with tempfile.TemporaryDirectory() as wd:
        p = Path(wd) / "twin.csv"
        p.write_text("# SYNTHETIC twin (benchmarks/twin_resolution.py), not measured data\ntime_s,intensity,sigma\n"
                     + "".join(f"{u!r},{v!r},{s!r}\n" for u, v, s in zip(t.tolist(), y.tolist(), sd.tolist())))
        curve = load_curve(p)
    for me in a.model_error:
        fc = load_fit_config(os.path.join(ROOT, "fitting", cfg_name), [f'model_error.method="{me}"', *a.extra])
        t0 = time.perf_counter()
        out = driver.run_fit(fc, curves=[curve])
        wall = time.perf_counter() - t0
        rep = out.report
        P, E = rep["params"], rep["stderr"]
        row = dict(converged=bool(rep.get("converged")), reason=rep.get("reason"), params=P, stderr=E,
                   intervals=rep.get("intervals"), reduced_chi2=rep.get("reduced_chi2"), wall_s=wall,
                   fit_wall_s=rep.get("wall_s"),
                   dT_ign_K=P["T_ign"] - truth["T_ign"], rel_err={kparam: P[kparam] / truth[kparam] - 1.0},
                   T_ign_within_5K=abs(P["T_ign"] - truth["T_ign"]) <= 5.0)
        iv = (rep.get("intervals") or {}).get(kparam)
        if iv and iv.get("lower") is not None and iv.get("upper") is not None:
            lo, hi = P[kparam] - 2 * (P[kparam] - iv["lower"]), P[kparam] + 2 * (iv["upper"] - P[kparam])
            row[f"{kparam}_truth_in_2sigma"] = bool(lo <= truth[kparam] <= hi)
        if a.model == "oh":
            row["tau_b2_within_10pct"] = abs(row["rel_err"]["c2"]) <= 0.10
        if rep.get("model_error"):
            row["model_error"] = {k: v for k, v in rep["model_error"].items() if k != "sigma_model"}
        res["fits"][me] = row
        C.log(f"  model_error={me}: {row['reason']} (converged {row['converged']}), T_ign {P['T_ign']:.2f} K "
              f"({row['dT_ign_K']:+.2f}), {kparam} {P[kparam]:.4g} ({row['rel_err'][kparam]:+.1%}), "
              f"reduced chi^2 {row['reduced_chi2']:.3g}, {wall:.0f} s")
        jax.clear_caches()
    res["loadavg_after"] = C.loadavg()
    outp = a.out or os.path.join(HERE, "results", f"twin_resolution_{a.model}_dx{a.dx * 1e3:g}mm_seed{a.seed}.json")
    C.write_json(res, outp)
    C.log(f"wrote {outp}")


if __name__ == "__main__":
    main()
