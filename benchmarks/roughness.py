#!/usr/bin/env python
"""Roughness of the coupled fit loss, and AD against finite differences, along lines through the optimum.

For one shipped fit config (``--model oh``: fitting/exp6.toml, ``kv``: fitting/exp6_kv.toml) in coupled
mode, each free parameter theta_i is moved alone, relative to the centre (the shipped fit's optimum,
:data:`CENTRES`): theta_i (1 + eps) with

* eps = +-1e-7, +-1e-6, +-1e-5, +-1e-1 and three uniform lines of 13 points over [-a, a], a = 1e-4, 1e-3,
  1e-2 (symmetric pairs of these give central differences at every step 1e-7 ... 1e-1);

and at every point the full residual vector r (closed-form scale and baseline, weights 1/sigma) is
computed (one vmapped batch of coupled runs). Reported, per parameter:

* ``roughness``: on each uniform line, the spread of the loss L = |r|^2/2 about a least-squares quadratic
  in eps (std and max |.|; chi^2 = 2L, so multiply by 2 for chi^2 units) and about a quartic (which also
  takes the smooth non-quadratic part out of the wide line);
* ``ad_vs_fd``: for every step, the central-difference Jacobian column (r(+eps) - r(-eps)) / (2 eps theta_i)
  against the forward-mode (``jax.jacfwd``) column at the centre: |J_fd - J_ad| / |J_ad|; and the loss
  slope dL/dtheta_i of both (times the parameter's Gauss-Newton error, i.e. the change of L per sigma).

``--variant`` switches one candidate source of roughness to another form (:data:`VARIANTS`: fit-config
overrides; the scene's numerics, the burn settings, the camera). The curves are synthetic
(fitting/README.md). Writes ``results/roughness_<model>_<variant>.json``.

    python benchmarks/roughness.py --model oh                      # ~5-10 min on 2 shared cores
    python benchmarks/roughness.py --model kv --variant first_order
"""
from __future__ import annotations

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

#: the shipped fits' coupled optima (docs/fitting.md; issue 14): the line centres
CENTRES = {"oh": ("exp6.toml", {"c2": 1.12013e-5, "T_ign": 730.406}),
           "kv": ("exp6_kv.toml", {"K": 2.16e5, "T_ign": 731.17})}

#: candidate sources of roughness, each switched to another form by fit-config overrides
VARIANTS = {
    "shipped": [],
    # the gas Riemann solver without MUSCL slopes: no van Leer limiter, no first-order fallback
    "first_order": ['fit.overrides=["numerics.dx=8e-3","numerics.second_order=false"]'],
    # the ignition progress without the latch: g = s(T_d), no running max
    "no_latch": ["burn.latch=false"],
    # the camera: the curve sampled at the frame times instead of averaged over the exposure
    "no_exposure": ["fit.exposure=0.0"],
    # K&V: the initial diameter in eq. (13): no shrinking, no burnout in finite time
    "no_burnout": ['burn.kv_diameter="initial"'],
    # wider cloud windows (gas particles beyond the kernel support add exact zeros; the default is 16)
    "wide_window": ['fit.overrides=["numerics.dx=8e-3","numerics.window=24"]'],
    # a wider cloud-cloud index stencil (cloud density, volume fraction): 12 neighbours a side instead of 6
    "wide_stencil": ['fit.overrides=["numerics.dx=8e-3","numerics.cloud_stencil=12"]'],
    # the cloud density at the mid-point from the sorted mid-point positions / in index order
    "sorted_order": ['fit.overrides=["numerics.dx=8e-3","numerics.cloud_order=sorted"]'],
    "index_order": ['fit.overrides=["numerics.dx=8e-3","numerics.cloud_order=index"]'],
    # the cloud's density at a parcel from the gas-side volume fraction (the gas's resolution)
    "gas_density": ['fit.overrides=["numerics.dx=8e-3","numerics.cloud_density=gas"]'],
    # the first-order gas with the gas-side cloud density (no limiter at all)
    "gas_first_order": ['fit.overrides=["numerics.dx=8e-3","numerics.cloud_density=gas","numerics.second_order=false"]'],
}


#: the uniform lines (half-widths) of a full and of a quick scan
LINES = {False: (1e-4, 1e-3, 1e-2), True: (1e-4,)}


def offsets(quick=False):
    """Relative offsets of one parameter's scan: a few single steps and the uniform 13-point lines."""
    import numpy as np

    singles = (1e-7, 1e-6, 1e-5, 1e-3, 1e-2) if quick else (1e-7, 1e-6, 1e-5, 1e-1)
    e = [s * a for a in singles for s in (-1.0, 1.0)]
    for a in LINES[quick]:
        e += list(np.linspace(-a, a, 13))
    e = sorted(set(float(np.round(x, 15)) for x in e))
    return np.asarray(e)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", choices=sorted(CENTRES), default="oh")
    ap.add_argument("--variant", choices=sorted(VARIANTS), default="shipped")
    ap.add_argument("--set", dest="extra", action="append", default=[],
                    help="further fit-config overrides (section.key=value), recorded in the output")
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--tag", default="", help="suffix of the output file")
    ap.add_argument("--quick", action="store_true", help="steps 1e-7, 1e-6, 1e-5, 1e-3, 1e-2 and the 1e-4 line only")
    a = ap.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    import _common as C
    from diffsph.fit.config import load_fit_config
    from diffsph.fit.problem import Problem
    from diffsph.fit.sharding import map_batches
    from diffsph.fit.transforms import dtheta_dz
    from diffsph.fit.uncertainty import gauss_newton_uncertainty

    cfg_name, centre = CENTRES[a.model]
    over = ['fit.mode="coupled"'] + [f"params.{k}.init={v!r}" for k, v in centre.items()]
    over += VARIANTS[a.variant] + list(a.extra)
    t_all = time.perf_counter()
    fc = load_fit_config(os.path.join(ROOT, "fitting", cfg_name), over)
    prob = Problem(fc)
    t0 = time.perf_counter()
    prob.prepare()
    t_inert = time.perf_counter() - t0
    space, names = prob.space, prob.names
    res = prob.residual_fn("coupled")
    data = prob.data("coupled")
    z_c = np.asarray(space.z0(), float)
    th_c = np.asarray(space.theta_of(z_c), float)

    # AD Jacobian at the centre (forward mode), in z and in theta
    t0 = time.perf_counter()
    jf = jax.jit(jax.jacfwd(lambda z, d: res(z, d)[0]))
    Jz = np.asarray(jf(jnp.asarray(z_c), data))
    t_jac = time.perf_counter() - t0
    D = np.asarray(dtheta_dz(space, jnp.asarray(z_c)))
    J_ad = Jz / D[None, :]
    r_c = np.asarray(jax.jit(lambda z, d: res(z, d)[0])(jnp.asarray(z_c), data))
    unc = gauss_newton_uncertainty(Jz, 0.5 * float(r_c @ r_c), sigma_known=prob.sigma_known,
                                   n_linear=prob.n_linear, dtheta_dz_diag=D, theta=th_c, names=names)
    se = np.asarray(unc.stderr, float)

    eps = offsets(a.quick)
    pts, where = [], []
    for i in range(len(names)):
        for e in eps:
            th = th_c.copy()
            th[i] = th_c[i] * (1.0 + e)
            pts.append(np.asarray(space.z_of(th), float))
            where.append((i, float(e)))
    Z = np.stack(pts)
    t0 = time.perf_counter()
    R = map_batches(lambda z, d: res(z, d)[0], Z, data, batch_size=a.batch)
    t_scan = time.perf_counter() - t0
    R = np.asarray(R)
    L = 0.5 * np.sum(R * R, axis=1)
    C.log(f"{a.model}/{a.variant}: {len(Z)} coupled runs in {t_scan:.0f} s, Jacobian {t_jac:.0f} s, "
          f"loss at the centre {0.5 * float(r_c @ r_c):.6f}")

    per = {}
    for i, n in enumerate(names):
        sel = [k for k, (j, _) in enumerate(where) if j == i]
        e_i = np.asarray([where[k][1] for k in sel])
        L_i, R_i = L[sel], R[sel]
        at = {round(float(e), 15): k for k, e in enumerate(e_i)}
        h = th_c[i]
        lines = {}
        for half in LINES[a.quick]:
            ks = [at[round(float(e), 15)] for e in np.linspace(-half, half, 13)]
            x, y = e_i[ks] / half, L_i[ks]
            out = {}
            for deg in (2, 4):
                c = np.polyfit(x, y, deg)
                dev = y - np.polyval(c, x)
                out[f"deg{deg}"] = dict(std=float(np.std(dev, ddof=deg + 1)), max=float(np.max(np.abs(dev))))
            lines[f"{half:g}"] = dict(n=len(ks), loss_min=float(y.min()), loss_max=float(y.max()),
                                      eps=(x * half).tolist(), loss=y.tolist(), **out)
        fd = []
        for e in sorted(set(np.abs(e_i[e_i != 0]).tolist())):
            kp, km = np.argmin(np.abs(e_i - e)), np.argmin(np.abs(e_i + e))
            if not (np.isclose(e_i[kp], e) and np.isclose(e_i[km], -e)):
                continue
            col = (R_i[kp] - R_i[km]) / (2.0 * e * h)
            g_fd = (L_i[kp] - L_i[km]) / (2.0 * e * h)
            fd.append(dict(step=e, jac_rel_err=float(np.linalg.norm(col - J_ad[:, i]) / np.linalg.norm(J_ad[:, i])),
                           dL_per_sigma_fd=float(g_fd * se[i]), dL_per_sigma_ad=float(J_ad[:, i] @ r_c * se[i])))
        per[n] = dict(centre=float(h), stderr=float(se[i]), stderr_rel=float(se[i] / abs(h)), lines=lines,
                      ad_vs_fd=fd)
        r1 = lines["0.0001"]["deg2"]
        r2 = lines.get("0.01", {}).get("deg4", {"std": float("nan")})
        C.log(f"  {n}: spread about a quadratic on +-1e-4 {r1['std']:.2e} (max {r1['max']:.2e}); about a quartic on "
              f"+-1e-2 {r2['std']:.2e}; AD vs FD " + ", ".join(f"{d['step']:.0e}: {d['jac_rel_err']:.1e}" for d in fd))
    out = dict(C.header(a.quick), benchmark="roughness", definitions=__doc__, model=a.model, variant=a.variant,
               overrides=over, centre=dict(zip(names, th_c.tolist())), loss_centre=0.5 * float(r_c @ r_c),
               n_points=prob.n_points, dt_s=prob.experiments[0].model.dt, stderr=dict(zip(names, se.tolist())),
               per_param=per, wall=dict(inert_s=t_inert, jacfwd_s=t_jac, scan_s=t_scan, n_runs=len(Z),
                                        total_s=time.perf_counter() - t_all), loadavg_after=C.loadavg())
    tail = f"_{a.tag}" if a.tag else ""
    C.write_json(out, os.path.join(HERE, "results", f"roughness_{a.model}_{a.variant}{tail}.json"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
