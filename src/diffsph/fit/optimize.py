r"""Optimisers for the (unconstrained) curve-fitting problem.

The problem is nonlinear least squares in the unconstrained coordinates ``z``
(see :mod:`diffsph.fit.transforms`)::

    minimise  L(z) = 1/2 sum_i r_i(z)^2 ,      r = residual_fn(z)

with ``r`` from :func:`diffsph.fit.loss.residuals` applied to the simulated
curve.  Each evaluation of ``r`` is one forward simulation, which dominates
the cost, so the optimisers are compared by *forward evaluations*.

Methods (``minimize(method, ...)``)
-----------------------------------
``"lm"`` (default)
    Levenberg--Marquardt, implemented here.  The step solves the damped
    normal equations ``(J^T J + lambda D) h = -J^T r`` through the SVD of the
    column-scaled Jacobian ``J D^{-1/2} = U S V^T`` (no squaring of the
    condition number; one factorisation per accepted point serves every
    trial ``lambda``).  ``D`` is Marquardt/MINPACK scaling: the running
    maximum of the squared column norms of ``J`` (floored at 1e-12 max D), so
    the method is invariant to rescaling of individual parameters.  Damping is
    Nielsen's (1999) update: with the gain ratio
    ``rho = (L(z) - L(z+h)) / (L(z) - 1/2|r + J h|^2)``, a step is accepted
    iff ``rho > 0``; then ``lambda *= max(1/3, 1 - (2 rho - 1)^3)``,
    ``nu = 2``; otherwise ``lambda *= nu``, ``nu *= 2``.  ``lambda_0 = 1``
    (relative to ``D``; smaller values take Gauss--Newton-like first steps
    that sent 2-3 of 13 starts of the 4-parameter toy into other basins, see
    docs/fitting.md).  Gauss--Newton is the ``lambda -> 0`` limit.
    Speculative Jacobian (option ``speculate``, default True): after an
    accepted step (and at the first trial) the trial point is evaluated
    together with its Jacobian -- the Jacobian's primal pass is the residual
    -- so an accepted step costs ``1 + p`` instead of ``1 + (1 + p)``; after
    a rejected or non-finite trial the next trial is a residual alone.  The
    iterates are the same with and without it up to the round-off between
    the (separately compiled) Jacobian's primal pass and the plain residual.
    Secant Jacobian (option ``broyden``, default False; Madsen, Nielsen &
    Tingleff 2004, sec. 3.4): after an accepted step ``h`` the Jacobian is
    updated by Broyden's (1965) rank-one formula
    ``J+ = J + (r(z+h) - r(z) - J h) h^T / (h^T h)`` instead of recomputed,
    so such a step costs one residual run.  The exact Jacobian is computed at
    the start, when a step taken on a secant model is rejected (then the trial
    is repeated with the exact model at the same damping), and when a secant
    model passes a convergence test (the test is repeated on the exact one;
    ``FitResult.jac`` is therefore always exact, as the standard errors need).
    Speculation is off with it.  Measured (docs/fitting.md, "Secant LM"):
    fewer evaluations for six parameters, not for two.
``"optx-lm"``
    ``optimistix.LevenbergMarquardt`` (classical trust region), stepped one
    ``step`` at a time through the same driver.  Needs the optional
    ``optimistix`` package.
``"lbfgs"``
    ``optax.lbfgs`` with its zoom line search (strong Wolfe), values and
    gradients of ``L`` by reverse mode, reused across iterations with
    ``optax.value_and_grad_from_state``.
``"adam"``
    ``optax.adam`` on ``L`` (first-order baseline; slow, see docs).

Iterations
    One iteration is one update of the optimiser state: one LM trial step
    (accepted or rejected), one L-BFGS update (with its whole line search), one
    Adam step.  ``history[0]`` is the loss at the start point and
    ``history[k]`` the loss of the current (best accepted) iterate after
    iteration ``k``.

Forward-evaluation counting
    ``forward_evals`` counts *forward-simulation equivalents* by this nominal
    rule (the raw counts ``n_residual``, ``n_jacobian``, ``n_gradient`` are
    returned too, so a different cost model can be applied):

    * residual evaluation: 1
    * forward-mode Jacobian (``jax.jacfwd``, default): ``1 + p`` -- the primal
      pass plus one tangent per parameter (JAX batches the ``p`` tangents, so
      wall time is usually lower; measured ratios in ``docs/fitting.md``);
    * reverse-mode Jacobian (``jac="rev"``): ``1 + m`` (primal plus one
      cotangent pass per residual, ``m`` = number of samples);
    * user ``jac_fn``: ``1 + p`` (its residual call plus ``p``);
    * one ``optimistix`` LM step: ``2 + p`` -- measured with counters: it
      linearises at every trial point (``jax.linearize``: 1 primal, and it
      stores the linearisation like reverse mode does) and re-materialises the
      damped Jacobian of the accepted point (``p`` tangents) plus one tangent
      for the predicted reduction, whether the step is accepted or not;
    * value and gradient of ``L`` (L-BFGS, Adam): 2 (primal + one reverse
      pass).  For L-BFGS every line-search trial is a value-and-gradient;
      their number is read from the line-search state.

Stopping (``tol``, ``gtol``)
    ``"gtol"``: LM: MINPACK's scale-free cosine
    ``max_j |J_j . r| / (|J_j| |r|) <= gtol``; L-BFGS/Adam:
    ``|grad L|_inf <= gtol``.  ``"ftol"``: LM: the *undamped* Gauss--Newton
    model predicts a reduction ``1/2 |P_J r|^2 <= tol * L`` (a first-order
    stationarity test that, unlike MINPACK's test on the damped step, does
    not fire on the tiny steps of a heavily damped iteration); L-BFGS: one
    iteration reduced ``L`` by at most ``tol * L``.  ``"xtol"``: LM: the
    Gauss--Newton step ``|h_GN| <= tol (|z| + tol)``; L-BFGS:
    ``|dz| <= tol (|z| + tol)``.  ``"optx_converged"``:
    optimistix's own Cauchy test with ``rtol = atol = tol``.  These four count
    as ``converged``.  Not converged: ``"max_iter"``, ``"interrupted"``
    (KeyboardInterrupt, e.g. Ctrl-C or raised by the callback),
    ``"nonfinite"``, ``"degenerate_model"`` (the residual function's aux says
    the model curve is zero, see :mod:`diffsph.fit.loss`), ``"callback"``
    (callback returned True), ``"no_progress"`` (LM damping overflow),
    ``"stalled"`` (Adam: the best loss improved by less than ``tol``
    relative over ``patience`` iterations -- with a constant learning rate
    Adam hovers around the optimum, so this is *not* reported as converged),
    ``"linesearch_failed"``, ``"optx:failed"`` (optimistix reported a failure).

Non-finite values
    Adam stops at the first non-finite loss; L-BFGS when the line search
    finds only non-finite trial points (optax then reports an infinite
    decrease error and takes a zero step; a line search that steps around a
    non-finite region by shrinking continues); LM rejects a non-finite
    trial step, increases the damping and retries, and stops with
    ``"nonfinite"`` after ``max_nonfinite`` (default 3) consecutive
    non-finite trials or at a non-finite Jacobian.  Every method returns the
    best finite point seen.

Resuming
    ``minimize(..., z0=saved_z, start_iteration=k)`` continues a run;
    ``max_iter`` is the *total* iteration budget.  ``resume=result`` (or a
    dict from :func:`load_checkpoint`) also restores history, counts and the
    LM damping; L-BFGS memory and Adam moments restart.
"""

from __future__ import annotations

import dataclasses
import math
import os
import weakref
from typing import Any, Callable, NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .loss import scaled_fit, weights_from_sigma
from .transforms import ParamSpace, from_unconstrained
from ..atomic import atomic_path

__all__ = [
    "METHODS",
    "CONVERGED_REASONS",
    "FitResult",
    "IterInfo",
    "minimize",
    "curve_residual_fn",
    "joint_residual_fn",
    "save_checkpoint",
    "load_checkpoint",
]

METHODS = ("lm", "optx-lm", "lbfgs", "adam")
CONVERGED_REASONS = frozenset({"gtol", "ftol", "xtol", "optx_converged"})


# ----------------------------------------------------------------------------
# results
# ----------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class FitResult:
    """Outcome of :func:`minimize` (numpy/Python values, host side).

    z, theta       : best point (unconstrained / physical; equal if no space)
    loss           : ``L`` at ``z``
    iterations     : total iterations (including ``start_iteration``)
    forward_evals  : forward-simulation equivalents (module docstring)
    converged      : ``reason in CONVERGED_REASONS``
    reason         : why it stopped
    history        : loss per iteration, ``history[0]`` at the start point
    eval_history   : ``forward_evals`` after each entry of ``history``
    n_residual, n_jacobian, n_gradient : raw evaluation counts
    grad           : ``grad L`` at ``z`` (None if not available)
    jac            : ``J`` at ``z`` when the method computed it there (LM)
    aux            : the residual function's aux at ``z`` (or None)
    method         : method name
    state          : method state needed to resume (LM: ``lambda``, ``nu``)
    """

    z: np.ndarray
    theta: np.ndarray
    loss: float
    iterations: int
    forward_evals: int
    converged: bool
    reason: str
    history: np.ndarray
    eval_history: np.ndarray
    n_residual: int
    n_jacobian: int
    n_gradient: int
    grad: Optional[np.ndarray]
    jac: Optional[np.ndarray]
    aux: Any
    method: str
    state: dict

    def cost(self, jacobian: float, gradient: float, residual: float = 1.0) -> float:
        """Total cost with measured per-call costs (in forward runs).

        ``n_residual * residual + n_jacobian * jacobian + n_gradient * gradient``;
        e.g. ``jacobian`` = measured time of ``jax.jacfwd`` / time of one
        forward run.  (For ``optx-lm`` a "Jacobian" is one optimistix step:
        one ``jax.linearize`` plus ``p + 1`` tangents.)
        """
        return (self.n_residual * residual + self.n_jacobian * jacobian
                + self.n_gradient * gradient)

    def summary(self, names=None) -> str:
        names = names or [f"theta[{k}]" for k in range(len(self.theta))]
        vals = ", ".join(f"{n}={v:.6g}" for n, v in zip(names, self.theta))
        return (f"{self.method}: {self.reason} ({'converged' if self.converged else 'NOT converged'})"
                f" after {self.iterations} it, {self.forward_evals} forward evals, "
                f"loss={self.loss:.6g}; {vals}")


class IterInfo(NamedTuple):
    """Passed to the callback after every iteration.

    method, iteration, loss (current best), z, theta, forward_evals,
    accepted (LM: whether the trial step was accepted; others True),
    extra (dict: LM ``lambda``; L-BFGS ``linesearch_steps``; ...)
    """

    method: str
    iteration: int
    loss: float
    z: np.ndarray
    theta: np.ndarray
    forward_evals: int
    accepted: bool
    extra: dict


# ----------------------------------------------------------------------------
# jitted evaluators, cached per residual function
# ----------------------------------------------------------------------------

class _Problem:
    def __init__(self, residual_fn, has_aux, jac, with_args, weak=False):
        # the cache below is keyed weakly by residual_fn: do not keep it alive
        ref = weakref.ref(residual_fn) if weak else (lambda: residual_fn)

        def f(z, args):
            fn = ref()
            if fn is None:  # pragma: no cover - only if called after the fn died
                raise RuntimeError("the residual function no longer exists")
            out = fn(z, args) if with_args else fn(z)
            r, aux = out if has_aux else (out, None)
            return jnp.asarray(r), aux

        def r_twice(z, args):
            r, aux = f(z, args)
            return r, (r, aux)

        def value_aux(z, args):
            r, aux = f(z, args)
            return 0.5 * jnp.sum(r * r), aux

        self.f = f
        self.residual = jax.jit(f)
        self.value_and_grad = jax.jit(jax.value_and_grad(value_aux, has_aux=True))
        self.loss = lambda z, args: value_aux(z, args)[0]
        if jac == "fwd":
            self.jac_kind = "fwd"
            self.res_jac = jax.jit(jax.jacfwd(r_twice, has_aux=True))
        elif jac == "rev":
            self.jac_kind = "rev"
            self.res_jac = jax.jit(jax.jacrev(r_twice, has_aux=True))
        elif callable(jac):
            self.jac_kind = "user"

            def res_jac(z, args):
                J = jac(z, args) if with_args else jac(z)
                return J, self.residual(z, args)

            self.res_jac = res_jac
        else:
            raise ValueError(f"jac must be 'fwd', 'rev' or a callable, got {jac!r}")
        self.cache = {}


_PROBLEMS: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _problem(residual_fn, has_aux, jac, with_args) -> _Problem:
    key = (bool(has_aux), jac if callable(jac) else str(jac), bool(with_args))
    try:
        per_fn = _PROBLEMS.setdefault(residual_fn, {})
    except TypeError:  # not weak-referenceable: no caching
        return _Problem(residual_fn, has_aux, jac, with_args)
    if key not in per_fn:
        per_fn[key] = _Problem(residual_fn, has_aux, jac, with_args, weak=True)
    return per_fn[key]


# ----------------------------------------------------------------------------
# bookkeeping shared by all methods
# ----------------------------------------------------------------------------

class _Run:
    def __init__(self, method, space, callback, start_iteration, history, eval_history,
                 counts, p, jac_kind):
        self.method = method
        self.space = space
        self.callback = callback
        self.it = int(start_iteration)
        self.history = [float(h) for h in history]
        self.eval_history = [int(e) for e in eval_history]
        self.n_res, self.n_jac, self.n_grad, self.fe = counts
        self.p = p
        self.jac_kind = jac_kind
        self.best = None  # dict(z, loss, aux, jac, grad)
        self.state = {}

    # counting -----------------------------------------------------------
    def count_residual(self, k=1):
        self.n_res += k
        self.fe += k

    def count_jacobian(self, m):
        """One Jacobian of an (m, p) residual: 1 + p (forward) or 1 + m (reverse)."""
        self.n_jac += 1
        self.fe += 1 + (m if self.jac_kind == "rev" else self.p)

    def count_gradient(self, k=1):
        self.n_grad += k
        self.fe += 2 * k

    # best-so-far --------------------------------------------------------
    def offer(self, z, loss, aux=None, jac=None, grad=None, force=False):
        """Keep (z, loss) if forced, the first offer, or finite and not worse."""
        loss = float(loss)
        b = self.best
        better = math.isfinite(loss) and (
            b is None or not math.isfinite(b["loss"]) or loss <= b["loss"])
        if force or b is None or better:
            self.best = dict(z=np.asarray(z), loss=loss, aux=aux, jac=jac, grad=grad)

    def theta(self, z):
        return self.space.theta_of(z) if self.space is not None else np.asarray(z)

    def start(self, loss):
        if not self.history:
            self.history.append(float(loss))
            self.eval_history.append(self.fe)

    def record(self, accepted=True, **extra) -> bool:
        """Close one iteration; returns True if the callback asks to stop."""
        self.it += 1
        self.history.append(self.best["loss"])
        self.eval_history.append(self.fe)
        if self.callback is None:
            return False
        z = self.best["z"]
        info = IterInfo(self.method, self.it, self.best["loss"], z, self.theta(z),
                        self.fe, bool(accepted), extra)
        return bool(self.callback(info))


def _finite(*arrays) -> bool:
    return all(bool(np.all(np.isfinite(np.asarray(a)))) for a in arrays)


def _degenerate(aux) -> bool:
    if isinstance(aux, dict) and "degenerate" in aux:
        return bool(np.any(np.asarray(aux["degenerate"])))
    return False


def _cosine(J, r) -> float:
    """MINPACK gtol measure: max_j |J_j . r| / (|J_j| |r|)."""
    rn = np.linalg.norm(r)
    if rn == 0:
        return 0.0
    cn = np.linalg.norm(J, axis=0)
    g = np.abs(J.T @ r)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(cn > 0, g / (cn * rn), 0.0)
    return float(np.max(c)) if c.size else 0.0


# ----------------------------------------------------------------------------
# Levenberg-Marquardt (own)
# ----------------------------------------------------------------------------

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
        inv = np.where(keep, 1.0 / np.where(keep, S, 1.0), 0.0)
        self.h_gn = -(Vt.T @ (inv * self.c)) / self.d
        self.pred_gn = 0.5 * float(np.sum(self.c[keep] ** 2))

    def step(self, lam):
        S = self.S
        return -(self.Vt.T @ (S * self.c / (S * S + lam))) / self.d

    def predicted(self, h):
        rJh = self.r + self.J @ h
        return 0.5 * float(self.r @ self.r) - 0.5 * float(rJh @ rJh)


def _lm_converged(model, F, zc, tol, gtol):
    if _cosine(model.J, model.r) <= gtol:
        return "gtol"
    if model.pred_gn <= tol * F:
        return "ftol"
    if np.linalg.norm(model.h_gn) <= tol * (np.linalg.norm(zc) + tol):
        return "xtol"
    return None


def _run_lm(prob, run, z, args, tol, gtol, max_iter, opt):
    lam0 = float(opt.get("lambda0", 1.0))
    max_nonfinite = int(opt.get("max_nonfinite", 3))
    lam_max = float(opt.get("lambda_max", 1e16))
    broyden = bool(opt.get("broyden", False))
    dtype = jnp.asarray(z).dtype

    def exact(zc):
        """Jacobian and residual at zc (one forward-mode Jacobian)."""
        J, (r, aux) = prob.res_jac(jnp.asarray(zc, dtype), args)
        run.count_jacobian(np.shape(J)[0])
        return np.asarray(J, dtype=np.float64), np.asarray(r, dtype=np.float64), aux

    def refresh():
        """Secant LM: replace the model at zc by the exact one; False if J or r is non-finite."""
        nonlocal J, r, aux, F, D, model, fresh
        J_e, r_e, aux_e = exact(zc)
        if not _finite(J_e, r_e):
            return False
        J, r, aux, fresh = J_e, r_e, aux_e, True
        F = 0.5 * float(r @ r)
        run.offer(zc, F, aux, jac=J, grad=J.T @ r, force=True)
        D = np.maximum(D, np.sum(J * J, axis=0))
        run.state["D"] = D
        model = _LMModel(J, r, D)
        return True

    J, r, aux = exact(z)
    zc = np.asarray(z, dtype=np.float64)
    F = 0.5 * float(r @ r)
    if not (math.isfinite(F) and _finite(J)):
        run.offer(zc, F, aux, force=True)
        run.start(F)
        return "nonfinite"
    run.offer(zc, F, aux, jac=J, grad=J.T @ r, force=True)
    run.start(F)
    if _degenerate(aux):
        return "degenerate_model"

    lam = float(run.state.get("lambda", lam0))
    nu = float(run.state.get("nu", 2.0))
    D = np.sum(J * J, axis=0)
    if "D" in run.state and np.shape(run.state["D"]) == D.shape:
        D = np.maximum(D, np.asarray(run.state["D"], dtype=np.float64))
    run.state.update({"lambda": lam, "nu": nu, "D": D})
    model = _LMModel(J, r, D)
    done = _lm_converged(model, F, zc, tol, gtol)
    if done:
        return done
    n_bad = 0
    speculate = bool(opt.get("speculate", True)) and not broyden
    last_accepted = True
    fresh = True  # J is the exact Jacobian at zc (not a secant update)
    while run.it < max_iter:
        h = model.step(lam)
        pred = model.predicted(h)
        z_try = zc + h
        J_try = None
        if speculate and last_accepted:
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
            elif J_try is None:
                J_try, (r_try, aux_try) = prob.res_jac(jnp.asarray(zc, dtype), args)
                run.count_jacobian(np.shape(J_try)[0])
            J_new, r_new, aux_new = (np.asarray(J_try, dtype=np.float64),
                                     np.asarray(r_try, dtype=np.float64), aux_try)
            if not (_finite(J_new, r_new)):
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
            if _degenerate(aux):
                return "degenerate_model"
            done = _lm_converged(model, F, zc, tol, gtol)
            if done and not fresh:
                # a secant model says "converged": confirm with the exact Jacobian at zc (the standard
                # errors need it there anyway)
                if not refresh():
                    return "nonfinite"
                done = _lm_converged(model, F, zc, tol, gtol)
            if done:
                return done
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
                return "no_progress"
            if stop:
                return "callback"
    return "max_iter"


# ----------------------------------------------------------------------------
# optimistix Levenberg-Marquardt
# ----------------------------------------------------------------------------

def _optx_bundle(prob, tol):
    key = ("optx", float(tol))
    if key in prob.cache:
        return prob.cache[key]
    try:
        import equinox as eqx
        import optimistix as optx
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "method='optx-lm' needs the optional packages optimistix and equinox "
            "(pip install optimistix); use method='lm' (built in) otherwise") from exc
    solver = optx.LevenbergMarquardt(rtol=tol, atol=tol)
    tags = frozenset()

    def fn(y, args):
        return prob.f(y, args)

    @eqx.filter_jit
    def init(y, args):
        f_struct, aux_struct = jax.eval_shape(fn, y, args)
        return solver.init(fn, y, args, {}, f_struct, aux_struct, tags)

    @eqx.filter_jit
    def step(y, state, args):
        y, state, aux = solver.step(fn, y, args, {}, state, tags)
        term, result = solver.terminate(fn, y, args, {}, state, tags)
        res = state.f_info.residual
        return (y, state, aux, term, result == optx.RESULTS.successful,
                0.5 * jnp.sum(res * res), state.num_accepted_steps)

    bundle = (init, step, optx)
    prob.cache[key] = bundle
    return bundle


def _run_optx(prob, run, z, args, tol, gtol, max_iter, opt):
    init, step, optx = _optx_bundle(prob, tol)
    state = init(z, args)
    y = z
    accepted_prev = 0
    first = True
    while run.it < max_iter:
        y, state, aux, term, ok, F, n_acc = step(y, state, args)
        n_acc = int(n_acc)
        new_acc = n_acc - accepted_prev
        accepted_prev = n_acc
        # measured (debug-callback counters): every step linearises at the
        # trial point (1 primal) and re-materialises the damped operator of
        # the accepted point (p tangents) plus one tangent for the predicted
        # reduction, accepted or not: 2 + p per step
        run.n_jac += 1
        run.fe += 2 + run.p
        F = float(F)
        if first:  # optimistix's first step only evaluates y0
            first = False
            run.offer(np.asarray(y), F, aux, force=True)
            run.start(F)
            if not math.isfinite(F):
                return "nonfinite"
            if _degenerate(aux):
                return "degenerate_model"
            continue
        if not math.isfinite(F):
            return "nonfinite"
        run.offer(np.asarray(y), F, aux, force=True)
        stop = run.record(new_acc > 0)
        if bool(term):
            return "optx_converged" if bool(ok) else "optx:failed"
        if not bool(ok):
            return "optx:failed"
        if stop:
            return "callback"
    return "max_iter"


# ----------------------------------------------------------------------------
# optax L-BFGS and Adam
# ----------------------------------------------------------------------------

def _lbfgs_bundle(prob, memory, ls_steps):
    key = ("lbfgs", int(memory), int(ls_steps))
    if key in prob.cache:
        return prob.cache[key]
    opt = optax.lbfgs(
        memory_size=memory,
        linesearch=optax.scale_by_zoom_linesearch(
            max_linesearch_steps=ls_steps, initial_guess_strategy="one"))

    @jax.jit
    def init(z, value, grad):
        state = opt.init(z)
        return optax.tree.set(state, value=value, grad=grad)

    @jax.jit
    def step(z, state, args):
        value_fn = lambda x: prob.loss(x, args)
        value, grad = optax.value_and_grad_from_state(value_fn)(z, state=state)
        updates, state = opt.update(grad, state, z, value=value, grad=grad, value_fn=value_fn)
        z_new = optax.apply_updates(z, updates)
        return (z_new, state, optax.tree.get(state, "value"), optax.tree.get(state, "grad"),
                optax.tree.get(state, "num_linesearch_steps"),
                optax.tree.get(state, "decrease_error"))

    prob.cache[key] = (init, step)
    return init, step


def _run_lbfgs(prob, run, z, args, tol, gtol, max_iter, opt):
    init, step = _lbfgs_bundle(prob, opt.get("memory_size", 10), opt.get("max_linesearch_steps", 30))
    (F, aux), g = prob.value_and_grad(z, args)
    run.count_gradient()
    F = float(F)
    run.offer(np.asarray(z), F, aux, grad=np.asarray(g), force=True)
    run.start(F)
    if not (math.isfinite(F) and _finite(g)):
        return "nonfinite"
    if _degenerate(aux):
        return "degenerate_model"
    if float(np.max(np.abs(g))) <= gtol:
        return "gtol"
    state = init(z, jnp.asarray(F, z.dtype), g)
    while run.it < max_iter:
        z_new, state, F_new, g_new, nls, dec_err = step(z, state, args)
        run.count_gradient(int(nls))
        F_new = float(F_new)
        if not (math.isfinite(F_new) and _finite(g_new, z_new)):
            run.record(False)
            return "nonfinite"
        dz = float(np.linalg.norm(np.asarray(z_new) - np.asarray(z)))
        zn = float(np.linalg.norm(np.asarray(z)))
        run.offer(np.asarray(z_new), F_new, None, grad=np.asarray(g_new))
        stop = run.record(True, linesearch_steps=int(nls))
        ls_failed = float(dec_err) > 0
        if math.isinf(float(dec_err)):
            # optax maps NaN/inf trial values to an infinite decrease error and
            # then takes a zero step: every trial point was non-finite
            return "nonfinite"
        F_old, z = F, z_new
        F = F_new
        if float(np.max(np.abs(g_new))) <= gtol:
            return "gtol"
        if not ls_failed and abs(F_old - F_new) <= tol * max(abs(F_new), 1e-300):
            return "ftol"
        if not ls_failed and dz <= tol * (zn + tol):
            return "xtol"
        if ls_failed and F_new >= F_old:
            return "linesearch_failed"
        if stop:
            return "callback"
    return "max_iter"


def _adam_bundle(prob, lr):
    key = ("adam", float(lr))
    if key in prob.cache:
        return prob.cache[key]
    opt = optax.adam(lr)

    @jax.jit
    def step(z, g, state, args):
        updates, state = opt.update(g, state, z)
        z_new = optax.apply_updates(z, updates)
        (F, aux), g_new = prob.value_and_grad(z_new, args)
        return z_new, state, F, aux, g_new

    prob.cache[key] = (opt.init, step)
    return opt.init, step


def _run_adam(prob, run, z, args, tol, gtol, max_iter, opt):
    init, step = _adam_bundle(prob, opt.get("learning_rate", 0.05))
    patience = int(opt.get("patience", 20))
    (F, aux), g = prob.value_and_grad(z, args)
    run.count_gradient()
    F = float(F)
    run.offer(np.asarray(z), F, aux, grad=np.asarray(g), force=True)
    run.start(F)
    if not (math.isfinite(F) and _finite(g)):
        return "nonfinite"
    if _degenerate(aux):
        return "degenerate_model"
    state = init(z)
    recent = [F]
    while run.it < max_iter:
        z, state, F, aux, g = step(z, g, state, args)
        run.count_gradient()
        F = float(F)
        if not (math.isfinite(F) and _finite(g)):
            run.record(False)
            return "nonfinite"
        run.offer(np.asarray(z), F, aux, grad=np.asarray(g))
        stop = run.record(True)
        if float(np.max(np.abs(np.asarray(g)))) <= gtol:
            return "gtol"
        recent.append(run.best["loss"])
        if len(recent) > patience:
            old = recent.pop(0)
            if old - recent[-1] <= tol * abs(recent[-1]):
                return "stalled"
        if stop:
            return "callback"
    return "max_iter"


_RUNNERS = {"lm": _run_lm, "optx-lm": _run_optx, "lbfgs": _run_lbfgs, "adam": _run_adam}
_OPTIONS = {"lm": {"lambda0", "max_nonfinite", "lambda_max", "speculate", "broyden"}, "optx-lm": set(),
            "lbfgs": {"memory_size", "max_linesearch_steps"},
            "adam": {"learning_rate", "patience"}}


# ----------------------------------------------------------------------------
# driver
# ----------------------------------------------------------------------------

def minimize(method: str, residual_fn: Callable, z0, *, max_iter: int = 200,
             tol: float = 1e-8, gtol: float = 1e-10, callback: Optional[Callable] = None,
             jac="fwd", has_aux: bool = False, args: Any = None,
             space: Optional[ParamSpace] = None, start_iteration: int = 0,
             resume: Any = None, options: Optional[dict] = None) -> FitResult:
    """Minimise ``1/2 |residual_fn(z)|^2`` over unconstrained ``z``.

    Parameters
    ----------
    method : ``"lm"`` | ``"optx-lm"`` | ``"lbfgs"`` | ``"adam"`` (module docstring).
    residual_fn : ``z -> r`` (or ``(z, args) -> r`` when ``args`` is given),
        jax-traceable; with ``has_aux=True`` it returns ``(r, aux)`` and a
        ``aux["degenerate"]`` flag (as from :func:`curve_residual_fn`) is
        honoured.  Pass data through ``args`` to reuse compiled code across
        data sets of equal shape (jitted evaluators are cached per function).
    z0 : start point (1-D).
    max_iter : total iteration budget (including ``start_iteration``).
    tol, gtol : stopping tolerances (module docstring).
    callback : ``callback(IterInfo) -> bool|None`` after every iteration;
        returning True stops (``reason="callback"``), raising
        KeyboardInterrupt stops (``"interrupted"``).  If it has a ``close()``
        method that is called at the end (e.g. :class:`~diffsph.fit.progress.ProgressBar`).
    jac : ``"fwd"`` (``jax.jacfwd``, default), ``"rev"`` (``jax.jacrev``) or
        ``jac_fn(z[, args]) -> J`` (shape ``(m, p)``); LM methods only.
    space : :class:`~diffsph.fit.transforms.ParamSpace` to report ``theta``.
    start_iteration, resume : see "Resuming" in the module docstring.
    options : method specific: LM ``lambda0`` (1.0), ``max_nonfinite`` (3),
        ``lambda_max`` (1e16), ``speculate`` (True), ``broyden`` (False); L-BFGS ``memory_size`` (10),
        ``max_linesearch_steps`` (30); Adam ``learning_rate`` (0.05),
        ``patience`` (20).

    Returns
    -------
    FitResult with the best point seen (also after Ctrl-C or a NaN).
    """
    if method not in _RUNNERS:
        raise ValueError(f"unknown method {method!r}; choose one of {', '.join(METHODS)}")
    opt = dict(options or {})
    unknown = set(opt) - _OPTIONS[method]
    if unknown:
        raise ValueError(f"unknown option(s) {sorted(unknown)} for method {method!r}; "
                         f"known: {sorted(_OPTIONS[method])}")
    if method == "optx-lm" and jac not in ("fwd",):
        raise ValueError("method='optx-lm' supports only jac='fwd'")
    history, eval_history, counts = [], [], (0, 0, 0, 0)
    state = {}
    if resume is not None:
        rd = dataclasses.asdict(resume) if isinstance(resume, FitResult) else dict(resume)
        z0 = rd["z"]
        start_iteration = int(rd["iterations"])
        history = list(np.asarray(rd.get("history", [])))
        eval_history = list(np.asarray(rd.get("eval_history", [])))
        counts = tuple(int(rd.get(k, 0)) for k in
                       ("n_residual", "n_jacobian", "n_gradient", "forward_evals"))
        if rd.get("method") == method:
            state = dict(rd.get("state") or {})
    z0 = jnp.asarray(z0, dtype=jnp.result_type(float))
    if z0.ndim != 1:
        raise ValueError(f"z0 must be 1-D, got shape {z0.shape}")
    if space is not None and space.size != z0.shape[0]:
        raise ValueError(f"z0 has {z0.shape[0]} entries but the space has {space.size}")
    prob = _problem(residual_fn, has_aux, jac, args is not None)
    run = _Run(method, space, callback, start_iteration, history, eval_history, counts,
               int(z0.shape[0]), prob.jac_kind if method in ("lm",) else "fwd")
    run.state = state
    reason = "max_iter"
    try:
        reason = _RUNNERS[method](prob, run, z0, args, float(tol), float(gtol),
                                  int(max_iter), opt)
    except KeyboardInterrupt:
        reason = "interrupted"
    finally:
        close = getattr(callback, "close", None)
        if callable(close):
            close()
    if run.best is None:  # interrupted before the first evaluation
        run.offer(np.asarray(z0), math.nan, None, force=True)
    best = run.best
    aux = best["aux"]
    if has_aux and aux is None and math.isfinite(best["loss"]) and reason != "interrupted":
        # L-BFGS line-search points carry no aux: evaluate once at the optimum
        _, aux = prob.residual(jnp.asarray(best["z"], z0.dtype), args)
        run.count_residual()
        best["aux"] = aux
    if reason in CONVERGED_REASONS | {"max_iter"} and _degenerate(aux):
        reason = "degenerate_model"
    if run.eval_history:
        run.eval_history[-1] = run.fe
    aux_np = jax.tree_util.tree_map(np.asarray, aux) if aux is not None else None
    return FitResult(
        z=np.asarray(best["z"], dtype=np.float64),
        theta=run.theta(best["z"]).astype(np.float64),
        loss=float(best["loss"]),
        iterations=run.it,
        forward_evals=int(run.fe),
        converged=reason in CONVERGED_REASONS,
        reason=reason,
        history=np.asarray(run.history, dtype=np.float64),
        eval_history=np.asarray(run.eval_history, dtype=np.int64),
        n_residual=run.n_res,
        n_jacobian=run.n_jac,
        n_gradient=run.n_grad,
        grad=None if best["grad"] is None else np.asarray(best["grad"], dtype=np.float64),
        jac=None if best["jac"] is None else np.asarray(best["jac"], dtype=np.float64),
        aux=aux_np,
        method=method,
        state=dict(run.state),
    )


# ----------------------------------------------------------------------------
# residual functions for curves
# ----------------------------------------------------------------------------

def curve_residual_fn(model: Callable, curve, space: Optional[ParamSpace] = None, *,
                      fit_baseline: bool = False) -> Callable:
    """Residual function ``z -> (r, aux)`` for one measured curve.

    ``theta = from_unconstrained(space, z)`` (or ``theta = z`` without a
    space), ``s = model(theta)`` must be the simulated curve on
    ``curve.t``; ``r`` is :func:`diffsph.fit.loss.residuals` with weights
    ``1/sigma^2`` if the curve has sigma.  ``aux`` holds ``degenerate``,
    ``scale`` and ``baseline``.  Use with ``minimize(..., has_aux=True)``.
    """
    y = jnp.asarray(curve.y)
    w = weights_from_sigma(curve.sigma)

    def residual_fn(z):
        theta = from_unconstrained(space, z) if space is not None else z
        fit = scaled_fit(model(theta), y, w, fit_baseline)
        return fit.residuals, {"degenerate": fit.degenerate, "scale": fit.scale,
                               "baseline": fit.baseline}

    return residual_fn


def joint_residual_fn(models, curves, space: ParamSpace, *, fit_baseline: bool = False):
    """Stacked residuals of several experiments with shared/per-experiment parameters.

    ``models[k](space.select(theta, k))`` simulates experiment ``k`` on
    ``curves[k].t``; each curve gets its own closed-form scale (and baseline).
    ``aux["degenerate"]`` is true if *any* model curve is degenerate;
    ``aux["scale"]``/``aux["baseline"]`` are per-experiment vectors.
    """
    if len(models) != len(curves) or len(curves) != space.n_experiments:
        raise ValueError(
            f"need one model per curve and space.n_experiments == {len(curves)} curves")
    ys = [jnp.asarray(c.y) for c in curves]
    ws = [weights_from_sigma(c.sigma) for c in curves]

    def residual_fn(z):
        theta = from_unconstrained(space, z)
        fits = [scaled_fit(mdl(space.select(theta, k)), ys[k], ws[k], fit_baseline)
                for k, mdl in enumerate(models)]
        return jnp.concatenate([f.residuals for f in fits]), {
            "degenerate": jnp.any(jnp.stack([f.degenerate for f in fits])),
            "scale": jnp.stack([f.scale for f in fits]),
            "baseline": jnp.stack([f.baseline for f in fits]),
        }

    return residual_fn


# ----------------------------------------------------------------------------
# checkpoints
# ----------------------------------------------------------------------------

def save_checkpoint(path, result: FitResult) -> None:
    """Save what :func:`minimize` needs to resume (``.npz``, written atomically).

    Stored: z, iterations, history, eval_history, the raw counts, the method
    and its resumable state (LM: ``lambda``, ``nu``, scaling ``D``).
    """
    path = os.fspath(path)
    payload = dict(
        z=result.z, iterations=result.iterations, history=result.history,
        eval_history=result.eval_history, n_residual=result.n_residual,
        n_jacobian=result.n_jacobian, n_gradient=result.n_gradient,
        forward_evals=result.forward_evals, method=np.str_(result.method))
    for k, v in (result.state or {}).items():
        payload[f"state__{k}"] = np.asarray(v, dtype=np.float64)
    with atomic_path(path, ".npz") as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **payload)


def load_checkpoint(path) -> dict:
    """Load a checkpoint as a dict usable as ``minimize(..., resume=...)``."""
    with np.load(os.fspath(path), allow_pickle=False) as d:
        raw = {k: d[k] for k in d.files}
    out = {k: v for k, v in raw.items() if not k.startswith("state__")}
    out["method"] = str(out["method"])
    for k in ("iterations", "n_residual", "n_jacobian", "n_gradient", "forward_evals"):
        out[k] = int(out[k])
    out["state"] = {k[len("state__"):]: (float(v) if v.ndim == 0 else v)
                    for k, v in raw.items() if k.startswith("state__")}
    return out
