#!/usr/bin/env python
"""Fixed against adaptive time step on the same code, side by side in one run (issue 18).

Parts (``--parts``, all by default):

``riemann``  Sod and the strong tube (gsph, equal spacing) at 450 / 900 / 1800 particles: steps, wall time
             (median of ``--repeats`` compile-free runs, :func:`bench_pareto._measure`), density L1, T2 error
             and the contact pressure blip (the peers' definitions, :func:`bench_pareto._star_region`), with
             ``numerics.dt_mode = "fixed"`` at today's main settings (cfl 0.3, cfl_limit 0.5) and with the
             adaptive step (cfl 0.5, cfl_limit 0.75: :data:`ADAPTIVE`). With ``--peers`` (and clawpack installed) PyClaw Roe/MC at the same cell
             counts in the same run (``benchmarks/peers/run_peers.py``), and diffsph's wall time at PyClaw's
             density L1 (log-log interpolation along the adaptive rows: time to equal error).
``exp6``     ``exp6_inert`` to 25 ms at the scene's dx (4 mm): wall, steps, p5 (S8), T5 (S7), max T_d and the
             measured Courant number over the run (``cfl_min``/``cfl_max`` of ``run --json``); fixed at
             today's cfl 0.2 against adaptive. One run each (long); ``--exp6-rounds N``: N runs each in this
             process, order alternated, cold (first, with compilation) and warm (median of the rest) ratios.
``fit``      one coupled exp6 fit evaluation, fixed vs adaptive/replayed (``adaptive_dt_fit.py --parts eval``,
             in this process).

Writes ``benchmarks/results/adaptive_dt.json`` (parts merge into an existing file).

Usage: ``python benchmarks/adaptive_dt.py [--parts riemann,exp6,fit] [--peers] [--repeats 3] [--adaptive-cfl C]
[--variants fixed,adaptive,hancock_adaptive,...] [--out FILE]`` (``VARIANTS``: the riemann rows' settings)
"""
from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "peers"))
import _common as C  # noqa: E402

OUT = os.path.join(C.HERE, "results", "adaptive_dt.json")
NS = (450, 900, 1800)
# today's main: one fixed step from the a-priori bound, cfl 0.3 (0.2 in the tube scenes), flagged above 0.5
FIXED = {"riemann": ['numerics.dt_mode="fixed"', "numerics.cfl=0.3", "numerics.cfl_limit=0.5"],
         "exp6": ['numerics.dt_mode="fixed"', "numerics.cfl=0.2", "numerics.cfl_limit=0.5"]}
EXP6 = ["run.t_end=25e-3", "run.n_snapshots=25", "run.records_per_snapshot=200"]
# the adaptive step as measured (not the default: the schema note of numerics.dt_mode)
ADAPTIVE = ['numerics.dt_mode="adaptive"', "numerics.cfl=0.5", "numerics.cfl_limit=0.75"]
# the MUSCL-Hancock predictor (numerics.predictor = "hancock", gas only): stable to a measured Courant number
# past 1, so the adaptive step holds 0.9 (PyClaw's own target); "fixed" variants take the a-priori step at
# cfl 2.0, which measures 0.82-0.95 on these problems
HANCOCK = ['numerics.predictor="hancock"']
VARIANTS = {
    "fixed": lambda: FIXED["riemann"],
    "adaptive": lambda: ADAPTIVE,
    "hancock_adaptive": lambda: HANCOCK + ['numerics.dt_mode="adaptive"', "numerics.cfl=0.9", "numerics.cfl_limit=1.2"],
    "hancock_mc_adaptive": lambda: HANCOCK + ['numerics.limiter="mc"', 'numerics.dt_mode="adaptive"', "numerics.cfl=0.9",
                                              "numerics.cfl_limit=1.2"],
    "hancock_fixed": lambda: HANCOCK + ['numerics.dt_mode="fixed"', "numerics.cfl=2.0", "numerics.cfl_limit=1.2"],
    "hancock_mc_fixed": lambda: HANCOCK + ['numerics.limiter="mc"', 'numerics.dt_mode="fixed"', "numerics.cfl=2.0",
                                           "numerics.cfl_limit=1.2"],
    "default": lambda: [],  # the scene's own settings
}


def _res_row(res, t):
    s = res.summary
    return dict(particles=s["particles"], steps=s["steps"], finite=bool(s["finite"]), error=s["error"],
                cfl_min=s.get("cfl_min"), cfl_max=s["cfl_max"], energy_rel_error=s["energy_rel_error"],
                dt_mode=s.get("dt_mode"), **t)


def part_riemann(repeats, peers, variants=("fixed", "adaptive")):
    from bench_pareto import _measure, _star_region
    from diffsph.scenes.load import load_scene

    rows = []
    for problem in ("sod", "strong"):
        for n in NS:
            for mode in variants:
                ov = [f"numerics.particles={n}"] + (["numerics.dx=0"] if problem == "strong" else [])
                ov += VARIANTS[mode]()
                cfg = load_scene(problem, ov)
                res, t = _measure(cfg, repeats, long_s=30.0)
                row = dict(problem=problem, solver="diffsph", mode=mode, n=n, overrides=ov, cfl=cfg["numerics"]["cfl"],
                           **_res_row(res, t))
                if res.summary["finite"]:
                    row["l1_density"] = res.summary["l1_density"]
                    row.update(_star_region(problem, res))
                C.log(json.dumps({k: row.get(k) for k in ("problem", "mode", "n", "steps", "wall_s", "l1_density",
                                                             "T2_err", "blip", "cfl_min", "cfl_max")}))
                rows.append(row)
    out = dict(rows=rows)
    if peers:
        out["pyclaw"] = _pyclaw_rows(repeats)
        out["time_to_equal_error"] = _equal_error(rows, out["pyclaw"], variants)
    return out


def _pyclaw_rows(repeats):
    import run_peers

    try:
        import clawpack  # noqa: F401
    except ImportError:
        return dict(status="clawpack not importable: PyClaw rows not measured in this run")
    exact = run_peers.load_exact()
    rows = []
    with tempfile.TemporaryDirectory() as wd:
        for problem in ("sod", "strong"):
            for n in NS:
                walls, r = [], None
                for _ in range(max(1, repeats)):
                    r = run_peers.run_one("clawpack", problem, "roe-mc", n, None, 300, wd, reuse=False)
                    if r.get("wall_s") is not None:
                        walls.append(r["wall_s"])
                run_peers.analyse(r, exact)
                row = dict(problem=problem, solver="pyclaw", scheme="roe-mc", n=n, status=r.get("status"),
                           wall_s=C.median(walls) if walls else None, walls_s=walls, steps=r.get("n_steps"),
                           l1_density=r.get("L1_rho"), T2_err=r.get("T2_err"), blip=r.get("blip"),
                           peer_version=r.get("peer_version"), wall_includes=r.get("wall_includes"))
                C.log(json.dumps({k: row.get(k) for k in ("problem", "n", "wall_s", "l1_density", "T2_err", "blip")}))
                rows.append(row)
    return rows


def _equal_error(rows, claw, variants=("adaptive", "fixed")):
    """diffsph's wall time (each variant's) at each PyClaw row's density L1: log-log interpolation
    between the two diffsph rows whose L1 brackets it (None outside the measured range)."""
    if not isinstance(claw, list):
        return None
    out = []
    for c in claw:
        if c.get("l1_density") is None or c.get("wall_s") is None:
            continue
        e = dict(problem=c["problem"], pyclaw_n=c["n"], pyclaw_l1=c["l1_density"], pyclaw_wall_s=c["wall_s"])
        for mode in variants:
            pts = sorted([(r["l1_density"], r["wall_s"]) for r in rows if r["problem"] == c["problem"]
                          and r["mode"] == mode and r.get("l1_density") and r.get("wall_s")], reverse=True)
            w = None
            for (l_a, w_a), (l_b, w_b) in zip(pts, pts[1:]):
                if l_b <= c["l1_density"] <= l_a:
                    f = math.log(c["l1_density"] / l_a) / math.log(l_b / l_a)
                    w = math.exp(math.log(w_a) + f * (math.log(w_b) - math.log(w_a)))
            if w is None and pts and c["l1_density"] >= pts[0][0]:
                w = pts[0][1]  # coarsest diffsph row already at least as accurate: its wall bounds the time
                e[f"{mode}_bound"] = "upper (coarsest row already more accurate)"
            e[f"diffsph_{mode}_wall_s"] = w
            e[f"{mode}_over_pyclaw"] = None if w is None else w / c["wall_s"]
        out.append(e)
    return out


EXP6_VARIANTS = {
    "fixed": lambda: FIXED["exp6"],
    "adaptive": lambda: ADAPTIVE,
    # two-phase Hancock: the gas pair states from the step's start, moved dt/2 (MUSCL-Hancock); the phases
    # still couple at the lagged mid-point state (core.integrator.step)
    "hancock_adaptive": lambda: HANCOCK + ['numerics.dt_mode="adaptive"', "numerics.cfl=0.9", "numerics.cfl_limit=1.2"],
}


def part_exp6(variants=("fixed", "adaptive"), rounds=1):
    """``exp6_inert`` to 25 ms at the scene's dx, each variant compared with ``fixed``.

    ``rounds`` = 1: one run per variant (wall with compile; ``run_wall_s`` without the first interval's
    compile). ``rounds`` > 1: every variant ``rounds`` times in this process, the order reversed every other
    round; the first run of a variant is its cold one (with compilation), the others warm (compiled code
    reused); the cold speed-up is the ratio of the first runs, the warm one that of the medians of the
    others (side by side in one run)."""
    from diffsph.host import api
    from diffsph.scenes.load import load_scene

    modes = ("fixed",) + tuple(v for v in variants if v != "fixed")
    rows, walls = {}, {m: [] for m in modes}
    for rnd in range(max(1, rounds)):
        for mode in (modes if rnd % 2 == 0 else modes[::-1]):
            ov = EXP6 + EXP6_VARIANTS[mode]()
            cfg = load_scene("exp6_inert", ov)
            t0 = time.perf_counter()
            res = api.run(cfg, check=False)
            wall = time.perf_counter() - t0
            walls[mode].append(wall)
            s = res.summary
            row = dict(mode=mode, overrides=ov, dx=cfg["numerics"]["dx"], cfl=cfg["numerics"]["cfl"],
                       **_res_row(res, dict(wall_s=wall, run_wall_s=res.wall_s, compile_s=res.compile_s)))
            for k in ("p5_Pa", "T5_K", "max_particle_temperature_K", "t_reflection_s", "shock_mach"):
                row[k] = s.get(k)
            if mode not in rows:
                rows[mode] = row
            C.log(json.dumps({k: row.get(k) for k in ("mode", "steps", "p5_Pa", "T5_K", "max_particle_temperature_K",
                                                       "cfl_min", "cfl_max", "error")} | dict(round=rnd, wall_s=wall)))
    if rounds > 1:
        for mode in modes:
            w = walls[mode]
            rows[mode]["walls_s"] = w
            rows[mode]["cold_wall_s"] = w[0]
            rows[mode]["warm_wall_median_s"] = float(statistics.median(w[1:])) if len(w) > 1 else None
    f = rows["fixed"]
    compare = {}
    for mode, a in rows.items():
        if mode == "fixed":
            continue
        cmp = dict(speedup=f["wall_s"] / a["wall_s"], steps_ratio=f["steps"] / max(1, a["steps"]))
        if rounds > 1:
            cmp["speedup_cold"] = f["cold_wall_s"] / a["cold_wall_s"]
            cmp["speedup_warm_median"] = f["warm_wall_median_s"] / a["warm_wall_median_s"]
        for k in ("p5_Pa", "T5_K"):
            if f.get(k) and a.get(k):
                cmp[f"{k}_rel_diff"] = abs(a[k] - f[k]) / abs(f[k])
        if f.get("max_particle_temperature_K") and a.get("max_particle_temperature_K"):
            cmp["max_Td_diff_K"] = a["max_particle_temperature_K"] - f["max_particle_temperature_K"]
        cmp["courant_band_ok"] = bool(a["cfl_min"] is not None and a["cfl_min"] >= 0.8 * a["cfl"]
                                      and a["cfl_max"] <= a["cfl"] * (1 + 1e-12))
        cmp["cfl_min_over_cfl"] = None if a["cfl_min"] is None else a["cfl_min"] / a["cfl"]
        compare[mode] = cmp
    rows["compare"] = compare["adaptive"] if list(compare) == ["adaptive"] else compare
    rows["rounds"] = rounds
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument("--parts", default="riemann,exp6,fit")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--peers", action="store_true", help="also PyClaw Roe/MC (needs clawpack)")
    ap.add_argument("--out", default=OUT)
    ap.add_argument("--adaptive-cfl", type=float, default=None,
                    help="the adaptive rows' cfl (cfl_limit 1.5x it; default 0.5 as in ADAPTIVE)")
    ap.add_argument("--exp6-rounds", type=int, default=1,
                    help="exp6: runs per variant in this process, order alternated (first cold, the rest warm)")
    ap.add_argument("--variants", default="fixed,adaptive",
                    help=f"the diffsph variants, comma-separated: riemann {sorted(VARIANTS)}, exp6 {sorted(EXP6_VARIANTS)}")
    a = ap.parse_args(argv)
    variants = tuple(v for v in a.variants.split(",") if v)
    bad = [v for v in variants if v not in VARIANTS and v not in EXP6_VARIANTS]
    if bad:
        ap.error(f"--variants: unknown {bad}; choose from {sorted(VARIANTS)}")
    if a.adaptive_cfl is not None:
        ADAPTIVE[1:] = [f"numerics.cfl={a.adaptive_cfl!r}", f"numerics.cfl_limit={1.5 * a.adaptive_cfl!r}"]
    import jax

    jax.config.update("jax_enable_x64", True)
    res = C.header(False)
    if os.path.exists(a.out):
        with open(a.out) as f:
            old = json.load(f)
        res.update({k: v for k, v in old.items() if k in ("riemann", "exp6", "fit")})
    parts = a.parts.split(",")
    if "riemann" in parts:
        res["riemann"] = part_riemann(a.repeats, a.peers, tuple(v for v in variants if v in VARIANTS))
        C.write_json(res, a.out)
    if "exp6" in parts:
        res["exp6"] = part_exp6(tuple(v for v in variants if v in EXP6_VARIANTS), a.exp6_rounds)
        C.write_json(res, a.out)
    if "fit" in parts:
        import adaptive_dt_fit

        res["fit"] = adaptive_dt_fit.part_eval(a.repeats)
    res["loadavg_after"] = C.loadavg()
    C.write_json(res, a.out)
    C.log(f"wrote {a.out}")


if __name__ == "__main__":
    main()
