r"""Gauss--Newton (Fisher) uncertainties at the optimum, with identifiability checks.

At the least-squares optimum ``z*`` with residual Jacobian ``J = dr/dz``
(``m x p``) the linearised covariance of the estimate is

.. math::

    C_z = s^2 (J^T J)^{-1},\qquad
    s^2 = \begin{cases} 1 & \text{sigma given (residuals are } (a s - y)/\sigma)\\
          2L/(n - p_\text{eff}) & \text{no sigma (residual variance estimate)}
          \end{cases}

with ``p_eff = p + n_linear``: the closed-form scale (and baseline) of
:mod:`diffsph.fit.loss` are fitted parameters too and use up degrees of
freedom (``n_linear`` = 1 per curve, 2 with a baseline).  With sigma given
``2L/(n - p_eff)`` is still reported as ``reduced_chi2``: a value far from 1
means the sigmas are mis-estimated (multiply ``cov`` by it to use the
empirical scatter instead).

``kind="sandwich"`` replaces ``s^2 (J^T J)^{-1}`` by the
heteroscedasticity-robust ``(J^T J)^{-1} J^T diag(r_i^2) J (J^T J)^{-1}``
(times ``n/(n - p_eff)``), for data without sigma whose noise level varies
along the curve.

Because the scale ``a*`` is eliminated in closed form, ``J`` is the
Jacobian of the *projected* residual ``a*(z) s(z) - y``; its Gram matrix
equals the Schur complement (the marginal information of ``z`` in the full
``(z, a)`` problem) up to terms proportional to the residual, so ``C_z`` is
the marginal covariance of ``z`` with the scale profiled out.

Physical parameters: ``theta = theta(z)`` with diagonal Jacobian
``D = d theta/d z`` (:func:`diffsph.fit.transforms.dtheta_dz`), so to first
order ``C_theta = D C_z D``, ``stderr_theta = D stderr_z`` and the
correlation matrix is the same in both coordinates.  For log-scale
parameters ``stderr_z`` (times ``d log theta/dz``) is the better-behaved
*relative* error when it is not small.

Identifiability
---------------
All spectral quantities use the column-scaled Jacobian ``Js = J N^{-1}``,
``N = diag(|J_j|)``, so they do not depend on the units or scaling of
individual parameters.  With singular values ``S_1 >= ... >= S_p`` of
``Js`` (``cond(Js^T Js) = (S_1/S_p)^2``):

* ``"no_effect"``: a zero column -- the curve does not depend on that
  parameter at all (e.g. a parameter saturated at its bound); stderr inf.
* ``"null_direction"``: ``S_k <= sv_rtol * S_1`` (default ``1e-8``,
  numerically zero).  The data constrain nothing along the right singular
  vector ``v_k``; it is reported (in ``z`` and in ``theta`` units) with the
  parameters that take part, and every parameter with a component
  ``|v_jk| > 1e-3`` gets ``stderr = inf``.  The covariance is the
  pseudo-inverse restricted to the other directions, so nothing crashes.
* ``"ill_conditioned"``: ``cond(Js^T Js) > cond_threshold`` (default
  ``1e10``) while the directions are still above ``sv_rtol`` -- errors are
  finite but huge along the reported weak directions (``"weak_direction"``).
* ``"correlation"``: ``|corr_ij| > corr_threshold`` (default ``0.99``)
  between two parameters with finite errors.
* ``"at_bound"``: ``d theta/d z`` is negligible (the transform saturated):
  the linearised theta error is meaningless (reported as inf).

A model in which two parameters enter only through their product gives an
exactly dependent pair of columns and is reported as a ``null_direction``
involving both (with log-scale transforms the direction is ``(1, -1)/sqrt 2``
in ``(log a, log b)``: only ``a*b`` is determined).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional, Sequence

import jax.numpy as jnp
import numpy as np

from .optimize.evaluators import evaluators
from .transforms import ParamSpace

__all__ = ["Issue", "Uncertainty", "gauss_newton_uncertainty", "fit_uncertainty", "COVERAGE_INFLATION",
           "widen_interval", "coverage_fractions", "inflation_factor", "measured_inflation", "measured_coverage"]


@dataclasses.dataclass(frozen=True)
class Issue:
    """One identifiability problem.

    kind    : ``no_effect`` | ``null_direction`` | ``weak_direction`` |
              ``ill_conditioned`` | ``correlation`` | ``at_bound`` | ``no_dof``
    params  : names involved
    value   : the number that triggered it (ratio, condition number, corr ...)
    vector  : direction in z (unit norm) for direction issues, else None
    message : human-readable explanation
    """

    kind: str
    params: tuple
    value: float
    vector: Optional[np.ndarray]
    message: str


@dataclasses.dataclass(frozen=True)
class Uncertainty:
    """Linearised uncertainty of a fit (all numpy).

    names, theta, stderr (theta units), rel_stderr (= stderr/|theta|),
    stderr_z, cov, cov_z, corr (NaN rows/cols for unidentifiable
    parameters), s2, dof, reduced_chi2, sigma_known, singular_values (of the
    column-scaled J, descending), condition (of the column-scaled J^T J),
    identifiable (bool per parameter), issues (tuple of :class:`Issue`).
    """

    names: tuple
    theta: np.ndarray
    stderr: np.ndarray
    rel_stderr: np.ndarray
    stderr_z: np.ndarray
    cov: np.ndarray
    cov_z: np.ndarray
    corr: np.ndarray
    s2: float
    dof: int
    reduced_chi2: float
    sigma_known: bool
    singular_values: np.ndarray
    condition: float
    identifiable: np.ndarray
    issues: tuple

    @property
    def separable(self) -> bool:
        """True if no identifiability issue was found."""
        return not self.issues

    def report(self) -> str:
        lines = [f"{'parameter':>12s} {'value':>13s} {'stderr':>11s} {'rel':>8s}"]
        for n, v, e, re_ in zip(self.names, self.theta, self.stderr, self.rel_stderr):
            lines.append(f"{n:>12s} {v:13.6g} {e:11.3g} {re_:8.2%}")
        lines.append(f"s2={self.s2:.4g} ({'sigma given' if self.sigma_known else 'from residuals'}),"
                     f" reduced chi2={self.reduced_chi2:.4g}, dof={self.dof},"
                     f" cond(scaled JtJ)={self.condition:.3g}")
        lines += [f"  ! {i.kind}: {i.message}" for i in self.issues]
        return "\n".join(lines)


def _direction_text(v, names, tol=0.1):
    parts = [f"{c:+.3f}*z[{n}]" for c, n in zip(v, names) if abs(c) > tol]
    return " ".join(parts) if parts else "(spread over all parameters)"


def gauss_newton_uncertainty(
        J, loss: float, *, sigma_known: bool, dtheta_dz_diag=None, theta=None,
        names: Optional[Sequence[str]] = None, n_linear: int = 1,
        corr_threshold: float = 0.99, cond_threshold: float = 1e10,
        sv_rtol: float = 1e-8, kind: str = "fisher", residuals=None) -> Uncertainty:
    """Covariance, standard errors, correlations and identifiability flags.

    Parameters
    ----------
    J : (m, p) residual Jacobian in z at the optimum.
    loss : ``0.5 * sum(r**2)`` at the optimum.
    sigma_known : True if the residuals were divided by the data's sigma.
    dtheta_dz_diag : (p,) diagonal transform Jacobian (default: identity, theta = z).
    theta : (p,) parameter values (for ``rel_stderr``; default ``nan``).
    names : parameter names (default ``theta[k]``).
    n_linear : closed-form linear parameters (scale/baseline) counted in the dof.
    corr_threshold, cond_threshold, sv_rtol : see the module docstring.
    kind : ``"fisher"`` (default) ``s^2 (J^T J)^+`` or ``"sandwich"``, the
        heteroscedasticity-robust ``(J^T J)^+ J^T diag(r^2) J (J^T J)^+ *
        n/(n - p_eff)`` (needs ``residuals``).  Use the sandwich when no sigma
        is given but the noise is not uniform (e.g. multiplicative camera
        noise); the Fisher form then mis-states the errors (by ~2x on the
        toy problem, see docs/fitting.md).
    residuals : (m,) residuals at the optimum (only for ``kind="sandwich"``).
    """
    if kind not in ("fisher", "sandwich"):
        raise ValueError(f"kind must be 'fisher' or 'sandwich', got {kind!r}")
    if kind == "sandwich" and residuals is None:
        raise ValueError("kind='sandwich' needs the residuals at the optimum")
    J = np.asarray(J, dtype=np.float64)
    if J.ndim != 2:
        raise ValueError(f"J must be 2-D (m, p), got shape {J.shape}")
    m, p = J.shape
    names = tuple(names) if names is not None else tuple(f"theta[{k}]" for k in range(p))
    D = np.ones(p) if dtheta_dz_diag is None else np.asarray(dtheta_dz_diag, np.float64)
    theta = np.full(p, np.nan) if theta is None else np.asarray(theta, np.float64)
    issues = []

    dof = int(m - p - n_linear)
    red = 2.0 * float(loss) / dof if dof > 0 else math.nan
    if dof <= 0:
        issues.append(Issue("no_dof", names, float(dof), None,
                            f"{m} data points leave {dof} degrees of freedom for "
                            f"{p} + {n_linear} fitted parameters"))
    s2 = 1.0 if sigma_known else red

    # column scaling
    cn = np.linalg.norm(J, axis=0)
    active = cn > 0
    if not np.all(np.isfinite(J)):
        raise ValueError("J contains NaN or inf")
    for j in np.flatnonzero(~active):
        issues.append(Issue("no_effect", (names[j],), 0.0, None,
                            f"the curve does not depend on {names[j]} (zero Jacobian column)"))
    idx = np.flatnonzero(active)
    Js = J[:, idx] / cn[idx]
    if idx.size:
        U, S, Vt = np.linalg.svd(Js, full_matrices=False)
    else:
        S, Vt = np.zeros(0), np.zeros((0, 0))
    smax = float(S[0]) if S.size else 0.0
    cond = (smax / float(S[-1])) ** 2 if S.size and S[-1] > 0 else math.inf
    if not S.size:
        cond = math.inf

    keep = S > sv_rtol * smax if S.size else np.zeros(0, bool)
    weak = (S ** 2 * cond_threshold < smax ** 2) & keep
    V = Vt.T  # columns: right singular vectors (in scaled coordinates)
    unident = ~active.copy()
    act_names = [names[j] for j in idx]
    for k in np.flatnonzero(~keep):
        vz = np.zeros(p)
        vz[idx] = V[:, k] / cn[idx]
        vz /= np.linalg.norm(vz)
        ratio = float(S[k] / smax) if smax > 0 else 0.0
        involved = tuple(act_names[i] for i in np.flatnonzero(np.abs(V[:, k]) > 1e-3))
        unident[idx[np.abs(V[:, k]) > 1e-3]] = True
        vth = vz * D
        nth = np.linalg.norm(vth)
        vth = vth / nth if nth > 0 else vth
        issues.append(Issue(
            "null_direction", involved, ratio, vz,
            f"the data cannot separate {', '.join(involved)}: singular value ratio "
            f"{ratio:.2e} <= {sv_rtol:g}; unconstrained combination "
            f"{_direction_text(vz, names)} (in theta: "
            + " ".join(f"{c:+.3f}*d{n}" for c, n in zip(vth, names) if abs(c) > 0.1)
            + ")"))
    if cond > cond_threshold and S.size:
        issues.append(Issue(
            "ill_conditioned", tuple(act_names), cond, None,
            f"cond(scaled J^T J) = {cond:.3g} > {cond_threshold:g}"))
    for k in np.flatnonzero(weak):
        vz = np.zeros(p)
        vz[idx] = V[:, k] / cn[idx]
        vz /= np.linalg.norm(vz)
        involved = tuple(act_names[i] for i in np.flatnonzero(np.abs(V[:, k]) > 0.1))
        issues.append(Issue(
            "weak_direction", involved, float(S[k] / smax), vz,
            f"poorly determined combination {_direction_text(vz, names)} "
            f"(singular value ratio {S[k] / smax:.2e}); errors are finite but large"))

    # covariance: pseudo-inverse over the kept directions
    Vk = V[:, keep]
    Sk = S[keep]
    cov_s = (Vk / Sk ** 2) @ Vk.T if Sk.size else np.zeros((idx.size, idx.size))
    if kind == "sandwich" and Sk.size:
        rr = np.asarray(residuals, np.float64).reshape(-1)
        meat = Js.T @ (Js * (rr * rr)[:, None])
        cov_s = cov_s @ meat @ cov_s * (m / dof if dof > 0 else math.nan)
        scale2 = 1.0
    else:
        scale2 = s2
    cov_z = np.zeros((p, p))
    cov_z[np.ix_(idx, idx)] = cov_s / np.outer(cn[idx], cn[idx])
    cov_z *= scale2
    var_z = np.diag(cov_z).copy()
    var_z[unident] = math.inf
    stderr_z = np.sqrt(var_z)

    # map to theta
    at_bound = np.abs(D) <= 1e-12 * np.maximum(np.abs(theta), 1e-300)
    at_bound &= np.isfinite(theta)
    for j in np.flatnonzero(at_bound):
        issues.append(Issue("at_bound", (names[j],), float(D[j]), None,
                            f"{names[j]} sits at a bound (d theta/dz = {D[j]:.2e}); "
                            "its linearised error is meaningless"))
    cov = cov_z * np.outer(D, D)
    with np.errstate(invalid="ignore"):
        stderr = np.abs(D) * stderr_z
    stderr = np.where(unident | at_bound, math.inf, stderr)
    for j in np.flatnonzero(unident | at_bound):
        cov[j, :] = cov[:, j] = math.nan
        cov_z[j, :] = cov_z[:, j] = math.nan

    ok = ~(unident | at_bound)
    corr = np.full((p, p), math.nan)
    if np.any(ok):
        sd = np.sqrt(np.diag(cov_z)[ok])
        with np.errstate(invalid="ignore", divide="ignore"):
            corr[np.ix_(ok, ok)] = cov_z[np.ix_(ok, ok)] / np.outer(sd, sd)
    okk = np.flatnonzero(ok)
    for a in range(len(okk)):
        for b in range(a + 1, len(okk)):
            i, j = okk[a], okk[b]
            if abs(corr[i, j]) > corr_threshold:
                issues.append(Issue(
                    "correlation", (names[i], names[j]), float(corr[i, j]), None,
                    f"{names[i]} and {names[j]} are correlated (corr = {corr[i, j]:+.4f}); "
                    "the data barely separate them"))
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = stderr / np.abs(theta)

    return Uncertainty(
        names=names, theta=theta, stderr=stderr, rel_stderr=rel, stderr_z=stderr_z,
        cov=cov, cov_z=cov_z, corr=corr, s2=float(s2), dof=dof, reduced_chi2=float(red),
        sigma_known=bool(sigma_known), singular_values=np.asarray(S), condition=float(cond),
        identifiable=ok, issues=tuple(issues))


def fit_uncertainty(result, residual_fn, *, sigma_known: bool, space: Optional[ParamSpace] = None,
                    n_linear: int = 1, has_aux: bool = False, args=None, jac="fwd",
                    **kwargs) -> Uncertainty:
    """:func:`gauss_newton_uncertainty` at a :class:`~diffsph.fit.optimize.FitResult`.

    Uses ``result.jac`` when the optimiser computed it at ``result.z`` (LM),
    otherwise evaluates ``J`` there (``jax.jacfwd``, 1 + p forward
    evaluations; ``jac="rev"`` or a callable as in ``minimize``).
    ``kwargs`` go to :func:`gauss_newton_uncertainty`.
    """
    z = jnp.asarray(result.z)
    J = result.jac
    r = None
    if J is None or kwargs.get("kind", "fisher") == "sandwich":
        J, (r, _) = evaluators(residual_fn, has_aux, jac, args is not None).res_jac(z, args)  # the shared cache
    if space is not None:
        D = space.jacobian_diag(z)
        names = space.names
        theta = np.asarray(result.theta)
    else:
        D, names, theta = None, kwargs.pop("names", None), np.asarray(result.theta)
    return gauss_newton_uncertainty(J, result.loss, sigma_known=sigma_known, dtheta_dz_diag=D,
                                    theta=theta, names=names, n_linear=n_linear,
                                    residuals=r, **kwargs)


# ------------------------------------------------------------------------------------ measured widening

#: The coverage targets of the reported intervals (issue 14): the truth inside the 1-sigma interval on
#: 55-80 % of twin records and inside the 2-sigma one on >= 90 %.
COVERAGE_ONE = (0.55, 0.80)
COVERAGE_TWO = 0.90

#: Measured widening of the reported intervals, by (fit.burn_model, the mode of the final stage): the factor
#: :func:`inflation_factor` found on the twin ensemble in the file named (``benchmarks/coverage.py``; synthetic
#: records with the shipped camera corruption, fitted by the shipped configs). Coupled mode has no entry: its
#: coverage has not been measured, so its intervals are reported as computed (and the report says so).
#: ``tests/test_fit_inflation.py`` recomputes each factor from its file.
COVERAGE_INFLATION = {
    ("oh", "frozen"): (1.2, "benchmarks/results/coverage_oh_frozen_frozen_config.json"),
    ("kv", "frozen"): (1.5, "benchmarks/results/coverage_kv_frozen_frozen_config.json"),
}


def widen_interval(value: float, lower, upper, factor: float):
    """``(lower', upper')`` = each side of ``[lower, upper]`` about ``value`` times ``factor``
    (``lower' = value - factor (value - lower)``); an open side (None) stays open."""
    lo = None if lower is None else float(value - factor * (value - lower))
    up = None if upper is None else float(value + factor * (upper - value))
    return lo, up


def coverage_fractions(rows, names, truth, factor: float = 1.0) -> dict:
    """Per parameter ``(one, two)``: the fractions of ``rows`` whose truth lies inside the reported 1-sigma
    interval widened by ``factor``, and inside the 2-sigma one (each side doubled) widened by ``factor``.

    ``rows``: twin-ensemble records as ``benchmarks/coverage.py`` writes them (``params``, ``intervals`` =
    the report's 1-sigma intervals, Gauss-Newton or profile-likelihood, ``converged``); only converged records
    count. ``truth``: the true value of each name."""
    use = [r for r in rows if r.get("converged")]
    m = max(len(use), 1)

    def inside(r, n, tv, k):
        lo, up = widen_interval(r["params"][n], r["intervals"][n]["lower"], r["intervals"][n]["upper"], k)
        return (lo is None or lo <= tv) and (up is None or tv <= up)

    return {n: (sum(inside(r, n, float(truth[n]), factor) for r in use) / m,
                sum(inside(r, n, float(truth[n]), 2.0 * factor) for r in use) / m) for n in names}


def inflation_factor(rows, names, truth, step: float = 0.05, k_max: float = 3.0) -> Optional[float]:
    """The smallest widening k = 1, 1 + step, ... <= k_max for which every parameter's coverage
    (:func:`coverage_fractions`) meets the targets: inside 2 sigma on >= :data:`COVERAGE_TWO` of the records
    and inside 1 sigma on at most ``COVERAGE_ONE[1]``; None when no k does (widening cannot mend an ensemble
    whose 1-sigma coverage passes 80 % before its 2-sigma one reaches 90 %: the intervals are then wrong in
    shape, not just in width)."""
    n_steps = int(round((k_max - 1.0) / step))
    for i in range(n_steps + 1):
        k = round(1.0 + i * step, 10)
        fr = coverage_fractions(rows, names, truth, k)
        if all(two >= COVERAGE_TWO for _, two in fr.values()):
            return k if all(one <= COVERAGE_ONE[1] for one, _ in fr.values()) else None
    return None


#: Coverage measured where no widening applies, by (fit.burn_model, final-stage mode, model_error.method):
#: ``({name: (inside 1 sigma, inside 2 sigma)}, converged records, the twin ensemble's file)``. Coupled O&H
#: with the model-error term over-covers (its 1-sigma fraction is above the target range with no widening),
#: so the report quotes it and leaves the intervals as computed (not narrowed on 18 converged records of
#: 20; docs/fitting.md, "Coverage"). The ensemble is the shipped config's (the MUSCL-Hancock predictor with
#: the step from the flow); the fractions count the converged records, as :func:`coverage_fractions` does.
#: ``tests/test_fit_inflation.py`` recomputes them from the file.
COVERAGE_MEASURED = {
    ("oh", "coupled", "resolution"): ({"c2": (16 / 18, 1.0), "T_ign": (17 / 18, 1.0)}, 18,
                                      "benchmarks/results/coverage_oh_coupled_coupled_config__model_error_hancock.json"),
}


def measured_coverage(burn_model: str, stage: str, model_error: str = "none"):
    """The :data:`COVERAGE_MEASURED` entry for a burn model, final-stage mode and ``model_error.method``,
    or None (not measured)."""
    return COVERAGE_MEASURED.get((burn_model, stage, model_error))


def measured_inflation(burn_model: str, stage: str):
    """``(factor, source)`` of :data:`COVERAGE_INFLATION` for a burn model and final-stage mode, or None."""
    return COVERAGE_INFLATION.get((burn_model, stage))
