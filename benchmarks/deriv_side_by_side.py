#!/usr/bin/env python
"""Forward run and Jacobians of the exp6 coupled residual, side by side in one process.

``fit_bench.py --parts derivs`` times each derivative in a fresh process; on a shared 2-core host those
single calls scatter by 10-30 % between processes. This script compiles the forward residual and
the chosen Jacobians (``jax.jacfwd``, the 2 x ``jax.jvp`` kind, central differences) once, then calls
them interleaved ``--repeats`` times and reports medians and ratios from the same process -- the
figure to compare two versions of the code by.
``--src PATH`` imports diffsph from another checkout (e.g. a ``git worktree`` of an older commit), so a
before/after pair is two invocations one after the other. Also prints checksums (sums of the curve and
of each Jacobian column, 17 digits) to compare the arithmetic of two versions.

    python benchmarks/deriv_side_by_side.py --dx 4e-3 --repeats 3 [--kinds jacfwd,jvp2,fd] [--src DIR] [--out F]
"""
from __future__ import annotations

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dx", default="4e-3")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--kinds", default="jacfwd,jvp2",
                    help="besides the forward run: jacfwd, jvp2 (2 x jax.jvp), fd (central differences, vmapped)")
    ap.add_argument("--src", default=None, help="a checkout whose src/ provides diffsph (default: this one)")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "deriv_side_by_side.json"))
    a = ap.parse_args(argv)
    if a.src:
        sys.path.insert(0, os.path.join(os.path.abspath(a.src), "src"))
    sys.path.insert(0, HERE)
    import jax
    import jax.numpy as jnp

    jax.config.update("jax_enable_x64", True)
    import diffsph
    import _common as C
    import fit_bench as FB

    src = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(diffsph.__file__))))
    if a.src and os.path.abspath(a.src) != src:
        raise SystemExit(f"diffsph was imported from {src}, not from --src {a.src}")
    prob = FB._problem(a.dx)
    data, z = prob.data("coupled"), jnp.asarray(prob.space.z0())
    r = prob.residual_fn("coupled", "none")
    kinds = dict(jacfwd=lambda: jax.jit(jax.jacfwd(lambda z, d: r(z, d)[0])),
                 jvp2=lambda: prob.jac_arg("coupled", "jvp", 1e-3),
                 fd=lambda: prob.jac_arg("coupled", "fd", 1e-3))
    fns = dict(forward=jax.jit(lambda z, d: r(z, d)[0]))
    for k in a.kinds.split(","):
        if k not in kinds:
            ap.error(f"unknown kind {k!r}; known: {', '.join(kinds)}")
        fns[k] = kinds[k]()
    comp = {k: f.lower(z, data).compile() for k, f in fns.items()}
    outs = {k: jax.block_until_ready(c(z, data)) for k, c in comp.items()}
    checks = dict(curve_sum=float(jnp.sum(outs["forward"])),
                  **{f"{k}_column_sums": [float(v) for v in jnp.sum(outs[k], axis=0)] for k in outs if k != "forward"})
    times = {k: [] for k in comp}
    for _ in range(a.repeats):
        for k, c in comp.items():
            t0 = time.perf_counter()
            jax.block_until_ready(c(z, data))
            times[k].append(time.perf_counter() - t0)
    med = {k: C.median(v) for k, v in times.items()}
    import subprocess

    git = subprocess.run(["git", "-C", src, "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    row = dict(src=src, git=git or "?", dx=float(a.dx), repeats=a.repeats, times_s=times,
               median_s=med, ratio_to_forward={k: med[k] / med["forward"] for k in med}, checksums=checks,
               steps=prob.experiments[0].n_rec * prob.experiments[0].history.n_sub)
    out = dict(C.header(False), rows=[])
    if os.path.exists(a.out):
        import json

        with open(a.out) as f:
            out["rows"] = json.load(f).get("rows", [])
    out["rows"].append(dict(row, date=C.now_iso(), loadavg=C.loadavg()))
    C.write_json(out, a.out)
    print("%s dx=%s %s ratios %s" % (src, a.dx, {k: round(v, 3) for k, v in med.items()},
                                     {k: round(v, 2) for k, v in row["ratio_to_forward"].items()}))
    print("checksums %r" % (checks,))
    return 0


if __name__ == "__main__":
    sys.exit(main())
