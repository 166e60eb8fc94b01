"""Levenberg--Marquardt (own implementation; the method and its options are described in
:mod:`diffsph.fit.optimize`)."""
from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from . import stopping
from .bookkeeping import cosine, degenerate, finite

__all__ = ["run_lm"]

#: the confirming (resolution) Jacobian's steps follow the errors they give until the two agree to this
#: factor, in at most RES_ITER rounds (module stopping; ``tests/test_fit_stopping.py``)
RES_AGREE = 1.5
RES_ITER = 5


class _LMModel:
    """Linear model of the residual at the current point, factorised once.

    With the scaling ``d_j = sqrt(D_j)`` and ``Js = J diag(1/d) = U S V^T``
    the damped step for any ``lambda`` is
    ``h = -diag(1/d) V diag(S/(S^2 + lambda)) U^T r`` -- the solution of
    ``(J^T J + lambda D) h = -J^T r`` -- so rejected trials cost no
    re-factorisation.  The Gauss--Newton step (``lambda = 0``, minimum-norm
    pseudo-inverse) and its predicted reduction ``1/2 |P_J r|^2`` give the
    convergence tests.
    """

    def __init__(self, J, r, D):
        floor = 1e-12 * max(float(np.max(D)), 1e-300)
        self.d = np.sqrt(np.maximum(D, floor))
        self.J, self.r = J, r
        U, S, Vt = np.linalg.svd(J / self.d, full_matrices=False)
        self.S, self.Vt = S, Vt
        self.c = U.T @ r
        keep = S > (S[0] if S.size else 0.0) * np.finfo(np.float64).eps * max(J.shape)
        self.keep = keep
        inv = np.where(keep, 1.0 / np.where(keep, S, 1.0), 0.0)
        self.h_gn = -(Vt.T @ (inv * self.c)) / self.d
        self.pred_gn = 0.5 * float(np.sum(self.c[keep] ** 2))

    def step(self, lam):
        S = self.S
        return -(self.Vt.T @ (S * self.c / (S * S + lam))) / self.d

    def predicted(self, h):
        rJh = self.r + self.J @ h
        return 0.5 * float(self.r @ self.r) - 0.5 * float(rJh @ rJh)


def _classic(model, F, zc, tol, gtol):
    """The relative tests: {reason: (what, value, threshold)} and the first one met (or None)."""
    nz = float(np.linalg.norm(zc))
    vals = {"gtol": ("MINPACK gradient cosine", cosine(model.J, model.r), gtol),
            "ftol": ("predicted loss decrease / loss", model.pred_gn / F if F > 0 else 0.0, tol),
            "xtol": ("Gauss-Newton step / (|z| + tol)", float(np.linalg.norm(model.h_gn)) / (nz + tol), tol)}
    for k in ("gtol", "ftol", "xtol"):
        if vals[k][1] <= vals[k][2]:
            return k, vals
    return None, vals


def _lm_converged(model, F, zc, tol, gtol, st=None):
    """(reason or None, statistical measure or None, classic numbers) at the current model."""
    meas = stopping.measure(model, F, st) if st is not None else None
    reason = stopping.passes(meas, st) if st is not None else None
    classic_reason, classic = _classic(model, F, zc, tol, gtol)
    return reason or classic_reason, meas, classic


def run_lm(prob, run, z, args, tol, gtol, max_iter, opt):
    """LM from ``z``; returns the stop reason. ``run.convergence`` gets the stopping tests' numbers at
    the last point (:func:`diffsph.fit.optimize.stopping.summary`)."""
    last = {}
    try:
        reason = _run_lm(prob, run, z, args, tol, gtol, max_iter, opt, last)
    finally:
        run.convergence_parts = last
    return reason


def _run_lm(prob, run, z, args, tol, gtol, max_iter, opt, last):
    lam0 = float(opt.get("lambda0", 1.0))
    max_nonfinite = int(opt.get("max_nonfinite", 3))
    lam_max = float(opt.get("lambda_max", 1e16))
    broyden = bool(opt.get("broyden", False))
    st = opt.get("stat")  # a stopping.StatTest, or None (the relative tests only)
    dtype = jnp.asarray(z).dtype
    last.update(meas=None, classic=None, jacobian="stage", stat=st)
    lam_reset = [False]
    pending = [None]  # a step found by the realised-decrease test: LM's next trial
    res_mode = [False]  # after a failed confirmation: every Jacobian at the loss's resolution

    def exact(zc):
        """Jacobian and residual at zc (one forward-mode Jacobian)."""
        J, (r, aux) = prob.res_jac(jnp.asarray(zc, dtype), args)
        run.count_jacobian(np.shape(J)[0])
        return np.asarray(J, dtype=np.float64), np.asarray(r, dtype=np.float64), aux

    def refresh():
        """Secant LM: replace the model at zc by the exact one; False if J or r is non-finite."""
        nonlocal J, r, aux, F, D, model, fresh
        J_e, r_e, aux_e = exact(zc)
        if not finite(J_e, r_e):
            return False
        J, r, aux, fresh = J_e, r_e, aux_e, True
        F = 0.5 * float(r @ r)
        run.offer(zc, F, aux, jac=J, grad=J.T @ r, force=True)
        D = np.maximum(D, np.sum(J * J, axis=0))
        run.state["D"] = D
        model = _LMModel(J, r, D)
        return True

    def steps(se, zc):
        ok = np.isfinite(se) & (se > 0)
        return np.where(ok, st.resolution * np.where(ok, se, 1.0), 1e-3 * np.maximum(np.abs(zc), 1.0))

    def step_cov(meas, zc):
        """The confirming differences' steps: a step covariance ``resolution^2 C_z`` (principal axes), or
        axis steps where the axes are the coordinates or a direction is unconstrained (C not finite)."""
        C = meas["cov_z"]
        if st.axes == "principal" and np.all(np.isfinite(C)) and np.all(np.diag(C) > 0):
            return st.resolution ** 2 * 0.5 * (C + C.T)
        return steps(meas["se_z"], zc)

    def consistent(h, h_new):
        """The steps used agree with the errors they gave to ``RES_AGREE`` (a step covariance: every
        generalised eigenvalue of the new against the old within ``[1/RES_AGREE^2, RES_AGREE^2]``)."""
        if np.ndim(h) != np.ndim(h_new):
            return False
        if np.ndim(h) == 1:
            return bool(np.all((h_new >= h / RES_AGREE) & (h_new <= RES_AGREE * h)))
        lam, Q = np.linalg.eigh(h)
        if not np.all(lam > 0):
            return False
        Ri = Q / np.sqrt(lam)[None, :]
        mu = np.linalg.eigvalsh(Ri.T @ h_new @ Ri)
        return bool(np.all((mu >= RES_AGREE ** -2) & (mu <= RES_AGREE ** 2)))

    res_last = [None]  # the steps of the last resolution Jacobian: the loss's scale, where the next one starts

    def resolution_jac(zc, r, F, meas):
        """Central differences at ``st.resolution`` standard errors around zc, along the principal axes of
        the covariance or along the coordinates (``st.axes``). The steps start from the last resolution
        Jacobian's (else from ``meas``, the stopping measure of the stage's model) and follow the errors
        they give, up to ``RES_ITER`` times, until the two agree to ``RES_AGREE``: on a rough loss a local
        derivative's errors are far too small, and steps that start from them grow only by about 2x per
        round. None if non-finite."""
        h = step_cov(meas, zc)
        if res_last[0] is not None and np.ndim(res_last[0]) == np.ndim(h):
            h = res_last[0]
        for _ in range(RES_ITER):
            J_c = np.asarray(st.confirm(jnp.asarray(zc, dtype), args, jnp.asarray(h, dtype)), dtype=np.float64)
            run.count_residual(2 * J_c.shape[1])
            if not finite(J_c):
                return None
            meas_c = stopping.measure(_LMModel(J_c, r, np.maximum(D, np.sum(J_c * J_c, axis=0))), F, st)
            h_new = step_cov(meas_c, zc)
            if consistent(h, h_new):
                break
            h = h_new
        res_last[0] = h
        return J_c

    def check():
        """The stopping tests at zc (module stopping): a statistical pass on the stage's Jacobian is
        repeated on the resolution Jacobian (central differences at ``st.resolution`` standard errors);
        if it fails there, the loss is rough on the scale of the stage's derivative, and LM goes on from
        zc with resolution Jacobians only."""
        done, meas, classic = _lm_converged(model, F, zc, tol, gtol, st)
        last.update(meas=meas, classic=classic, jacobian=label())
        if res_mode[0] and not done:
            return line_test(meas)
        if done not in stopping.STAT_REASONS or st.confirm is None or res_mode[0]:
            return done
        J_c = resolution_jac(zc, r, F, meas)
        if J_c is None:
            return None
        done, meas = adopt(J_c)
        if not done:
            # the local derivative had stalled (in a dip of a rough loss its steps are tiny and their gain
            # ratios noise, so the damping had grown): from here on resolution Jacobians, and the step
            # the data resolve is a long one, so take it with at most the initial damping
            res_mode[0] = True
            lam_reset[0] = True
            done = line_test(meas)
        return done

    def line_test(meas):
        """The realised-decrease test along the Gauss--Newton step of the (resolution) model at zc (module
        stopping): "chi2_realised" if no point of the line lowers chi^2 by ``st.chi2_tol``; else None, and
        the best point is LM's next trial."""
        if st.line is None or not (meas["dchi2_pred"] <= st.line_chi2):
            return None
        t = np.asarray(st.line_t, dtype=np.float64)
        Z = zc[None, :] + t[:, None] * model.h_gn[None, :]
        L = np.asarray(st.line(jnp.asarray(Z, dtype), args), dtype=np.float64)
        run.count_residual(len(t))
        dchi2 = 2.0 * (F - L) / meas["s2"]
        ok = np.isfinite(dchi2)
        best = int(np.argmax(np.where(ok, dchi2, -np.inf))) if np.any(ok) else -1
        dbest = float(dchi2[best]) if best >= 0 else -math.inf
        meas["line"] = dict(t=t.tolist(), dchi2=[float(v) for v in dchi2], dchi2_best=dbest,
                            dchi2_pred=[float(2.0 * model.predicted(tt * model.h_gn) / meas["s2"]) for tt in t])
        last.update(meas=meas)
        if dbest <= st.chi2_tol:
            return "chi2_realised"
        pending[0] = t[best] * model.h_gn
        return None

    def escalate():
        """LM stopped on the stage's Jacobian (its damping ran out, or its budget): the stopping tests once
        more on the resolution Jacobian at zc, and the realised-decrease test if they miss. Returns the
        reason if converged; else None, and LM (if it has budget left) goes on from zc with resolution
        Jacobians only. Nothing is done on the resolution model already, or without a confirming Jacobian."""
        if st is None or st.confirm is None or res_mode[0]:
            return None
        J_c = resolution_jac(zc, r, F, stopping.measure(model, F, st))
        if J_c is None:
            return None
        done, meas = adopt(J_c)
        res_mode[0] = True
        return done or line_test(meas)

    def adopt(J_c):
        """The resolution Jacobian ``J_c`` at zc becomes LM's model; returns the stopping tests on it
        (reason or None, and their measure)."""
        nonlocal J, D, model, fresh
        J, fresh = J_c, True
        D = np.maximum(D, np.sum(J * J, axis=0))
        run.state["D"] = D
        model = _LMModel(J, r, D)
        run.offer(zc, F, aux, jac=J, grad=J.T @ r, force=True)
        done, meas, classic = _lm_converged(model, F, zc, tol, gtol, st)
        last.update(meas=meas, classic=classic, jacobian=label(True))
        return done, meas

    def label(resolution=False):
        if resolution or res_mode[0]:
            axes = " along the principal axes" if st.axes == "principal" else ""
            return f"central differences at {st.resolution:g} stderr{axes}"
        return "stage"

    J, r, aux = exact(z)
    zc = np.asarray(z, dtype=np.float64)
    F = 0.5 * float(r @ r)
    if not (math.isfinite(F) and finite(J)):
        run.offer(zc, F, aux, force=True)
        run.start(F)
        return "nonfinite"
    run.offer(zc, F, aux, jac=J, grad=J.T @ r, force=True)
    run.start(F)
    if degenerate(aux):
        return "degenerate_model"

    lam = float(run.state.get("lambda", lam0))
    nu = float(run.state.get("nu", 2.0))
    D = np.sum(J * J, axis=0)
    if "D" in run.state and np.shape(run.state["D"]) == D.shape:
        D = np.maximum(D, np.asarray(run.state["D"], dtype=np.float64))
    run.state.update({"lambda": lam, "nu": nu, "D": D})
    model = _LMModel(J, r, D)
    fresh = True  # J is the exact Jacobian at zc (not a secant update)
    done = check()
    if done:
        return done
    n_bad = 0
    speculate = bool(opt.get("speculate", True)) and not broyden
    last_accepted = True
    while run.it < max_iter:
        h = model.step(lam)
        if pending[0] is not None:
            h, pending[0] = pending[0], None
        pred = model.predicted(h)
        z_try = zc + h
        J_try = None
        if speculate and last_accepted and not res_mode[0]:
            # after an accepted step the next is usually accepted too: evaluate the residual
            # together with its Jacobian (the Jacobian's primal pass *is* the residual), saving
            # the separate residual run an accepted step would otherwise cost
            J_try, (r_try, aux_try) = prob.res_jac(jnp.asarray(z_try, dtype), args)
            run.count_jacobian(np.shape(J_try)[0])
        else:
            r_try, aux_try = prob.residual(jnp.asarray(z_try, dtype), args)
            run.count_residual()
        r_try = np.asarray(r_try, dtype=np.float64)
        F_try = 0.5 * float(r_try @ r_try)
        if not math.isfinite(F_try):
            n_bad += 1
            last_accepted = False
            lam *= nu
            nu *= 2.0
            run.state.update({"lambda": lam, "nu": nu})
            stop = run.record(False, **{"lambda": lam})
            if n_bad > max_nonfinite:
                return "nonfinite"
            if stop:
                return "callback"
            continue
        n_bad = 0
        rho = (F - F_try) / pred if pred > 0 else -math.inf
        last_accepted = rho > 0
        if rho > 0:
            zc = z_try
            if broyden:
                # Broyden's (1965) rank-one secant update along the accepted step:
                # J+ = J + (r(z+h) - r(z) - J h) h^T / (h^T h)  (Madsen, Nielsen & Tingleff 2004, sec. 3.4)
                J_try = J + np.outer(r_try - r - J @ h, h) / float(h @ h)
                fresh = False
            elif res_mode[0]:
                J_try = resolution_jac(zc, r_try, F_try, stopping.measure(model, F, st))
                if J_try is None:
                    J_try = np.full_like(J, np.nan)
            elif J_try is None:
                J_try, (r_try, aux_try) = prob.res_jac(jnp.asarray(zc, dtype), args)
                run.count_jacobian(np.shape(J_try)[0])
            J_new, r_new, aux_new = (np.asarray(J_try, dtype=np.float64),
                                     np.asarray(r_try, dtype=np.float64), aux_try)
            if not (finite(J_new, r_new)):
                run.offer(zc, F_try, aux_try)
                run.record(True, **{"lambda": lam})
                return "nonfinite"
            J, r, aux = J_new, r_new, aux_new
            F = 0.5 * float(r @ r)
            run.offer(zc, F, aux, jac=J if fresh else None, grad=J.T @ r if fresh else None, force=True)
            lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            nu = 2.0
            D = np.maximum(D, np.sum(J * J, axis=0))
            run.state.update({"lambda": lam, "nu": nu, "D": D})
            model = _LMModel(J, r, D)
            stop = run.record(True, **{"lambda": lam, "rho": rho})
            if degenerate(aux):
                return "degenerate_model"
            done, _, _ = _lm_converged(model, F, zc, tol, gtol, st)
            if done and not fresh:
                # a secant model says "converged": confirm with the exact Jacobian at zc (the standard
                # errors need it there anyway)
                if not refresh():
                    return "nonfinite"
            done = check() if done else None
            if done:
                return done
            if lam_reset[0]:
                lam, nu, lam_reset[0] = min(lam, lam0), 2.0, False
                run.state.update({"lambda": lam, "nu": nu})
            if stop:
                return "callback"
        elif broyden and not fresh:
            # the secant model predicted a decrease that did not come: replace it by the exact
            # Jacobian at zc and retry with the same damping
            if not refresh():
                return "nonfinite"
            stop = run.record(False, **{"lambda": lam, "rho": rho})
            if stop:
                return "callback"
        else:
            lam *= nu
            nu *= 2.0
            run.state.update({"lambda": lam, "nu": nu})
            stop = run.record(False, **{"lambda": lam, "rho": rho})
            if lam > lam_max:
                was = res_mode[0]
                done = escalate()
                if done:
                    return done
                if was or not res_mode[0]:
                    return "no_progress"
                lam, nu = lam0, 2.0  # on the resolution model, from the initial damping
                run.state.update({"lambda": lam, "nu": nu})
                continue
            if stop:
                return "callback"
    return escalate() or "max_iter"
