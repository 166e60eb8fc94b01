"""The one entry point of the optimisers: :func:`minimize` (methods, stopping, counting and resuming
are described in :mod:`diffsph.fit.optimize`)."""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable, Optional

import jax
import jax.numpy as jnp
import numpy as np

from ..transforms import ParamSpace
from .adam import run_adam
from .bookkeeping import Run, degenerate
from .evaluators import evaluators
from .lbfgs import run_lbfgs
from .lm import run_lm
from .optx import run_optx
from .result import CONVERGED_REASONS, METHODS, FitResult
from .stopping import summary as convergence_summary

__all__ = ["minimize"]


_RUNNERS = {"lm": run_lm, "optx-lm": run_optx, "lbfgs": run_lbfgs, "adam": run_adam}
_OPTIONS = {"lm": {"lambda0", "max_nonfinite", "lambda_max", "speculate", "broyden", "stat"}, "optx-lm": set(),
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
        ``lambda_max`` (1e16), ``speculate`` (True), ``broyden`` (False), ``stat`` (None: a
        :class:`~diffsph.fit.optimize.stopping.StatTest`, the statistical stopping tests in the data's
        units, with its confirming Jacobian at the loss's resolution); L-BFGS ``memory_size`` (10),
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
    prob = evaluators(residual_fn, has_aux, jac, args is not None)
    run = Run(method, space, callback, start_iteration, history, eval_history, counts,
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
    if reason in CONVERGED_REASONS | {"max_iter"} and degenerate(aux):
        reason = "degenerate_model"
    if run.eval_history:
        run.eval_history[-1] = run.fe
    aux_np = jax.tree_util.tree_map(np.asarray, aux) if aux is not None else None
    parts = getattr(run, "convergence_parts", None) or {}
    convergence = convergence_summary(reason, reason in CONVERGED_REASONS, parts.get("meas"), parts.get("stat"),
                                      parts.get("jacobian", "stage"), parts.get("classic"))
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
        convergence=convergence,
    )
