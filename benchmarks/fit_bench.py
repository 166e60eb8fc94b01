#!/usr/bin/env python
"""Costs of fitting: coupled-mode derivatives (forward and reverse mode) against a forward run, with peak
memory; a 1000-point frozen grid against a serial loop; vmapped coupled batches against a serial loop;
and the gradient fit against scipy's Nelder-Mead on the same loss.

Parts (``--parts``, all by default):

``derivs``  On ``fitting/exp6.toml`` (O&H, {c2, T_ign} free, at its start point, Table 3 test 3) at the
            production resolution (the scene's dx = 4 mm: 1445 gas + 80 cloud particles) and at the fit's
            resolution (dx = 8 mm): one coupled evaluation of the stacked residual r (the reactive run of the
            burn window, from the stored inert state to the end of the data window), and its derivatives:

            * ``forward``: r (jitted);
            * ``jacfwd``: ``jax.jacfwd`` of r -- the (m x 2) Jacobian, tangents batched with ``vmap``;
            * ``jvp``: the same Jacobian as one ``jax.jvp`` per parameter in one jitted call (the
              shipped configs' ``polish.jac = "jvp"``);
            * ``fd``: central differences (step 1e-3 relative), the 4 perturbed runs as one ``vmap``
              batch (``jac = "fd"``; not a derivative through the simulation, for comparison);
            * ``rev-step``: ``jax.value_and_grad`` of the loss with ``jax.checkpoint`` per step
              (``fit.remat = "step"``, one stored State per step);
            * ``rev-two_level``: the same with ``jax.checkpoint`` per record *and* per step
              (``fit.remat = "two_level"``: one State per record, a record's steps recomputed).

            Each in a fresh subprocess: ``rss_setup`` = peak resident memory after imports, the inert
            history (from the on-disk cache, filled by a first ``prepare`` child) and the problem set-up;
            then the high-water mark is reset (``/proc/self/clear_refs``) and ``peak_rss`` is the peak over
            compiling and running the measured call (whole process, MiB); ``xla_temp_MiB`` = XLA's
            ``memory_analysis().temp_size_in_bytes`` of the compiled call.  Times: median of ``repeats``
            calls after a warm-up (one call when it takes > 30 s); ``ratio`` = time / forward time.
``grid``    A 1000-point frozen grid (c2 log x T_ign, 40 x 25) on exp6 at the fit's resolution through
            ``diffsph.fit.grid.evaluate_grid`` (batches of 250, vmapped), against a Python loop over a
            jitted single-point loss (50 points timed, rate extrapolated).
``batch``   Coupled runs of a 0.5 ms burn window at the fit's resolution: ``jax.vmap`` over B parameter
            sets (B = 1, 4, 8) against B serial calls; evaluations per second.
``nm``      The exp6 frozen-mode loss (fit's resolution) minimised from the config's start by the fit's LM
            (jacfwd) and by ``scipy.optimize.minimize(method="Nelder-Mead", adaptive=True)`` on the same
            unconstrained coordinates: evaluations (LM nominal: residual 1, Jacobian 1 + p), evaluations
            until Nelder-Mead first comes within 1e-6 (relative) of the LM loss, wall times.

The curves are the synthetic ones of ``fitting/data`` (the measured curves are not public).

Usage: ``python benchmarks/fit_bench.py --out benchmarks/results/fit_costs.json [--quick] [--parts derivs,grid]``
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as C  # noqa: E402

CONFIG = os.path.join(C.ROOT, "fitting", "exp6.toml")


def _rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _reset_peak() -> bool:
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def _problem(dx, extra=()):
    from diffsph.fit.problem import Problem
    from diffsph.fit.config import load_fit_config

    fc = load_fit_config(CONFIG, [f'fit.overrides=["numerics.dx={dx}"]', *extra])
    return Problem(fc).prepare()


def _time(fn, repeats):
    first, times, out = C.timed(fn, repeats, long_s=30.0)
    med = C.median(times)
    return dict(first_s=first, times_s=times, time_s=med, compile_s=max(0.0, first - med)), out


# ----------------------------------------------------------------------------------------------- children

def child_prepare(dx):
    t0 = time.perf_counter()
    prob = _problem(dx)
    e = prob.experiments[0]
    return dict(dx=dx, prepare_s=time.perf_counter() - t0, cached=e.history.cached, inert_wall_s=e.history.wall_s,
                gas_particles=e.setup.meta["particles"], dt_s=e.model.dt, window_steps=e.n_rec * e.history.n_sub,
                t_start_s=e.t0, t_end_s=float(e.history.t[-1]))


def child_deriv(dx, kind, repeats):
    import jax
    import jax.numpy as jnp

    remat = {"rev-step": "step", "rev-two_level": "two_level"}.get(kind, "step")
    prob = _problem(dx, [f'fit.remat="{remat}"'])
    e = prob.experiments[0]
    r = prob.residual_fn("coupled", remat)
    data = prob.data("coupled")
    z = jnp.asarray(prob.space.z0())
    if kind == "forward":
        f = jax.jit(lambda z, d: r(z, d)[0])
    elif kind == "jacfwd":
        f = jax.jit(jax.jacfwd(lambda z, d: r(z, d)[0]))
    elif kind in ("jvp", "fd"):
        f = prob.jac_arg("coupled", kind, 1e-3)  # what the fit's LM gets for jac = "jvp" / "fd" (jitted)
    else:
        f = jax.jit(jax.value_and_grad(lambda z, d: 0.5 * jnp.sum(r(z, d)[0] ** 2)))
    rss_setup = _rss_mib()
    reset = _reset_peak()
    c0 = time.perf_counter()
    compiled = f.lower(z, data).compile()
    aot = time.perf_counter() - c0
    try:
        ma = compiled.memory_analysis()
        temp = ma.temp_size_in_bytes / 2**20
    except Exception:  # noqa: BLE001
        temp = None
    cpu0 = time.process_time()
    tm, out = _time(lambda: jax.block_until_ready(compiled(z, data)), repeats)
    cpu = (time.process_time() - cpu0) / (1 + len(tm["times_s"]))
    leaves = [float(jnp.sum(jnp.abs(a))) for a in jax.tree.leaves(out)]
    return dict(dx=dx, kind=kind, remat=remat, aot_compile_s=aot, cpu_s_per_call=cpu, rss_setup_MiB=rss_setup,
                peak_rss_MiB=_rss_mib(), peak_reset=reset, xla_temp_MiB=temp, steps=e.n_rec * e.history.n_sub,
                gas_particles=e.setup.meta["particles"], finite=all(v == v for v in leaves), **tm)


def child_grid(dx, n_c2, n_T, batch, serial_n):
    import jax
    import jax.numpy as jnp
    import numpy as np

    from diffsph.fit.grid import GridAxis, evaluate_grid, grid_values

    prob = _problem(dx)
    axes = [GridAxis("c2", 1e-6, 1e-4, n_c2, True), GridAxis("T_ign", 680.0, 760.0, n_T)]
    evaluate_grid(prob, axes[:1] + [GridAxis("T_ign", 700.0, 710.0, 2)], batch_size=batch, keep_curves=False)
    res = evaluate_grid(prob, axes, mode="frozen", batch_size=batch, keep_curves=False)
    names, V = grid_values(prob, axes)
    f = prob.theta_loss_fn("frozen", names)
    data = prob.data("frozen")
    one = jax.jit(lambda v, d: f(v, d)[0])
    one(jnp.asarray(V[0]), data).block_until_ready()
    t0 = time.perf_counter()
    vals = [float(one(jnp.asarray(V[i]), data)) for i in range(serial_n)]
    serial = (time.perf_counter() - t0) / serial_n
    agree = float(np.max(np.abs(np.asarray(vals) - res.loss.ravel()[:serial_n]) / np.abs(res.loss.ravel()[:serial_n])))
    s = res.summary()
    return dict(dx=dx, points=res.n_points, batch=res.batch_size, devices=res.n_devices, wall_s=res.wall_s,
                compile_s=res.compile_s, points_per_s=s["points_per_s"], serial_s_per_point=serial,
                serial_points_per_s=1.0 / serial, speedup=s["points_per_s"] * serial, max_rel_diff_vs_serial=agree,
                best=res.best(), finite=s["finite"] == res.n_points)


def child_batch(dx, window_ms, sizes, repeats):
    import dataclasses

    import jax
    import jax.numpy as jnp
    import numpy as np

    from diffsph.fit.experiment import coupled_curve_fn
    from diffsph.fit.experiment import burn_params

    prob = _problem(dx)
    e = prob.experiments[0]
    n_rec = int(round(window_ms * 1e-3 / e.history.dt_rec))
    g = coupled_curve_fn(e.model, e.history.n_sub, n_rec)
    s0 = e.coupled_data()
    base = e.base_params

    def one(th):
        return g(burn_params(base, prob.names, th), s0)

    single = jax.jit(one)
    rows = []
    for B in sizes:
        TH = np.stack([np.array([1.39e-5, 700.0 + 2.0 * k]) for k in range(B)])
        vm = jax.jit(jax.vmap(one))
        tv, outv = _time(lambda: jax.block_until_ready(vm(jnp.asarray(TH))), repeats)

        def serial():
            return [jax.block_until_ready(single(jnp.asarray(t))) for t in TH]

        ts, outs = _time(serial, repeats)
        err = float(np.max(np.abs(np.asarray(outv) - np.stack([np.asarray(o) for o in outs]))))
        rows.append(dict(B=B, vmap_s=tv["time_s"], serial_s=ts["time_s"], vmap_evals_per_s=B / tv["time_s"],
                         serial_evals_per_s=B / ts["time_s"], speedup=ts["time_s"] / tv["time_s"],
                         vmap_compile_s=tv["compile_s"], max_abs_diff=err))
    return dict(dx=dx, window_ms=window_ms, steps=n_rec * e.history.n_sub, rows=rows)


def child_nm(dx, max_nm):
    return dict(dx=dx, **C.lm_vs_nelder_mead(_problem(dx), max_lm=100, max_nm=max_nm))


CHILDREN = dict(prepare=child_prepare, deriv=child_deriv, grid=child_grid, batch=child_batch, nm=child_nm)


# ----------------------------------------------------------------------------------------------- driver

def _child(name, *args, timeout=3000):
    code = ["--child", name, json.dumps(args)]
    rc, out, err, sec = C.run_python([os.path.abspath(__file__)] + code, timeout=timeout)
    if rc != 0:
        return dict(status="failed", rc=rc, seconds=sec, detail=C.last_lines(err or out, 6))
    try:
        d = json.loads(out.strip().splitlines()[-1])
    except (ValueError, IndexError):
        return dict(status="failed", rc=rc, seconds=sec, detail=C.last_lines(out + err, 6))
    d.update(status="ok", seconds=sec)
    return d


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=os.path.join(C.HERE, "results", "fit_costs.json"))
    ap.add_argument("--quick", action="store_true", help="coarse resolution (dx = 16 mm) and small grids")
    ap.add_argument("--parts", default="derivs,grid,batch,nm")
    ap.add_argument("--dx", default=None, help="comma-separated resolutions for derivs (default 4e-3,8e-3)")
    ap.add_argument("--kinds", default="forward,jvp,jacfwd,fd,rev-step,rev-two_level")
    ap.add_argument("--skip", default="4e-3:rev-step",
                    help="dx:kind pairs not run (default: per-step checkpointing at production resolution, whose "
                         "stored States, ~7 GB by the dx = 8 mm figure, do not fit beside other jobs)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("args", nargs="?", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        print(json.dumps(CHILDREN[a.child](*json.loads(a.args))))
        return 0
    parts = a.parts.split(",")
    fit_dx = "16e-3" if a.quick else "8e-3"
    dxs = a.dx.split(",") if a.dx else (["16e-3"] if a.quick else ["4e-3", "8e-3"])
    rep = 1 if a.quick else a.repeats
    out = dict(C.header(a.quick), config="fitting/exp6.toml", failed=[])
    if os.path.exists(a.out):  # keep the parts not rerun
        try:
            with open(a.out) as f:
                old = json.load(f)
            for k in ("derivs", "grid", "batch", "nm"):
                if k in old and k not in parts:
                    out[k] = old[k]
                    out.setdefault("kept_from_earlier_run", []).append(k)
        except ValueError:
            pass
    if "derivs" in parts:
        rows = {}
        for dx in dxs:
            C.log(f"[fit] prepare dx={dx}")
            rows[dx] = dict(prepare=_child("prepare", dx))
            skip = {tuple(x.split(":")) for x in a.skip.split(",") if x}
            for kind in a.kinds.split(","):
                if (dx, kind) in skip:
                    rows[dx][kind] = dict(status="skipped", detail="--skip")
                    continue
                C.log(f"[fit] {kind} dx={dx}")
                rows[dx][kind] = _child("deriv", dx, kind, rep)
                if rows[dx][kind]["status"] not in ("ok", "skipped"):
                    out["failed"].append(f"derivs.{dx}.{kind}")
            fwd = rows[dx].get("forward", {}).get("time_s")
            for kind, d in rows[dx].items():
                if fwd and isinstance(d, dict) and d.get("time_s"):
                    d["ratio_to_forward"] = d["time_s"] / fwd
        out["derivs"] = rows
    if "grid" in parts:
        C.log("[fit] grid")
        out["grid"] = _child("grid", fit_dx, 10 if a.quick else 40, 10 if a.quick else 25, 100 if a.quick else 250,
                             20 if a.quick else 50)
    if "batch" in parts:
        C.log("[fit] batch")
        out["batch"] = _child("batch", fit_dx, 0.1 if a.quick else 0.5, [1, 4] if a.quick else [1, 4, 8], rep)
    if "nm" in parts:
        C.log("[fit] nelder-mead")
        out["nm"] = _child("nm", fit_dx, 400 if a.quick else 2000)
    for k in ("grid", "batch", "nm"):
        if k in parts and out.get(k, {}).get("status") != "ok":
            out["failed"].append(k)
    out["loadavg_after"] = C.loadavg()
    bad = C.write_json(out, a.out)
    C.log(f"[fit] wrote {a.out}" + (f" (non-finite: {bad})" if bad else ""))
    return 1 if out["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
