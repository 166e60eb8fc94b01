r"""Statistical stopping tests of LM: converged when a further step could not matter to the data.

The classical tests (``gtol``, ``ftol``, ``xtol``) are relative to the loss or to ``z`` and know
nothing of the data's noise: on a loss that is rough on small scales they are never met (the gain
ratio of tiny late steps is noise), and a loose one can be met by a stalled fit. These tests measure
the last Gauss--Newton step in the data's own units instead. At the current point, with the
(column-scaled) Jacobian's SVD ``J diag(1/d) = U S V^T`` (:class:`~diffsph.fit.optimize.lm._LMModel`),

.. math::

    C_z = s^2 (J^T J)^+ ,\qquad \mathrm{se}_i = \sqrt{(C_z)_{ii}},\qquad
    h_{GN} = -(J^T J)^+ J^T r ,

    \text{step} = \max_i |h_{GN,i}| / \mathrm{se}_i ,\qquad
    \Delta\chi^2_{pred} = |P_J r|^2 / s^2 = h_{GN}^T C_z^{-1} h_{GN}

(``s^2 = 1`` when the residuals are divided by the data's sigma, else ``2L/(m - p - n_linear)``, as in
:mod:`diffsph.fit.uncertainty`; ``P_J`` the projector on the range of J). The fit is converged when

* ``"gn_step"``: ``step <= step_tol`` (default 0.1): the Gauss--Newton step moves no parameter by more
  than a tenth of its standard error, so the reported values and errors could not change materially; or
* ``"chi2_decrease"``: ``dchi2_pred <= chi2_tol`` (default 0.01): the linear model promises less than
  0.01 of chi^2 (the Mahalanobis length of the step is below 0.1; it bounds ``step``, since
  ``h_i^2 / C_ii <= h^T C^{-1} h``).

**At the loss's resolution.** Both numbers are only as good as the Jacobian. On a loss with structure
below the scale of its standard errors (the coupled SPH run: kinks of limiters, latches, wall
reflections), a local derivative (forward-mode AD, or differences with a tiny step) follows that
structure: near a kink its direction can be almost orthogonal to the residual, and the test would pass
on a fit stalled several standard errors from the minimum. So when a test passes on the stage's own
Jacobian and a ``confirm`` Jacobian is given, the test is repeated with central differences whose
steps are ``resolution`` (default 0.3) standard errors along every principal axis of the covariance
(``axes``) -- the slope of the loss on the scale the data resolve; the steps follow the errors they give
until the two agree (:mod:`~diffsph.fit.optimize.lm`, ``RES_AGREE``, ``RES_ITER``). If it still passes, the fit is converged and that Jacobian is the one the
result (and its uncertainty) carries; if not, LM goes on from the same point with it. A roughness of
amplitude dL in the loss perturbs such a slope by ~dL/(resolution sigma), i.e. the predicted
decrease by ~(dL/resolution)^2 in chi^2: 1e-4 for dL = 0.003 (the coupled exp6 loss, docs/fitting.md).

**Where the linear model fails.** Along a long, curved valley (two parameters that compensate each
other, e.g. c2 and Ea2 of a joint Arrhenius fit) the loss is far from quadratic on the scale of the
valley's own standard error: the Gauss--Newton step runs straight out of the valley and the loss *rises*
along it, however the Jacobian is taken, while ``dchi2_pred`` stays above 0.01 and LM's damped steps all
fail. Then a third test measures the decrease instead of predicting it:

* ``"chi2_realised"``: ``dchi2_pred <= line_chi2`` (default 1: the linear model puts the optimum within
  about one standard error) and the loss at ``z + t h_GN`` for ``t`` in ``line_t`` (one batch of runs) is
  nowhere lower than ``chi2_tol`` in chi^2 below the current loss: no step along the best direction the
  data resolve lowers chi^2 by 0.01. Where one does, LM takes the best of those points as its next step
  (a derivative-free move) and goes on.

The numbers go into the fit result's ``convergence`` dict (:func:`summary`).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Callable, Optional

import numpy as np

__all__ = ["StatTest", "measure", "passes", "summary", "STAT_REASONS"]

#: the stop reasons of these tests (they count as converged)
STAT_REASONS = ("gn_step", "chi2_decrease", "chi2_realised")


@dataclasses.dataclass(frozen=True)
class StatTest:
    """The statistical stopping test of LM (module docstring).

    sigma_known : the residuals are divided by the data's sigma (s^2 = 1), else s^2 = 2L/dof
    n_linear    : linear parameters eliminated in closed form (scales, baselines): dof = m - p - n_linear
    step_tol    : the Gauss--Newton step in standard errors below which a fit is converged
    chi2_tol    : the predicted chi^2 decrease below which a fit is converged
    resolution  : central-difference step of the confirming Jacobian, in standard errors
    axes        : the directions of those differences: ``"principal"`` (the principal axes of the
                  covariance, each step ``resolution`` standard errors along its own axis; a correlated
                  pair is sampled along its valley at the valley's scale) or ``"coordinate"`` (each
                  parameter alone, ``resolution`` marginal standard errors)
    confirm     : ``confirm(z, args, h_z) -> J`` (central differences with steps ``h_z`` in z: (p,) along
                  the axes, or (p, p) a step covariance), or None (the stage's Jacobian is trusted: a
                  smooth loss)
    line        : ``line(Z (B, p), args) -> (B,)`` the loss at a batch of points in z (the realised-decrease
                  test along the Gauss--Newton step, module docstring), or None (no such test)
    line_chi2   : the largest predicted chi^2 decrease at which that test applies (0: never)
    line_t      : the fractions of the Gauss--Newton step it evaluates
    """

    sigma_known: bool = True
    n_linear: int = 0
    step_tol: float = 0.1
    chi2_tol: float = 0.01
    resolution: float = 0.3
    axes: str = "principal"
    confirm: Optional[Callable] = None
    line: Optional[Callable] = None
    line_chi2: float = 1.0
    line_t: tuple = (0.125, 0.25, 0.5, 1.0)


def measure(model, F: float, st: StatTest) -> dict:
    """``step`` (GN step / stderr, max over parameters), ``dchi2_pred``, ``s2``, ``se_z`` and ``cov_z`` of an
    :class:`~diffsph.fit.optimize.lm._LMModel` at loss ``F``."""
    m, p = model.J.shape
    dof = m - p - int(st.n_linear)
    s2 = 1.0 if st.sigma_known else (2.0 * F / dof if dof > 0 else math.inf)
    S, Vt, d = model.S, model.Vt, model.d
    inv2 = np.where(model.keep, 1.0 / np.where(model.keep, S, 1.0) ** 2, 0.0)
    var = s2 * np.sum((Vt / d[None, :]) ** 2 * inv2[:, None], axis=0)  # diag of s^2 (J^T J)^+
    # a direction the data do not constrain (dropped singular value) has an infinite error
    dropped = ~model.keep
    if np.any(dropped):
        free = np.any(np.abs(Vt[dropped]) > 1e-3, axis=0)
        var = np.where(free, np.inf, var)
    se = np.sqrt(var)
    # the full covariance s^2 (J^T J)^+ in z (NaN where a direction is unconstrained)
    W = Vt / d[None, :]
    cov = s2 * (W.T * inv2[None, :]) @ W
    if not np.all(np.isfinite(var)):
        cov = np.full_like(cov, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(se > 0, np.abs(model.h_gn) / se, np.where(model.h_gn == 0, 0.0, np.inf))
    step = float(np.max(ratio)) if ratio.size else 0.0
    dchi2 = 2.0 * model.pred_gn / s2 if s2 > 0 else math.inf
    return dict(step=step, dchi2_pred=float(dchi2), s2=float(s2), se_z=se, cov_z=cov)


def passes(meas: dict, st: StatTest) -> Optional[str]:
    """The statistical reason met by ``meas`` (:func:`measure`), or None."""
    if meas["step"] <= st.step_tol:
        return "gn_step"
    if meas["dchi2_pred"] <= st.chi2_tol:
        return "chi2_decrease"
    return None


def summary(reason: str, converged: bool, meas: Optional[dict], st: Optional[StatTest], jacobian: str,
            classic: Optional[dict] = None) -> dict:
    """The ``convergence`` dict of a fit result: whether and why it stopped, the number that met (or
    missed) the test and its threshold, and the Jacobian the test used."""
    out = dict(converged=bool(converged), reason=reason, jacobian=jacobian)
    if meas is not None:
        out.update(gn_step_stderr=float(meas["step"]), dchi2_pred=float(meas["dchi2_pred"]), s2=float(meas["s2"]))
    if st is not None:
        out.update(step_tol=st.step_tol, chi2_tol=st.chi2_tol)
    if reason == "gn_step" and meas is not None:
        out.update(test="Gauss-Newton step in standard errors", value=float(meas["step"]), threshold=st.step_tol)
    elif reason == "chi2_decrease" and meas is not None:
        out.update(test="predicted chi^2 decrease", value=float(meas["dchi2_pred"]), threshold=st.chi2_tol)
    elif reason == "chi2_realised" and meas is not None and "line" in meas:
        out.update(test="realised chi^2 decrease along the Gauss-Newton step", value=float(meas["line"]["dchi2_best"]),
                   threshold=st.chi2_tol, line=meas["line"])
    elif classic is not None and reason in classic:
        out.update(test=classic[reason][0], value=float(classic[reason][1]), threshold=float(classic[reason][2]))
    return out
