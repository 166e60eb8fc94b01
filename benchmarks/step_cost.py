r"""Where the coupled exp6 evaluation spends its time (issue 18 item 2; issue 14 item 6).

At the fit's resolution (``fitting/exp6.toml``: dx = 8 mm, 722 gas particles, 80 parcels, fixed step) a
coupled evaluation is ~15 000 steps of the two-phase reactive step, and a step on ~800 particles costs
what its operations cost, not what its arithmetic does. Measured here, all in one process, interleaved,
minimum and median of ``--repeats`` calls after a compiling call:

* ``step``: microseconds per step of a ``--records``-record window from the coupled start state, for the
  gas alone (the same particles, no cloud), the inert two-phase step and the reactive one;
* ``batch``: the 4-run batch of a central-difference Jacobian (2 parameters) as ``vmap`` and as
  ``lax.map``, against 4 single runs (:data:`diffsph.fit.problem.FD_BATCH`);
* ``fit``: the fit's own coupled residual and its central-difference Jacobian (``Problem.jac_arg``), first
  call (compile + run) and then per call.

``--against PATH``: run the same measurement with another checkout's ``src`` and its copy of the config (e.g.
a ``git worktree`` of an older commit) in a subprocess, alternating with this one ``--rounds`` times, and write both with their
ratios -- the side-by-side figure a change is judged by on a shared machine.

Writes ``results/step_cost.json`` (``--tag`` a suffix). The curves are synthetic (fitting/README.md).

    python benchmarks/step_cost.py                             # ~3 min on 2 cores
    git worktree add /tmp/base <ref> && python benchmarks/step_cost.py --against /tmp/base
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)


def _times(fn, repeats):
    import jax
    t = time.perf_counter()
    jax.block_until_ready(fn())
    first = time.perf_counter() - t
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        out.append(time.perf_counter() - t)
    return first, out


def measure(config: str, records: int, repeats: int) -> dict:
    """The figures of one checkout (the one importable as ``diffsph``)."""
    import jax
    import jax.numpy as jnp
    import numpy as np
    jax.config.update("jax_enable_x64", True)
    import diffsph
    from diffsph.core import integrator
    from diffsph.fit import experiment as ex
    from diffsph.fit.config import load_fit_config
    from diffsph.fit.problem import Problem

    fc = load_fit_config(config)
    prob = Problem(fc).prepare()
    e = prob.experiments[0]
    if e.history.adaptive:
        raise SystemExit("step_cost: the config's coupled runs have adaptive steps; this measures fixed ones")
    s0 = e.coupled_data()
    names = tuple(fc.names)
    z = jnp.asarray(prob.space.z0())  # the config's start values
    values = jnp.asarray(prob.space.theta_of(z))
    params = ex.burn_params(e.base_params, names, values)
    m, nsub = e.model, e.history.n_sub
    n = nsub * records
    out = dict(diffsph=os.path.dirname(diffsph.__file__), particles=int(e.setup.meta["particles"]),
               cloud_particles=int(e.setup.meta["cloud_particles"]), dt_s=float(m.dt), steps=n,
               coupled_window_steps=int(e.window_steps()))

    fns = {}
    gas_state = s0._replace(dust=None, mem=s0.mem._replace(ad=None, dTd=None))
    gas_model = dataclasses.replace(m, dust=None, burn=None)
    fns["gas_only"] = (jax.jit(lambda p, s: integrator._scan_steps(s, p, gas_model, n).gas.u), gas_state)
    inert = dataclasses.replace(m, burn=None)
    fns["two_phase_inert"] = (jax.jit(lambda p, s: integrator._scan_steps(s, p, inert, n).gas.u), s0)
    w = lambda p, s: ex.window_rates(s, p, m, nsub, records, e.observable, "step")[0]  # noqa: E731
    fns["reactive"] = (jax.jit(w), s0)
    P4 = jax.tree.map(lambda a: jnp.stack([a * (1 + 1e-3 * i) for i in range(4)]), params)
    batch = {"vmap4": jax.jit(jax.vmap(w, in_axes=(0, None))),
             "map4": jax.jit(lambda P, s: jax.lax.map(lambda p: w(p, s), P))}
    res = {k: _times(lambda f=f, s=s: f(params, s), repeats) for k, (f, s) in fns.items()}
    res.update({k: _times(lambda f=f: f(P4, s0), repeats) for k, f in batch.items()})
    out["step_us"] = {k: dict(min=1e6 * min(v[1]) / n, median=1e6 * float(np.median(v[1])) / n)
                      for k, v in res.items() if k in fns}
    one = min(res["reactive"][1])
    out["batch4"] = {k: dict(min_s=min(res[k][1]), x_one_run=min(res[k][1]) / one) for k in batch}

    data = prob.data("coupled")
    r = jax.jit(prob.residual_fn("coupled"))
    J = prob.jac_arg("coupled", "fd")
    fr = _times(lambda: r(z, data), repeats)
    fj = _times(lambda: J(z, data), repeats)
    out["fit"] = dict(residual=dict(first_s=fr[0], min_s=min(fr[1]), median_s=float(np.median(fr[1]))),
                      fd_jacobian=dict(first_s=fj[0], min_s=min(fj[1]), median_s=float(np.median(fj[1]))),
                      fd_over_residual=min(fj[1]) / min(fr[1]))
    return out


def main(argv=None):
    import _common as C

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default=os.path.join(ROOT, "fitting", "exp6.toml"))
    ap.add_argument("--records", type=int, default=40, help="records of the per-step windows")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--against", default="", help="another checkout (its src/ is imported in a subprocess)")
    ap.add_argument("--rounds", type=int, default=2, help="with --against: alternations of the two")
    ap.add_argument("--tag", default="")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        print(json.dumps(measure(a.config, a.records, a.repeats)))
        return 0
    out = dict(C.header(False), benchmark="step_cost", definitions=__doc__, config=os.path.relpath(a.config, ROOT))
    # each checkout reads its own copy of the config (an older one may not know a newer setting)
    sides = {"this": ROOT}
    if a.against:
        sides["against"] = os.path.abspath(a.against)
    rel = os.path.relpath(os.path.abspath(a.config), ROOT)
    runs = {k: [] for k in sides}
    for rnd in range(a.rounds if a.against else 1):
        for k, root in sides.items():
            env = dict(os.environ, PYTHONPATH=os.path.join(root, "src"))
            p = subprocess.run([sys.executable, os.path.abspath(__file__), "--worker", "--config", os.path.join(root, rel),
                                "--records", str(a.records), "--repeats", str(a.repeats)],
                               capture_output=True, text=True, env=env, cwd=root)
            if p.returncode != 0:
                sys.stderr.write(p.stderr[-3000:])
                raise SystemExit(f"step_cost: the {k} worker failed (exit {p.returncode})")
            runs[k].append(json.loads(p.stdout.strip().splitlines()[-1]))
            C.log(f"round {rnd} {k}: reactive {runs[k][-1]['step_us']['reactive']['min']:.1f} us/step, "
                  f"fd jacobian {runs[k][-1]['fit']['fd_jacobian']['min_s']:.2f} s")
    out["runs"] = runs

    def best(rs, path):
        vals = []
        for r in rs:
            v = r
            for p in path:
                v = v[p]
            vals.append(v)
        return min(vals)

    keys = [("step_us", "reactive", "min"), ("step_us", "two_phase_inert", "min"), ("step_us", "gas_only", "min"),
            ("fit", "residual", "min_s"), ("fit", "fd_jacobian", "min_s"), ("fit", "fd_jacobian", "first_s")]
    out["summary"] = {"/".join(k): {s: best(runs[s], k) for s in sides} for k in keys}
    if a.against:
        for k, v in out["summary"].items():
            v["this_over_against"] = v["this"] / v["against"]
    out["loadavg_after"] = C.loadavg()
    tail = f"_{a.tag}" if a.tag else ""
    C.write_json(out, os.path.join(HERE, "results", f"step_cost{tail}.json"))
    for k, v in out["summary"].items():
        C.log(k, {kk: round(vv, 4) for kk, vv in v.items()})
    return 0


if __name__ == "__main__":
    sys.exit(main())
