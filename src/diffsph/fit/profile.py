r"""Profile-likelihood intervals: how well a parameter is known when the linearisation is not enough.

The Gauss--Newton errors of :mod:`diffsph.fit.uncertainty` assume the residual is linear in the
parameters over their uncertainty. The coupled burn model is not: a particle temperature that
creeps up to T_ign makes the ignition time, and with it the curve, depend very non-linearly on T_ign,
and K (or c2) and T_ign trade off along a curved valley of the loss. On the shipped K&V twin
(docs/fitting.md) the Gauss--Newton error of K is 3 % (finite-difference Jacobian) or 5 % (exact
forward-mode Jacobian), while the loss itself stays within one unit of chi^2 of its minimum over
K = 1.7e5 ... 2.8e5 s/m^2, i.e. +-25 %. The profile likelihood measures that on the loss itself.

For parameter i the profile is

.. math:: L_p(\theta_i) = \min_{\theta_{j \ne i}} L(\theta), \qquad
          L = \tfrac12 \sum_k r_k^2 ,

and the 1-sigma profile interval is where :math:`L_p - L_{min} = \Delta = s^2/2` (``s^2 = 1`` when
the curves carry sigma, so :math:`\Delta\chi^2 = 1`; otherwise the residual variance of the fit, as
in the Fisher errors). For a linear model it equals theta_i +- stderr exactly; Venzon & Moolgavkar
(1988) and Raue et al. (2009, Bioinformatics 25, 1923) for its use with non-linear ODE models.

Algorithm (all in the fit's unconstrained coordinates z, so bounds are respected): on each side of
the optimum, step out from one Gauss--Newton error ``stderr_z``, re-optimising the other parameters at
every point with LM (warm-started along the Gauss--Newton valley direction
``cov_z[:, i] / cov_z[i, i]``), expand (x up to 4 per step, at most ``max_expand`` times) until
``L_p - L_min > Delta``, then refine the crossing by interpolation in ``sqrt(L_p - L_min)`` (linear
in the step for a quadratic profile) ``refine`` times. A side that does not reach ``Delta`` reports
``None`` (the parameter is not bounded on that side within the search: flag it).

Cost: per parameter and side ``1 + max_expand + refine`` profile points at most, each an inner LM of
a few iterations over the other p - 1 parameters (stopped by the statistical test when ``stat`` is
given, as :func:`diffsph.fit.driver.run_fit` does). A coupled profile of one parameter at dx = 8 mm is
tens of coupled runs: minutes to tens of minutes on 2 cores (``[uncertainty] profile``).
"""
from __future__ import annotations

import math
from typing import Callable, Optional

import jax
import jax.numpy as jnp
import numpy as np

from .optimize import minimize
from .optimize.evaluators import BATCHES, batch_map, host, is_host
from .transforms import ParamSpace, from_unconstrained

__all__ = ["profile_intervals", "fd_jacobian", "gn_screen", "profile_issues"]


def fd_jacobian(fun: Callable, rel_step: float = 1e-3, abs_step: float = 1e-3, batch: Optional[str] = None):
    """Central-difference Jacobian ``(z, args) -> (m, n)`` of ``fun(z, args) -> (r, aux)``; the 2n perturbed
    evaluations run as one batch: ``batch = "map"`` (``lax.map``: for coupled runs, which a loop runs faster
    than ``vmap``, :data:`diffsph.fit.problem.FD_BATCH`), ``"vmap"``, or ``"loop"`` (a host loop; the default
    for a :func:`~diffsph.fit.optimize.evaluators.host` ``fun``, whose compiled run it then reuses, where the
    others compile their own; ``"map"`` otherwise). Jitted unless it loops on the host. Step
    ``max(rel_step |z_j|, abs_step)`` in z."""
    if batch is None:
        batch = "loop" if is_host(fun) else "map"
    if batch not in BATCHES:
        raise ValueError(f"batch must be one of {BATCHES}, got {batch!r}")

    def J(z, args):
        n = z.shape[0]
        h = jnp.maximum(rel_step * jnp.abs(z), abs_step)
        E = jnp.eye(n, dtype=z.dtype) * h[:, None]
        Z = jnp.concatenate([z[None, :] + E, z[None, :] - E])
        R = batch_map(lambda zz: fun(zz, args)[0], Z, batch)
        return ((R[:n] - R[n:]) / (2.0 * h[:, None])).T

    return J if batch == "loop" else jax.jit(J)


def gn_screen(loss_batch: Callable, z_opt, loss_opt: float, cov_z, s2: float, args=None, factor: float = 1.5,
              names=None) -> dict:
    r"""Does the Gauss--Newton interval of each parameter deserve a profile? A screen at the ends of it.

    For parameter i the linearisation puts the 1-sigma profile ends at ``z_opt +- c_i``, ``c_i =
    cov_z[:, i] / sqrt(cov_z[i, i])`` (z_i moved by its error, the others to their conditional optimum),
    and predicts the rise ``L - L_min = s^2 / 2`` there. The loss is evaluated at those 2p points (one
    batch: ``loss_batch(Z (2p, p), args) -> (2p,)``); the ratio ``rho = (L - L_min) / (s^2/2)``. For a
    quadratic profile the interval width scales as ``rho^(-1/2)``, so the two intervals differ by more
    than ``factor`` when ``rho`` leaves ``[factor^-2, factor^2]``: then the parameter is ``flagged``. (The
    loss along the linear valley bounds the profile from above; a rise below ``factor^-2`` means a
    profile interval at least ``factor`` wider; a rise above ``factor^2`` may come from a curved valley,
    which only the profile can tell.)

    Returns ``{name: dict(rho_lower, rho_upper, flagged)}``; a parameter without a finite error is flagged.
    """
    z_opt = np.asarray(z_opt, float)
    cov_z = np.asarray(cov_z, float)
    p = z_opt.shape[0]
    names = names or [f"theta[{i}]" for i in range(p)]
    d = np.diag(cov_z)
    ok = np.isfinite(d) & (d > 0) & np.all(np.isfinite(cov_z), axis=0)
    C = np.where(ok[None, :], cov_z / np.sqrt(np.where(ok, d, 1.0))[None, :], 0.0)
    Z = np.concatenate([z_opt[None, :] - C.T, z_opt[None, :] + C.T])
    L = np.asarray(loss_batch(jnp.asarray(Z), args), float)
    half = 0.5 * float(s2)
    out = {}
    for i in range(p):
        lo, up = (L[i] - loss_opt) / half, (L[p + i] - loss_opt) / half
        bad = not ok[i] or not all(math.isfinite(v) and factor ** -2 <= v <= factor ** 2 for v in (lo, up))
        out[names[i]] = dict(rho_lower=float(lo), rho_upper=float(up), flagged=bool(bad))
    return out


def _insert(z_rest, i, zi):
    return jnp.concatenate([z_rest[:i], jnp.reshape(zi, (1,)), z_rest[i:]])


def profile_intervals(residual_fn: Callable, z_opt, loss_opt: float, cov_z, *, space: ParamSpace,
                      args=None, delta: float = 0.5, which=None, jac: str = "fd",
                      inner_iter: int = 8, max_expand: int = 6, refine: int = 3,
                      stat=None, progress: Optional[Callable] = None) -> dict:
    """Profile-likelihood interval of each parameter (see the module docstring).

    Parameters
    ----------
    residual_fn : ``(z, args) -> (r, aux)`` (the fit's residual, jax-traceable).
    z_opt, loss_opt : the optimum in z and ``0.5 |r|^2`` there.
    cov_z : (p, p) Gauss--Newton covariance in z (step scale and warm-start direction).
    delta : ``L_p - L_min`` that defines the interval (0.5 s^2 for one sigma).
    which : indices of the parameters to profile (default all).
    jac : inner-LM Jacobian, ``"fd"`` (central differences, :func:`fd_jacobian`, for coupled runs) or ``"fwd"``.
    stat : None (inner LM stops on ``tol``) or a :class:`~diffsph.fit.optimize.stopping.StatTest`: the
        inner fits stop when a further step could not change chi^2 by ``stat.chi2_tol`` (or moves less
        than ``stat.step_tol`` conditional errors) -- the profile needs ``L_p`` to a small fraction of
        ``delta``, not to round-off, and a coupled inner iteration costs ~3 runs.

    Returns ``{name: dict(lower, upper (theta units or None), half_width, points=[(theta_i, dL)],
    evals, min_dL, best_theta)}`` -- ``min_dL < 0`` means the inner fits found a lower loss than
    ``loss_opt`` (``best_theta``, all parameters): the optimum was not the minimum.
    """
    z_opt = np.asarray(z_opt, float)
    cov_z = np.asarray(cov_z, float)
    p = z_opt.shape[0]
    names = space.names
    which = range(p) if which is None else which

    on_host = is_host(residual_fn)  # a host residual runs its compiled program: do not compile it again

    def L_eval(z, a):
        return 0.5 * jnp.sum(residual_fn(z, a)[0] ** 2)
    if not on_host:
        L_eval = jax.jit(L_eval)
    out = {}
    for i in which:
        evals = [0]
        if p > 1:
            def sub(z_rest, a, i=i):
                return residual_fn(_insert(z_rest, i, a[1]), a[0])
            if on_host:
                host(sub)

            sub_jac = fd_jacobian(sub) if jac == "fd" else "fwd"

        def point(zi, i=i):
            """(L_p(zi) - L_min, full z at the inner optimum)."""
            if p == 1:
                z = np.array([zi])
                evals[0] += 1
                return float(L_eval(jnp.asarray(z), args)) - loss_opt, z
            s = zi - z_opt[i]
            rest = [j for j in range(p) if j != i]
            z0 = z_opt[rest] + cov_z[rest, i] / cov_z[i, i] * s if cov_z[i, i] > 0 else z_opt[rest]
            res = minimize("lm", sub, jnp.asarray(z0), max_iter=inner_iter, tol=1e-6, gtol=1e-10,
                           jac=sub_jac, has_aux=True, args=(args, jnp.asarray(zi, float)),
                           options=None if stat is None else {"stat": stat})
            evals[0] += int(res.forward_evals)
            return float(res.loss) - loss_opt, np.insert(np.asarray(res.z, float), i, zi)

        sd = math.sqrt(cov_z[i, i]) if np.isfinite(cov_z[i, i]) and cov_z[i, i] > 0 else 0.1
        pts, ends = [], {}
        best = [0.0, None]  # lowest L_p - L_min seen and the full theta there

        def seen(d, z):
            if d < best[0]:
                best[0], best[1] = d, np.asarray(from_unconstrained(space, jnp.asarray(z)), float).tolist()
        for side in (-1.0, 1.0):
            lo_s, lo_d = 0.0, 0.0  # inside: dL < delta
            s, hi = sd, None
            for _ in range(1 + max_expand):
                d, z = point(z_opt[i] + side * s)
                seen(d, z)
                pts.append((float(from_unconstrained(space, jnp.asarray(z))[i]), d))
                if progress is not None:
                    progress(names[i], pts[-1])
                if d >= delta:
                    hi = (s, d)
                    break
                lo_s, lo_d = s, max(d, 0.0)
                s *= min(4.0, max(1.5, 1.2 * math.sqrt(delta / max(d, 1e-3 * delta))))
            if hi is None:
                ends[side] = None
                continue
            for _ in range(refine):
                a, b = math.sqrt(lo_d), math.sqrt(hi[1])
                s = lo_s + (hi[0] - lo_s) * (math.sqrt(delta) - a) / max(b - a, 1e-300)
                d, z = point(z_opt[i] + side * s)
                seen(d, z)
                pts.append((float(from_unconstrained(space, jnp.asarray(z))[i]), d))
                if d >= delta:
                    hi = (s, d)
                else:
                    lo_s, lo_d = s, max(d, 0.0)
            a, b = math.sqrt(lo_d), math.sqrt(hi[1])
            s = lo_s + (hi[0] - lo_s) * (math.sqrt(delta) - a) / max(b - a, 1e-300)
            zc = z_opt.copy()
            zc[i] += side * s
            ends[side] = float(from_unconstrained(space, jnp.asarray(zc))[i])
        theta_i = float(from_unconstrained(space, jnp.asarray(z_opt))[i])
        lo, up = ends[-1.0], ends[1.0]
        out[names[i]] = dict(lower=lo, upper=up, value=theta_i,
                             half_width=(0.5 * (up - lo) if lo is not None and up is not None else None),
                             points=sorted(pts), evals=evals[0], delta=delta, min_dL=best[0], best_theta=best[1])
    return out


def profile_issues(prof: dict, stderr: dict, factor: float = 1.5) -> list:
    """Messages where the profile interval is open or much wider than the Gauss--Newton error."""
    msgs = []
    for n, pr in prof.items():
        if pr.get("min_dL", 0.0) < -0.1 * pr["delta"]:
            msgs.append(dict(kind="better_point", params=[n],
                             message=f"{n}: profiling found a loss {-pr['min_dL']:.3g} below the fit's optimum, at "
                                     f"{pr['best_theta']}: the fit had not reached the minimum (a rough or flat "
                                     f"loss); refit from there, and read the interval relative to that point"))
        if pr["lower"] is None or pr["upper"] is None:
            side = "below" if pr["lower"] is None else "above"
            msgs.append(dict(kind="profile_open", params=[n],
                             message=f"{n}: the profile likelihood does not rise by {pr['delta']:.3g} {side} the "
                                     f"optimum within the search: {n} is not bounded by the data on that side"))
            continue
        se = stderr.get(n)
        if se and (pr["half_width"] > factor * se or pr["half_width"] < se / factor):
            msgs.append(dict(kind="nonlinear", params=[n],
                             message=f"{n}: the profile-likelihood interval [{pr['lower']:.4g}, {pr['upper']:.4g}] is "
                                     f"{pr['half_width'] / se:.2g}x the width of +-1 Gauss-Newton error ({se:.3g}): "
                                     f"the model is non-linear over the uncertainty; quote the profile interval"))
    return msgs
