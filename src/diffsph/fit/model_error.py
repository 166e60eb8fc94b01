r"""The model's own resolution error as a noise term of the fit (``[model_error] method = "resolution"``).

Why: the coupled intensity curve of exp6 is not converged in dx at the fits' resolution. Its bursts
(each pressure wave that crosses the cloud raises the slip, the Reynolds number and so the burn rate
of every burning parcel at once) are as sharp as the gas resolves the wave: with the truth's
parameters the dx = 8 mm curve is chi^2 ~ 1050 from data made at 4 mm (90 points; the 4-mm model
itself: 78). A fit that treats the 8-mm curve as exact moves its parameters far beyond their errors to
chase that difference (docs/fitting.md, "Resolution"). Measuring everything at 4 mm costs ~3x per run.

What: before the final stage, at the current estimate theta (the end point of the stage before it, or
the start), the model curve of that stage's mode (coupled in the shipped configs) is computed at the fit's dx h and at a comparison resolution h_c
(``model_error.dx``; default h/2), each with its own closed-form scale and baseline fitted to the data,
so both are in data units. If the curve converges like I(h) = I_0 + C h^p (``model_error.order`` p),
Richardson's estimate of the fit resolution's error is

.. math:: e(t) = \frac{h^p}{|h_c^p - h^p|}\,|I_h(t) - I_{h_c}(t)|

(h_c = h/2, p = 1: twice the difference; h_c = 2h: the difference itself). Because the bursts of the two
resolutions are not at exactly the same samples, e is replaced by its running maximum over
+-``model_error.spread`` samples, and the fit's weights become

.. math:: w(t) = 1 / (\sigma(t)^2 + e(t)^2).

The term is fixed for the stage (a constant of the loss: derivatives are not changed by it), so the
stage's loss stays smooth; the chi^2, the Gauss-Newton errors and the profiles then include the model's
resolution error (larger, honest intervals). The report's ``model_error`` says where it was evaluated,
h, h_c, the factor, and how large e is against sigma.

This is a noise model, not a correction: it does not move the curve, it tells the fit which samples
the model at this dx cannot be trusted on. Its assumptions (an asymptotic order p, one evaluation point)
are written in the report; ``method = "none"`` is the previous behaviour.
"""
from __future__ import annotations

import dataclasses
import threading
import time
from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np
from scipy.ndimage import maximum_filter1d

from ..base.errors import ConfigError
from .optimize.evaluators import is_host

__all__ = ["richardson_factor", "running_max", "comparison_problem", "Background", "resolution_error"]


def richardson_factor(h: float, h_c: float, order: float) -> float:
    r""":math:`h^p / |h_c^p - h^p|`: the error of the curve at spacing ``h`` [m] per unit difference between
    the curves at ``h`` and ``h_c`` [m], for a convergence order ``order`` p > 0 (h != h_c)."""
    if not (h > 0 and h_c > 0 and order > 0):
        raise ConfigError(f"model_error: the spacings and order must be positive (dx {h:g}, dx_c {h_c:g}, p {order:g})")
    if abs(h - h_c) <= 1e-12 * h:
        raise ConfigError(f"model_error.dx = {h_c:g} m is the fit's own dx: nothing to compare with")
    return h ** order / abs(h_c ** order - h ** order)


def running_max(e, spread: int):
    """``max(e[i - spread : i + spread + 1])`` for every i (ends truncated); ``e`` (n,), returns (n,).
    (scipy's ``maximum_filter1d`` with ``mode="nearest"``: the repeated end values lie inside the window.)"""
    e = np.asarray(e, float)
    if spread <= 0:
        return e.copy()
    return maximum_filter1d(e, size=2 * int(spread) + 1, mode="nearest")


def _fit_dx(prob) -> float:
    dxs = {float(e.cfg["numerics"]["dx"]) for e in prob.experiments}
    if len(dxs) != 1 or not min(dxs) > 0:
        raise ConfigError(f"model_error: the experiments need one fixed numerics.dx (got {sorted(dxs)})")
    return dxs.pop()


def _curves(prob, values, mode, z=None):
    """The model curves (``mode``) in data units at ``values`` (n_exp, len(names)), one array per experiment.
    With ``z`` (the same point in the fit's coordinates) through the fit's own residual, whose compiled run
    the stage then reuses for a host-looped mode (:data:`diffsph.fit.problem.FD_BATCH`); else through
    :meth:`~diffsph.fit.problem.Problem.theta_loss_fn`."""
    if z is not None:
        r = prob.residual_fn(mode)
        if is_host(r):
            _r, aux = r(jnp.asarray(z), prob.data(mode))
            return [np.asarray(c) for c in aux["curves"]]
    f = prob.theta_loss_fn(mode)
    _L, curves = jax.jit(f)(jnp.asarray(values), prob.data(mode))
    return [np.asarray(c) for c in curves]


def comparison_problem(prob, settings: dict):
    """The comparison problem of ``prob``: the same config, data and parameter space at ``model_error.dx``
    (default half the fit's dx), not yet prepared. Its inert history does not depend on the parameters,
    so it can be prepared while the fit's first stage runs (:class:`Background`)."""
    from .problem import Problem  # the same config at another dx

    h = _fit_dx(prob)
    h_c = float(settings["dx"]) or 0.5 * h
    richardson_factor(h, h_c, float(settings["order"]))  # checks the settings before any run
    fc = prob.fc
    fc_c = dataclasses.replace(fc, fit=dict(fc.fit, overrides=list(fc.fit["overrides"]) + [f"numerics.dx={h_c!r}"]))
    return Problem(fc_c, curves=[e.curve for e in prob.experiments])


class Background:
    """``fn()`` on a daemon thread, started at once; :meth:`result` waits and returns its value or re-raises
    its exception in the caller. Used to prepare the comparison problem's inert history beside the fit's
    first stage: the SPH runs and XLA compilations release the GIL, and on CPU one run uses about one core
    (benchmarks/results/main_job.json). A daemon thread, so an interrupted fit does not wait for it."""

    def __init__(self, fn):
        self._out, self._err = None, None

        def target():
            try:
                self._out = fn()
            except BaseException as e:  # noqa: BLE001  (handed to the caller of result())
                self._err = e

        self._thread = threading.Thread(target=target, name="diffsph-model-error", daemon=True)
        self._thread.start()

    def result(self):
        self._thread.join()
        if self._err is not None:
            raise self._err
        return self._out


def resolution_error(prob, values, settings: dict, mode: str = "coupled", progress=None, log=None,
                     z=None, fine=None) -> dict:
    """Estimate the resolution error of ``prob``'s model curves in ``mode`` (the final stage's) at ``values``
    (n_exp, len(names)) and set it on ``prob`` (:meth:`~diffsph.fit.problem.Problem.set_model_sigma`).
    ``settings``: the config's ``[model_error]``; ``z``: optionally the same point in the fit's coordinates
    (then the curves come from the fit's residual functions, compiled once for the stage too); ``fine``:
    the :func:`comparison_problem` (prepared or not; or a :class:`Background` preparing it), else made here.
    Returns the report entry (plain floats and lists)."""
    if not prob.sigma_known:
        raise ConfigError("model_error.method = \"resolution\" needs curves with a sigma column (the error is "
                          "added to sigma in quadrature)")
    t0 = time.perf_counter()
    h = _fit_dx(prob)
    h_c = float(settings["dx"]) or 0.5 * h
    k = richardson_factor(h, h_c, float(settings["order"]))
    prob.set_model_sigma(None)
    if log:
        log(f"model error: the {mode} curve at dx = {h * 1e3:g} mm and at dx = {h_c * 1e3:g} mm "
            f"(inert history and one reactive run at the comparison resolution)")
    if isinstance(fine, Background):
        fine = fine.result()
    fine = fine if fine is not None else comparison_problem(prob, settings)
    if not fine.prepared:
        fine.prepare(progress=progress)
    c_fit, c_cmp = _curves(prob, values, mode, z), _curves(fine, values, mode, z)
    sig_m, per = [], []
    for e, a, b in zip(prob.experiments, c_fit, c_cmp):
        em = running_max(k * np.abs(a - b), int(settings["spread"]))
        if not np.all(np.isfinite(em)):
            raise ConfigError(f"model_error: the curves of experiment {e.name!r} are not finite at the estimate")
        sig = np.asarray(e.curve.sigma, float)
        sig_m.append(em)
        r = em / sig
        per.append(dict(experiment=e.name, rms_ratio=float(np.sqrt(np.mean(r * r))), max_ratio=float(np.max(r)),
                        samples_above_sigma=int(np.sum(r > 1.0)), n=int(r.size)))
    prob.set_model_sigma(sig_m)
    return dict(method="resolution", mode=mode, dx_m=h, dx_compare_m=h_c, order=float(settings["order"]), factor=k,
                spread=int(settings["spread"]), at=np.asarray(values, float).tolist(), experiments=per,
                sigma_model=[s.tolist() for s in sig_m], wall_s=time.perf_counter() - t0)


def describe(entry: Optional[dict]) -> Optional[str]:
    """One summary line for the report's ``model_error`` entry (None: no term)."""
    if not entry:
        return None
    parts = ", ".join(f"{p['experiment']}: rms {p['rms_ratio']:.2f} sigma, max {p['max_ratio']:.1f} sigma, "
                      f"{p['samples_above_sigma']}/{p['n']} samples above sigma" for p in entry["experiments"])
    return (f"model error (resolution): |I(dx {entry['dx_m'] * 1e3:g} mm) - I(dx {entry['dx_compare_m'] * 1e3:g} mm)| "
            f"x {entry['factor']:.3g} (order {entry['order']:g}) added to sigma in quadrature; {parts}")
