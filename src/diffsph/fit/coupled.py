r"""``coupled`` fidelity: the full reactive two-phase SPH run at every evaluation.

Nothing burns before the hottest particle approaches the lowest ignition temperature the fit
allows, so a coupled evaluation does not start at the membrane: it starts from the inert
:class:`~diffsph.core.state.State` stored by the inert history run (:mod:`diffsph.fit.history`) at the
last chunk boundary before that moment, and runs the reactive stepper
(:func:`diffsph.core.integrator.step`, the burn model on) over the burn window with ``lax.scan`` --
records of ``n_sub`` steps, the cloud's burn rate after each.  Because the stored state carries
the predictor memory of the inert run, the continuation is exactly the run a full reactive
simulation would make (up to the burning the smooth switch's tails would have done before the
start, below ``exp(-margin/width)``).

Derivatives: everything is traceable, so ``jax.jacfwd`` (forward mode, the default for the
fit's few parameters: no stored trajectory, tangents batched) and ``jax.grad``/``jax.jacrev``
(reverse mode) both work.  Reverse mode stores the scan's carries; ``remat`` chooses how:

* ``"none"``  -- every step's residuals are kept (memory grows ~ steps x state size);
* ``"step"``  -- ``jax.checkpoint`` per step (one State per step kept, the step recomputed);
* ``"two_level"`` -- ``jax.checkpoint`` per record *and* per step: one State per record is kept
  and a record's ``n_sub`` steps are recomputed during the backward pass (memory ~ records +
  n_sub States, one extra forward recomputation).

Step schedule. With a fixed step the window is ``n_rec`` records of ``n_sub`` steps. With adaptive steps
(``numerics.dt_mode = "adaptive"``) the window *replays* the inert run's accepted steps from the start state
(``InertHistory.window_data``: the stored State and the schedule ``dts``, both data): the same steps at
every parameter value, so the loss has no steps from a step count that flips with the parameters, and the
records are the simulator's own (interpolated in time between the two steps around each record time,
:func:`diffsph.core.integrator.sample`). The step loops are scans of ``bound`` steps per record with a
``cond`` (:func:`diffsph.core.integrator.replay`), so forward, reverse and vmapped evaluation all work; the
burning's feedback on the flow is then not seen by the step size (the measured Courant number is still
checked against ``numerics.cfl_limit`` at every step).

A run that goes bad (non-finite, positivity, CFL ...) returns a NaN curve, which the optimisers
treat as a rejected, non-finite evaluation.
"""
from __future__ import annotations

import dataclasses
from functools import partial
from typing import Optional

import jax
import jax.numpy as jnp

from ..burn.observable import parcel_intensity
from ..core import integrator
from ..core.cloud import gas_at
from ..core.diagnostics import gas_fields
from ..core.exchange import burn_rate, relaxation_rates

__all__ = ["REMAT", "parcel_burn_rates", "window_rates", "replay_rates", "free_rates", "coupled_curve_fn"]

REMAT = ("none", "step", "two_level")


def parcel_burn_rates(state, params, model):
    """(burn rate per parcel -dm/dt [kg/(m^2 s)], parcel T_d) at ``state`` -- the quantities the
    simulator's ``burn_rate``/``burn_rate_rad`` records sum (:func:`diffsph.core.diagnostics.dust_diagnostics`)."""
    f, geom, cg = gas_fields(state, model)
    d = state.dust
    ga = gas_at(cg, f["rho"], state.gas.v, state.gas.u, f["p"], f["theta"], model)
    _, _, Re, _ = relaxation_rates(d, ga, cg, model)
    k, _ = burn_rate(d, ga, cg, Re, params, model)
    return k * d.m, d.T


def _observe(state, params, model, observable):
    rate, Td = parcel_burn_rates(state, params, model)
    return jnp.sum(parcel_intensity(rate, Td, observable)), jnp.sum(state.dust.m)


def window_rates(state0, params, model, n_sub: int, n_rec: int, observable: str = "burn_rate",
                 remat: str = "step"):
    """Reactive run of ``n_rec`` records x ``n_sub`` steps from ``state0``.

    Returns ``(intensity (n_rec + 1,), dust_mass (n_rec + 1,), err_code, final_state)``; entry 0
    is at ``state0``.  ``model`` must carry the burn settings (``model.burn``); traceable in
    ``params`` (and ``state0``).
    """
    if remat not in REMAT:
        raise ValueError(f"remat must be one of {REMAT}, got {remat!r}")
    step = partial(integrator.step, model=model)
    if remat in ("step", "two_level"):
        step = jax.checkpoint(step)

    def rec(s, p):
        s, _ = jax.lax.scan(lambda c, _: (step(c, p), None), s, None, length=n_sub)
        return s, _observe(s, p, model, observable)

    if remat == "two_level":
        rec = jax.checkpoint(rec)
    sN, (I, md) = jax.lax.scan(lambda s, _: rec(s, params), state0, None, length=n_rec)
    I0, m0 = _observe(state0, params, model, observable)
    return jnp.concatenate([I0[None], I]), jnp.concatenate([m0[None], md]), sN.err.code, sN


def replay_rates(data, params, model, k0: int, n_rec: int, bound: int, observable: str = "burn_rate",
                 remat: str = "step"):
    """Reactive run from ``data["state"]`` replaying the schedule ``data["dts"]``: the intensity and dust mass
    at the record times ``(k0 + j) * model.t_rec``, j = 0 .. n_rec (``model.t_rec``: the history's record
    interval), ``(I (n_rec + 1,), dust_mass (n_rec + 1,), err_code, final_state)``. ``bound``: the most
    steps between two record times (:meth:`~diffsph.fit.history.InertHistory.window_bound`). ``remat``:
    ``"none"`` keeps every step's residuals in reverse mode, otherwise ``jax.checkpoint`` per step."""
    if remat not in REMAT:
        raise ValueError(f"remat must be one of {REMAT}, got {remat!r}")
    obs = lambda s: _observe(s, params, model, observable)  # noqa: E731
    m = model if remat == "none" else dataclasses.replace(model, remat="step")
    sN, (I, md) = integrator.replay(data["state"], params, m, obs, k0 - 1, n_rec + 1, data["dts"], bound)
    # a schedule too short for the window leaves the clock before the last record: a bad run, not a curve
    code = sN.err.code | jnp.where(sN.t >= (k0 + n_rec) * model.t_rec, 0, 1).astype(jnp.int32)
    return I, md, code, sN


def free_rates(state0, params, model, k0: int, n_rec: int, observable: str = "burn_rate"):
    """Reactive run from ``state0`` with adaptive steps chosen afresh from the reactive flow (the schedule
    *not* held): the intensity and dust mass at the record times ``(k0 + j) * model.t_rec``, j = 0 .. n_rec,
    ``(I, dust_mass, err_code, final_state)``. The step count then changes with the parameters, so the loss
    has steps in it (``fit.step_schedule = "free"``: the comparison for the held schedule,
    benchmarks/adaptive_dt_fit.py); the step loops are ``while_loop`` s: forward mode and values only."""
    obs = lambda s: _observe(s, params, model, observable)  # noqa: E731
    _, sN, (I, md), _ = integrator.sample(state0, params, model, obs, k0 - 1, n_rec + 1)
    return I, md, sN.err.code, sN


def coupled_curve_fn(model, n_sub: int, n_rec: int, observable: str = "burn_rate", remat: str = "step",
                     replay: Optional[tuple] = None, hold: bool = True):
    """``(params, data) -> intensity on the record grid`` (NaN where the run went bad).

    Fixed steps: ``data`` is the start State and the window ``n_rec`` records of ``n_sub`` steps. Adaptive
    steps: ``replay = (k0, bound)`` (the start record and the steps-per-record bound) and ``data`` is
    ``dict(state, dts)`` (:meth:`~diffsph.fit.history.InertHistory.window_data`); ``model`` then has the
    history's record interval (``n_sub``). ``hold=False``: the steps are chosen afresh from the reactive run
    (:func:`free_rates`; values and forward mode only) instead of replayed."""

    if replay is None:
        def f(params, state0):
            I, _, code, _ = window_rates(state0, params, model, n_sub, n_rec, observable, remat)
            return jnp.where(code == 0, I, jnp.nan)

        return f
    k0, bound = replay
    hm = dataclasses.replace(model, n_sub=n_sub)

    def g(params, data):
        if hold:
            I, _, code, _ = replay_rates(data, params, hm, k0, n_rec, bound, observable, remat)
        else:
            I, _, code, _ = free_rates(data["state"], params, hm, k0, n_rec, observable)
        return jnp.where(code == 0, I, jnp.nan)

    return g
