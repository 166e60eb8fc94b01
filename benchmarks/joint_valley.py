#!/usr/bin/env python
"""Why the joint fit did not converge: the coupled loss at the point where its LM stalled.

The shipped joint fit (fitting/joint.toml: c2, Ea2 shared, T_ign per experiment) stopped ``no_progress``
with the coordinate-axis confirming Jacobian (``benchmarks/results/fit_joint_max_iter40.json``: loss
74.0245, Gauss--Newton step 0.56 sigma, predicted chi^2 decrease 0.42). This script rebuilds that loss
exactly (the same config in coupled mode, the model-error sigma that fit recorded) at the recorded end
point and measures:

* ``jacobians``: the confirming central-difference Jacobian with steps of 0.3 standard errors along the
  coordinates (``stop_axes = "coordinate"``, the errors of the record) and along the principal axes of the
  covariance (``"principal"``, the steps iterated to the errors they give as LM does: at most three
  times); for each the Gauss--Newton step in its own standard errors, the predicted chi^2 decrease, the
  standard errors in z, and the loss realised at 1/4, 1/2 and 1 of its step;
* ``grid``: the loss on a 7 x 7 grid over +-1 recorded standard error in (c2, Ea2), the T_ign held: the
  shape of the valley.

The curves are synthetic (fitting/README.md). Writes ``results/joint_valley.json``.

    python benchmarks/joint_valley.py            # ~6 min on 2 cores (~150 coupled runs at dx = 8 mm)
"""
from __future__ import annotations

import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

RECORD = os.path.join(HERE, "results", "fit_joint_max_iter40.json")


def main(argv=None):
    import json

    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    import _common as C
    from diffsph.fit.config import load_fit_config
    from diffsph.fit.optimize import stopping
    from diffsph.fit.optimize.lm import _LMModel
    from diffsph.fit.problem import Problem
    from diffsph.fit.transforms import dtheta_dz

    t_all = time.perf_counter()
    with open(RECORD) as f:
        rec = json.load(f)
    fc = load_fit_config(os.path.join(ROOT, "fitting", "joint.toml"), ['fit.mode="coupled"'])
    prob = Problem(fc)
    prob.prepare()
    prob.set_model_sigma([np.asarray(s, float) for s in rec["model_error"]["sigma_model"]])
    space, names = prob.space, list(prob.space.names)
    z = np.asarray(space.z_of(np.array([rec["params"][n] for n in names], float)), float)
    res = prob.residual_fn("coupled", "none")
    data = prob.data("coupled")
    r = np.asarray(res(jnp.asarray(z), data)[0])
    F = 0.5 * float(r @ r)
    se_rec = np.array([rec["stderr"][n] for n in names]) / np.asarray(dtheta_dz(space, jnp.asarray(z)))
    conf = prob.resolution_jac("coupled")
    st = stopping.StatTest()

    def model_of(h):
        J = np.asarray(conf(jnp.asarray(z), data, jnp.asarray(h)), float)
        m = _LMModel(J, r, np.sum(J * J, axis=0))
        return m, stopping.measure(m, F, st)

    def along(m):
        out = []
        for t in (0.25, 0.5, 1.0):
            rr = np.asarray(res(jnp.asarray(z + t * m.h_gn), data)[0])
            out.append(dict(t=t, dchi2_realised=float(F - 0.5 * rr @ rr) * 2.0,
                            dchi2_predicted=2.0 * m.predicted(t * m.h_gn)))
        return out

    jacs = {}
    m, meas = model_of(0.3 * se_rec)
    jacs["coordinate"] = dict(steps="0.3 x the record's standard errors, along the coordinates",
                              gn_step_stderr=meas["step"], dchi2_pred=meas["dchi2_pred"], se_z=meas["se_z"].tolist(),
                              h_gn_z=m.h_gn.tolist(), along_step=along(m))
    C.log(f"coordinate: GN step {meas['step']:.3f} sigma, predicted dchi2 {meas['dchi2_pred']:.4f}")
    iters = []
    for _ in range(3):  # as lm.resolution_jac: the steps follow the errors they give
        m, meas = model_of(0.09 * meas["cov_z"])
        iters.append(dict(gn_step_stderr=meas["step"], dchi2_pred=meas["dchi2_pred"], se_z=meas["se_z"].tolist()))
    jacs["principal"] = dict(steps="0.3 standard errors along the covariance's principal axes, iterated 3 times",
                             iterations=iters, gn_step_stderr=meas["step"], dchi2_pred=meas["dchi2_pred"],
                             se_z=meas["se_z"].tolist(), h_gn_z=m.h_gn.tolist(), along_step=along(m))
    C.log(f"principal: GN step {meas['step']:.3f} sigma, predicted dchi2 {meas['dchi2_pred']:.4f}")
    g = np.linspace(-1.0, 1.0, 7)
    Z = []
    for a in g:
        for b in g:
            zz = z.copy()
            zz[0] += a * se_rec[0]
            zz[1] += b * se_rec[1]
            Z.append(zz)
    L = np.asarray(prob.loss_batch("coupled")(jnp.asarray(np.array(Z)), data)).reshape(7, 7)
    out = dict(C.header(False), benchmark="joint_valley", definitions=__doc__, record=os.path.relpath(RECORD, ROOT),
               names=names, z=z.tolist(), loss=F, se_z_record=se_rec.tolist(), jacobians=jacs,
               grid=dict(offsets_stderr=g.tolist(), rows="c2", cols="Ea2", dchi2=(2.0 * (L - F)).tolist()),
               wall_s=time.perf_counter() - t_all, loadavg_after=C.loadavg())
    C.write_json(out, os.path.join(HERE, "results", "joint_valley.json"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
