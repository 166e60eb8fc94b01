#!/usr/bin/env python
"""Which part of the coupled run makes forward-mode AD and finite differences of the fit loss disagree?

The attribution half of the roughness study (issue 14 item 1), at the test resolution (dx = 16 mm, the
fit-test config of ``tests/test_fit_driver.write_config``: exp6, O&H, data fitting/data/exp6_synthetic.csv,
which are SYNTHETIC), cheap enough to switch one candidate source at a time. At the point
(c2, T_ign) = (1.39e-5 s, 725 K) and for each variant (:data:`VARIANTS`: fit-config overrides):

* ``ad``: the loss gradient by ``jax.jacfwd``;
* ``fd``: central differences of the loss in T_ign at relative steps 1e-8 ... 3e-3 (one vmapped batch),
  each as (FD - AD) / AD;
* ``line``: the loss on 41 points over T_ign (1 +- 2e-4) (+-0.145 K, about +-0.2 sigma of the shipped
  fit) and the largest deviation from a least-squares quadratic (in L = chi^2 / 2).

A smooth loss shows (FD - AD)/AD falling like step^2 (truncation: the frozen row, measured 1.5e-4 at
1e-4 and 1.5e-2 at 1e-3); a discontinuity (a discrete event inside the run that moves with T_ign) shows
large errors at small steps and a steady gap at larger ones; kinks show errors growing with the step.

    python benchmarks/roughness_sources.py                      # all variants, ~12 min on 2 cores
    python benchmarks/roughness_sources.py --variants frozen gas_density

Writes ``results/roughness_sources.json``.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(ROOT, "tests"))

DX = "numerics.dx=16e-3"


def _scene(*extra):
    return ["fit.overrides=" + json.dumps([DX, *extra])]


#: variant -> (mode, fit-config overrides)
VARIANTS = {
    "frozen": ("frozen", []),  # the frozen-gas model: no gas response at all
    "shipped": ("coupled", []),
    "no_latch": ("coupled", ["burn.latch=false"]),
    "no_exposure": ("coupled", ["fit.exposure=0.0"]),
    "sorted_order": ("coupled", _scene("numerics.cloud_order=sorted")),
    "gas_density": ("coupled", _scene("numerics.cloud_density=gas")),
    "gas_density_first_order": ("coupled", _scene("numerics.cloud_density=gas", "numerics.second_order=false")),
}
STEPS = (1e-8, 1e-7, 1e-6, 1e-5, 3e-5, 1e-4, 3e-4, 1e-3, 3e-3)
CENTRE = (1.39e-5, 725.0)


def measure(name, mode, over, workdir):
    import jax
    import jax.numpy as jnp
    import numpy as np

    from diffsph.fit import config as fitconfig
    from diffsph.fit import driver
    from test_fit_driver import write_config

    d = os.path.join(workdir, name)
    os.makedirs(d, exist_ok=True)
    from pathlib import Path

    fc = fitconfig.load_fit_config(write_config(Path(d)), over)
    prob = driver.Problem(fc).prepare()
    f, data = prob.theta_loss_fn(mode), prob.data(mode)
    th0 = np.asarray(CENTRE)
    L1 = lambda th: f(th[None, :], data)[0]
    t0 = time.perf_counter()
    g = np.asarray(jax.jit(jax.jacfwd(L1))(jnp.asarray(th0)))
    t_ad = time.perf_counter() - t0
    i = 1  # T_ign
    pts = []
    for e in STEPS:
        for s in (1.0, -1.0):
            th = th0.copy()
            th[i] *= 1 + s * e
            pts.append(th)
    line = np.linspace(-2e-4, 2e-4, 41)
    for e in line:
        th = th0.copy()
        th[i] *= 1 + e
        pts.append(th)
    t0 = time.perf_counter()
    vals = np.asarray(jax.jit(jax.vmap(L1))(jnp.asarray(np.array(pts))))
    t_batch = time.perf_counter() - t0
    fd = [float((vals[2 * k] - vals[2 * k + 1]) / (2 * e * th0[i])) for k, e in enumerate(STEPS)]
    lv = vals[2 * len(STEPS):]
    q = np.polyfit(line, lv, 2)
    return dict(mode=mode, overrides=over, loss_centre=float(lv[20]), ad=g.tolist(),
                fd_T_ign={f"{e:g}": dict(fd=v, rel=(v - g[i]) / g[i]) for e, v in zip(STEPS, fd)},
                line=dict(half_width_rel=2e-4, n=41, loss=lv.tolist(),
                          quad_resid_max=float(np.max(np.abs(lv - np.polyval(q, line))))),
                wall_s=dict(ad=t_ad, batch=t_batch))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    ap.add_argument("--variants", nargs="*", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--out", default=os.path.join(HERE, "results", "roughness_sources.json"))
    a = ap.parse_args(argv)
    import jax

    jax.config.update("jax_enable_x64", True)
    import _common as C

    res = C.header(False)
    res.update(benchmark="roughness_sources", definitions=__doc__, centre=dict(c2=CENTRE[0], T_ign=CENTRE[1]),
               steps=list(STEPS), variants={})
    with tempfile.TemporaryDirectory() as wd:
        os.environ.setdefault("DIFFSPH_CACHE", os.path.join(wd, "cache"))
        for name in a.variants:
            mode, over = VARIANTS[name]
            r = measure(name, mode, over, wd)
            res["variants"][name] = r
            C.log(name, "rel(FD-AD) at 1e-6/1e-5/1e-4/1e-3:",
                  " ".join(f"{r['fd_T_ign'][k]['rel']:+.2e}" for k in ("1e-06", "1e-05", "0.0001", "0.001")),
                  f"line max {r['line']['quad_resid_max']:.2e}")
            jax.clear_caches()
    res["loadavg_after"] = C.loadavg()
    C.write_json(res, a.out)
    C.log(f"wrote {a.out}")


if __name__ == "__main__":
    main()
