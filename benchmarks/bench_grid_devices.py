#!/usr/bin/env python
"""Grid throughput over JAX devices: a vmapped batch of burn-parameter evaluations, sharded.

Three grids (``--sources``):

``fit-frozen``  the fitting issue's loss landscape, ``diffsph.fit.grid.evaluate_grid(mode="frozen")`` on
                ``fitting/exp6.toml`` (c2 on a log axis x T_ign, 4096 points in batches of 1024, diffsph grid's frozen default): every
                point integrates the burn ODEs over the stored inert history and fits scale/baseline.
                Its batches go through ``diffsph.fit.sharding.map_batches``. Throughput is the grid's own
                ``points_per_s`` (since issue 17: all points over the evaluation time, the batch
                function compiled ahead of time and timed apart; the results of earlier runs used
                the points after the first batch over the time after it), median over the timed calls; the inert history (``prepare_s``) is computed
                once (disk cache) and not counted.
``fit-coupled`` the same loss in ``coupled`` mode (two batches of ``--coupled-batch`` = 8 points, c2 x T_ign, at
                ``--coupled-dx`` = 16 mm): every point is the reactive SPH run of the burn window; the
                grid a user runs when the frozen model is not good enough. Throughput = the grid's own
                ``points_per_s`` (the evaluation time, the compile timed apart); one warm-up call, one timed.
``simulate``    a batch of ``BurnParams`` (K on a log grid x T_ign, the other four at their defaults)
                through a short ``integrator.simulate`` of ``exp6_inert`` with the O&H burn model and
                smooth ignition (dx = 2 cm, S fixed steps; each evaluation returns the final mean particle
                temperature and the remaining particle mass fraction); ``jax.jit(jax.vmap(...))`` with
                in/out shardings; throughput = batch / median call time.

How it is spread: a 1-D ``jax.sharding.Mesh`` over ``jax.devices()`` with axis ``"batch"``, the
parameter batch placed with ``NamedSharding(mesh, PartitionSpec("batch"))``, shared inputs replicated,
so each device runs its slice of the batch with no communication. On a CPU host, ``XLA_FLAGS=--xla_force_host_platform_device_count=D`` (set before JAX is
imported) makes D host devices; on a GPU host there is one device per GPU.

Measurement: the same script in fresh subprocesses, with D = 1 and D = 2, one after the other in the
same invocation. Each warms up (compile), then times ``repeats`` calls. ``cpu_per_wall`` is the
process's CPU time (all threads) over the wall time of the timed calls: on an idle 2-core machine a
perfect split reads ~2 for D = 2, and a value near 1 means the process could only get one core's worth
(the machine was shared) -- then no split can reach 2x. Target: D=2 / D=1 >= 1.6.

Threads (``--threads``). By default XLA:CPU runs each device's large element-wise ops on a thread pool
over all cores, so on this 2-core host *one* device of the frozen grid already uses 1.5-1.8 cores and
two devices can add only what is left. ``--threads default,pinned`` measures every source twice: with
XLA's default threading (rows ``grid-SRC-dD``) and with the process confined to D cores for D devices
(``os.sched_setaffinity`` in the child before JAX starts; rows ``grid-SRC-pin-dD``), where the device
count is the only source of parallelism -- the scaling of the sharding itself. Both ratios are
reported; neither replaces the other. (XLA's own knobs, ``--xla_cpu_multi_thread_eigen=false
intra_op_parallelism_threads=1``, did not confine jax 0.10.2 here: cpu/wall stayed 1.50 with one
device; hence the affinity.)

Usage: ``python benchmarks/bench_grid_devices.py --out results/grid.json [--quick] [--devices 1,2]``
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as C  # noqa: E402


def _timed_cpu(call, repeats):
    """C.timed plus the process CPU time (all threads) of the timed calls."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = call()
    first = time.perf_counter() - t0
    times, cpu = [], 0.0
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = call()
        times.append(time.perf_counter() - t0)
        cpu += time.process_time() - c0
    return first, times, cpu, out


def child_simulate(batch, steps, dx, repeats):
    import dataclasses

    import jax
    import jax.numpy as jnp
    import numpy as np
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    from diffsph.core import integrator
    from diffsph.burn import BurnParams
    from diffsph.scenes.load import load_scene
    from diffsph.scenes import build

    devices = jax.devices()
    nd = len(devices)
    cfg = load_scene("exp6_inert", ["burn.model=oh", "burn.ignition=smooth", f"numerics.dx={dx!r}"])
    setup = build(cfg)
    model = dataclasses.replace(setup.model, n_sub=int(steps), n_rec=1, n_snap=1)
    state0 = setup.state
    m0 = jnp.sum(state0.dust.m)
    dtype = state0.gas.x.dtype

    # the grid: K (log) x T_ign (linear); batch = nK * nT
    nT = 2 if batch % 2 == 0 else 1
    nK = batch // nT
    K = np.geomspace(5e4, 5e5, nK)
    T = np.linspace(650.0, 800.0, nT)
    KK, TT = np.meshgrid(K, T, indexing="ij")
    p0 = setup.params
    grid = BurnParams(*(np.full(batch, float(getattr(p0, f)), dtype=np.float64) for f in BurnParams._fields))
    grid = grid._replace(K=KK.ravel(), T_ign=TT.ravel())
    grid = jax.tree.map(lambda a: jnp.asarray(a, dtype), grid)

    def one(p):
        final, _, _, _ = integrator.simulate(state0, p, model)
        return jnp.stack([jnp.mean(final.dust.T), jnp.sum(final.dust.m) / m0])

    mesh = Mesh(np.array(devices), ("batch",))
    shard = NamedSharding(mesh, PartitionSpec("batch"))
    fn = jax.jit(jax.vmap(one), in_shardings=(shard,), out_shardings=shard)
    grid = jax.device_put(grid, shard)

    def call():
        out = fn(grid)
        jax.block_until_ready(out)
        return out

    first, times, cpu, out = _timed_cpu(call, repeats)
    med = C.median(times) if times else first
    vals = np.asarray(out)
    placed = sorted({str(d) for d in out.sharding.device_set})
    return dict(source="simulate", grid_source="benchmark-side jit(vmap(integrator.simulate)), NamedSharding",
                devices=nd, out_devices=placed, batch=batch, points=batch, steps=steps, dx=dx, first_s=first,
                run_s=med, times_s=times, compile_s=max(0.0, first - med) if times else None,
                cpu_per_wall=(cpu / sum(times)) if times else None, evals_per_s=batch / med,
                gas_particles=setup.meta["particles"], cloud_particles=setup.meta["cloud_particles"],
                finite=bool(np.all(np.isfinite(vals))), sample=vals[:2].tolist())


def child_fit_frozen(points, batch, repeats):
    """The fitting issue's frozen-mode loss grid (fitting/exp6.toml: c2 (log) x T_ign)."""
    import jax
    import numpy as np

    from diffsph.fit.problem import Problem
    from diffsph.fit.config import load_fit_config
    from diffsph.fit.grid import GridAxis, evaluate_grid

    devices = jax.devices()
    t0 = time.perf_counter()
    problem = Problem(load_fit_config(os.path.join(C.ROOT, "fitting", "exp6.toml"))).prepare()
    prep = time.perf_counter() - t0
    nT = 16
    axes = [GridAxis("c2", 1e-6, 1e-4, max(1, points // nT), True), GridAxis("T_ign", 680.0, 760.0, nT)]
    rates, walls, cpus, comp = [], [], [], []
    res = None
    for i in range(repeats + 1):  # every evaluate_grid call compiles its own jit; the first is a warm-up
        c0 = time.process_time()
        res = evaluate_grid(problem, axes, mode="frozen", batch_size=batch, keep_curves=False)
        cpu = time.process_time() - c0
        if i == 0:
            continue
        sm = res.summary()
        rates.append(sm["points_per_s"])
        walls.append(res.wall_s)
        comp.append(res.compile_s)
        cpus.append(cpu / res.wall_s)
    L = np.asarray(res.loss)
    return dict(source="fit-frozen", grid_source="diffsph.fit.grid.evaluate_grid(mode='frozen') "
                "via diffsph.fit.sharding.map_batches", devices=len(devices), n_devices_used=res.n_devices,
                points=int(L.size), batch=res.batch_size, prepare_s=prep, wall_s=C.median(walls), times_s=walls,
                compile_s=C.median(comp), evals_per_s=C.median(rates), rates=rates, cpu_per_wall=C.median(cpus),
                finite=bool(np.all(np.isfinite(L))), best=res.best())


def child_fit_coupled(points, batch, repeats, dx):
    """The fitting issue's coupled-mode loss grid (fitting/exp6.toml at dx: every point is the reactive
    SPH run of the burn window from the stored inert state), through the same evaluate_grid."""
    import jax
    import numpy as np

    from diffsph.fit.problem import Problem
    from diffsph.fit.config import load_fit_config
    from diffsph.fit.grid import GridAxis, evaluate_grid

    devices = jax.devices()
    t0 = time.perf_counter()
    fc = load_fit_config(os.path.join(C.ROOT, "fitting", "exp6.toml"), [f'fit.overrides=["numerics.dx={dx!r}"]'])
    problem = Problem(fc).prepare()
    prep = time.perf_counter() - t0
    nT = 2
    axes = [GridAxis("c2", 5e-6, 5e-5, max(1, points // nT), True), GridAxis("T_ign", 720.0, 740.0, nT)]
    # grid order is c2-major: the two batches are c2[:n/2] x T and c2[n/2:] x T
    rates, walls, cpus = [], [], []
    res = None
    for i in range(repeats + 1):  # the first call warms XLA's caches (every evaluate_grid call re-jits)
        c0 = time.process_time()
        res = evaluate_grid(problem, axes, mode="coupled", batch_size=batch, keep_curves=False)
        cpu = time.process_time() - c0
        if i == 0 and repeats > 0:
            continue
        sm = res.summary()  # points_per_s: the batches after the first (compiling) one
        walls.append(res.wall_s)
        rates.append(sm["points_per_s"])
        cpus.append(cpu / res.wall_s)
    L = np.asarray(res.loss)
    return dict(source="fit-coupled", grid_source="diffsph.fit.grid.evaluate_grid(mode='coupled') "
                "via diffsph.fit.sharding.map_batches (one batch: points = batch)", devices=len(devices),
                n_devices_used=res.n_devices, points=int(L.size), batch=res.batch_size, dx=dx, prepare_s=prep,
                wall_s=C.median(walls), times_s=walls, evals_per_s=C.median(rates), rates=rates,
                cpu_per_wall=C.median(cpus), finite=bool(np.all(np.isfinite(L))))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--devices", default="1,2")
    ap.add_argument("--sources", default=None, help="fit-frozen,fit-coupled,simulate (quick: simulate)")
    ap.add_argument("--batch", type=int, default=None, help="simulate: evaluations per call (16; quick 4)")
    ap.add_argument("--steps", type=int, default=None, help="simulate: steps per evaluation (300; quick 40)")
    ap.add_argument("--dx", type=float, default=None, help="simulate: gas spacing [m] (2e-2; quick 4e-2)")
    ap.add_argument("--points", type=int, default=4096, help="fit-frozen: grid points (four batches)")
    ap.add_argument("--fit-batch", type=int, default=1024, help="fit-frozen: points per compiled batch (diffsph grid's frozen default)")
    ap.add_argument("--coupled-batch", type=int, default=8, help="fit-coupled: points per batch (two batches)")
    ap.add_argument("--coupled-dx", type=float, default=16e-3, help="fit-coupled: the fit's resolution [m]")
    ap.add_argument("--repeats", type=int, default=None, help="timed calls after the warm-up (3; quick 1)")
    ap.add_argument("--threads", default=None, help="default,pinned: XLA's own threading and/or the process confined "
                    "to as many cores as devices (full: default,pinned; quick: default)")
    ap.add_argument("--timeout", type=float, default=1800.0)
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    batch = a.batch or (4 if a.quick else 16)
    steps = a.steps or (40 if a.quick else 300)
    dx = a.dx or (4e-2 if a.quick else 2e-2)
    reps = a.repeats if a.repeats is not None else (1 if a.quick else 3)
    if a.child:
        cores = os.environ.get("DIFFSPH_BENCH_CORES")
        if cores:  # before JAX starts its thread pools
            avail = sorted(os.sched_getaffinity(0))
            if len(avail) < int(cores):
                raise SystemExit(f"DIFFSPH_BENCH_CORES={cores} but only {len(avail)} cores are available")
            os.sched_setaffinity(0, set(avail[: int(cores)]))
        if a.child == "simulate":
            row = child_simulate(batch, steps, dx, reps)
        elif a.child == "fit-coupled":
            row = child_fit_coupled(2 * a.coupled_batch, a.coupled_batch, min(reps, 1), a.coupled_dx)
        else:
            row = child_fit_frozen(a.points, a.fit_batch, reps)
        row["xla_flags"] = os.environ.get("XLA_FLAGS", "")
        row["cores"] = len(os.sched_getaffinity(0))
        print(json.dumps(row))
        return 0
    if not a.out:
        ap.error("--out is required")
    sources = (a.sources or ("simulate" if a.quick else "fit-frozen,fit-coupled,simulate")).split(",")
    out = C.header(a.quick)
    out.update(benchmark="grid_devices", definitions=__doc__, batch=batch, steps=steps, dx=dx, repeats=reps,
               fit_points=a.points, fit_batch=a.fit_batch, sources=sources, rows=[], speedup={})
    here = os.path.abspath(__file__)
    threads = (a.threads or ("default" if a.quick else "default,pinned")).split(",")
    if any(t not in ("default", "pinned") for t in threads):
        ap.error(f"--threads: {a.threads!r} (choose from default, pinned)")
    out["threads"] = threads
    for src in sources:
        for th in threads:
            tag = "" if th == "default" else "-pin"
            for d in [int(x) for x in a.devices.split(",")]:
                flags = (os.environ.get("XLA_FLAGS", "") + f" --xla_force_host_platform_device_count={d}").strip()
                env = {"XLA_FLAGS": flags, "JAX_PLATFORMS": "cpu"}
                if th == "pinned":
                    env["DIFFSPH_BENCH_CORES"] = str(d)
                C.log(f"[grid] {src}, {d} device(s), threads {th}: XLA_FLAGS={flags}")
                la = C.loadavg()
                rc, so, se, sec = C.run_python([here, "--child", src, "--batch", str(batch), "--steps", str(steps),
                                                "--dx", repr(dx), "--points", str(a.points), "--fit-batch",
                                                str(a.fit_batch), "--repeats", str(reps),
                                                "--coupled-batch", str(a.coupled_batch), "--coupled-dx", repr(a.coupled_dx)],
                                               env_extra=env, timeout=a.timeout)
                row = dict(id=f"grid-{src}{tag}-d{d}", source=src, threads=th, requested_devices=d, subprocess_s=sec,
                           loadavg_before=la, loadavg_after=C.loadavg())
                line = [l for l in so.splitlines() if l.startswith("{")]
                if rc == 0 and line:
                    row.update(json.loads(line[-1]))
                else:
                    row.update(finite=False, failure=f"exit {rc}: {C.last_lines(se)}")
                C.log(f"[grid]   {row.get('evals_per_s')} evals/s, cpu/wall {row.get('cpu_per_wall')} "
                      f"{row.get('failure', '')}")
                out["rows"].append(row)
            r = {row["requested_devices"]: row for row in out["rows"] if row["source"] == src and row["threads"] == th}
            if 1 in r and 2 in r and r[1].get("evals_per_s") and r[2].get("evals_per_s"):
                sp = r[2]["evals_per_s"] / r[1]["evals_per_s"]
                key = src if th == "default" else f"{src} (cores = devices)"
                out["speedup"][key] = dict(id=f"grid-{src}{tag}-speedup", ratio_2_over_1=sp, target=1.6,
                                           meets_target=sp >= 1.6, threads=th)
    out["loadavg_after"] = C.loadavg()
    failed = [row["id"] for row in out["rows"] if not row.get("finite")]
    out["failed"] = failed
    bad = C.write_json(out, a.out)
    C.log(f"[grid] wrote {a.out}; speedup {out['speedup']}")
    return 1 if (failed or bad) else 0


if __name__ == "__main__":
    sys.exit(main())
