"""The result and per-iteration types of :func:`~diffsph.fit.optimize.minimize`, and the stop reasons
that count as converged."""
from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple, Optional

import numpy as np

from .stopping import STAT_REASONS

__all__ = ["METHODS", "CONVERGED_REASONS", "FitResult", "IterInfo"]

METHODS = ("lm", "optx-lm", "lbfgs", "adam")
#: the statistical tests of :mod:`.stopping` (its STAT_REASONS) and the relative ones
CONVERGED_REASONS = frozenset(STAT_REASONS) | frozenset({"gtol", "ftol", "xtol", "optx_converged"})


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
    convergence    : whether and why it stopped, the number that met (or missed) the test, its
                     threshold and the Jacobian it used (:func:`~diffsph.fit.optimize.stopping.summary`)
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
    convergence: Optional[dict] = None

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
