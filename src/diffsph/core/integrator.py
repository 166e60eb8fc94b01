r"""Time integration: an exactly conservative mid-point scheme, with a fixed step or a step from the flow.

One force evaluation per step (lagged-derivative predictor, as in leapfrog):

    x_h = x^n + dt/2 v^n  (gsph: faces X_h = X^n + dt/2 v*^{n-1/2}),   v_h = v^n + dt/2 a^{n-1/2},   u_h = u^n + dt/2 du^{n-1/2}
    pair forces F_ab and shares S_ab evaluated at the mid-point state (x_h, v_h, u_h)
    v^{n+1} = v^n + dt sum_b F_ab / m_a  (+ exchange impulses with the particle phase)
    vbar = (v^n + v^{n+1}) / 2
    u^{n+1} = u^n - dt/m_a sum_b S_ab (vbar_a - vbar_b) + dt Q_a / m_a
    x^{n+1} = x^n + dt vbar

Because the kinetic-energy change equals sum_a m_a vbar_a (v^{n+1}_a - v^n_a) exactly, and every
force is a pair force whose work is handed to the internal energies of the pair, total energy is
conserved to round-off in a closed tube, not just to O(dt^2), whatever the sequence of steps. Mass is
constant (or moved between phases by exact merges). The scheme is second order in dt.

Choosing the step (``Model.dt_mode``):

* ``"fixed"``: ``n_sub`` steps of ``Model.dt`` per record; a run is three nested ``lax.scan``\ s
  (snapshots > records > steps). Differentiable in every mode (forward, reverse, finite differences).
* ``"adaptive"``: the step comes from the flow. Every step measures its Courant number
  C = dt * max_a rate_a (``rates.cfl_rate``: the Lagrangian signal speed over the cell width at the mid-point)
  and keeps rate = max_a rate_a in ``Memory.rate``; the next step is

      dt = min(dt_aim * cfl / rate, Model.dt)

  and a step whose measured C exceeds ``cfl`` is redone from the same state with dt from its own measured
  rate (:data:`MAX_TRIES` attempts), so accepted steps have C <= cfl and C stays near dt_aim * cfl. A step
  whose C falls below ``cfl_low * cfl`` (the signal rate dropped by more than 1 - cfl_low / dt_aim within the
  step, e.g. after a shock-strength spike of the impedance) is redone the same way, and the redo is kept when
  it lies closer to cfl without passing it; so C stays in [cfl_low, 1] x cfl except where the cap
  ``Model.dt`` holds the step down.
  Record times stay on their fixed grid ``k * t_rec``: each record is the linear interpolation in time of
  the records of the two states that bracket it (exact for the conserved totals; second order like the
  scheme). The run lands on ``t_end`` exactly: in the last snapshot interval the remaining time is split
  into equal steps (their number kept while the Courant estimate stays in [``LAND_LO``, ``LAND_HI``] x cfl).
  A snapshot interval ends on the last state before its end time (the next one takes the crossing step
  again), so only ``t_end`` is landed on. The step loops are ``lax.while_loop``\ s: forward mode
  (``jax.jvp``/``jacfwd``) and finite differences work; reverse mode does not (JAX cannot reverse a
  ``while_loop``) -- use ``dt_mode = "fixed"`` or replay a recorded step schedule (:func:`replay`), which
  runs bounded scans. The step size itself carries no derivative (``stop_gradient``): derivatives are
  those of the run with the step sequence held.

Failures (non-finite, non-positive density or energy, stencil overflow, CFL overrun, particles leaving
the tube) travel as values in ``State.err``; the host raises :class:`~diffsph.base.errors.SimulationError`
with where and when.
"""
from __future__ import annotations

import dataclasses
from functools import partial
from typing import Callable, NamedTuple, Optional

import jax
import jax.numpy as jnp

from .cloud import cloud_geometry
from .diagnostics import record, snapshot
from .exchange import exchange_step
from .gas import scheme
from .state import Gas, Memory, State, record_error

__all__ = ["step", "initial_memory", "advance", "advance_logged", "advance_replay", "start", "simulate", "sample",
           "replay", "window", "REMAT", "StepLog",
           "MAX_TRIES", "LAND_LO", "LAND_HI"]

#: attempts per adaptive step (the first and one redo with the step from the rejected one's measured rate); the
#: last is accepted whatever its Courant number (``cfl_limit`` still flags it)
MAX_TRIES = 2
#: the equal landing steps of the last snapshot interval keep their number while the Courant estimate of the
#: next one stays in [LAND_LO, LAND_HI] x cfl (otherwise the rest is split afresh at dt_aim x cfl)
LAND_LO, LAND_HI = 0.84, 0.99
#: reverse-mode storage of a window scan (:func:`window`): every step's residuals kept, one State per step
#: (``jax.checkpoint`` per step), or one State per record plus a record's steps recomputed
REMAT = ("none", "step", "two_level")
_EPS_COUNT = 1e-9  # relative slack when counting landing steps: rem/dt = n (1 + 1e-16) is n steps, not n + 1


def _gas_theta(state, model, geom):
    if state.dust is None:
        return jnp.ones_like(state.gas.x), None
    cg = cloud_geometry(state.gas, state.dust, geom, model, state.t)
    return 1.0 - cg.theta_d_gas, cg


def _exchange_sources(model, state) -> bool:
    """Does the step carry the exchange's source terms for the Hancock predictor (``Memory.sa``/``su``)?"""
    return model.gas.predictor == "hancock" and state.dust is not None


def _flags(new_gas: Gas, geom, rates, model, dt):
    N = new_gas.x.shape[0]
    fin = jnp.isfinite(new_gas.x) & jnp.isfinite(new_gas.v) & jnp.isfinite(new_gas.u)
    pos = (new_gas.u > 0) & (geom.n > 0)
    inside = (new_gas.x > model.x_min) & (new_gas.x < model.x_max) if model.bc == "wall" else jnp.ones(N, bool)
    cfl_a = dt * rates.cfl_rate
    checks = [(~fin, 1), (~pos, 2), (~geom.stencil_ok, 4), (cfl_a > model.cfl_limit, 8), (~inside, 16), (~geom.order_ok, 128)]
    code = jnp.zeros((), jnp.int32)
    bad_any = jnp.zeros(N, bool)
    for mask, bit in checks:
        code = code | jnp.where(jnp.any(mask), bit, 0).astype(jnp.int32)
        bad_any = bad_any | mask
    index = jnp.argmax(bad_any).astype(jnp.int32)
    return code, index, jnp.max(cfl_a)


def step(state: State, params, model, dt=None) -> State:
    """Advance one step of ``dt`` (default: the fixed ``model.dt``; a traced scalar of the gas dtype in
    adaptive runs). Pure: ``state -> state``; ``mem.rate`` of the result is the step's largest signal rate."""
    gm = model.gas
    dt = model.dt if dt is None else dt
    g, mem = state.gas, state.mem
    bc, x0, x1 = model.bc, model.x_min, model.x_max
    half = 0.5 * dt
    gh = scheme.half_state(g, mem, model, half)  # the pair rates' state (Hancock predictor: the step's start)
    dh = gc = None
    if state.dust is not None:
        d = state.dust
        dh = d._replace(x=d.x + half * d.v, v=d.v + half * mem.ad, T=d.T + half * mem.dTd)
        # the phases couple at the predicted mid-point state, whichever predictor the pair states use
        gc = scheme.half_state(g, mem, model, half, coupling=True) if gm.predictor == "hancock" else gh
    gx = gh if gc is None else gc
    geom = scheme.geometry(gx.x, gm, bc, x0, x1, gx.xf)
    half_state = state._replace(gas=gx, dust=dh)
    theta, cg = _gas_theta(half_state, model, geom)
    src = (mem.sa, mem.su) if _exchange_sources(model, state) else None
    r = scheme.rates(gh, theta, geom, model, state.t, half, src)

    vf = r.vface if gm.scheme == "gsph" else None
    if state.dust is None:
        v_new = g.v + dt * r.F / g.m
        vbar = 0.5 * (g.v + v_new)
        heat = scheme.heating(r, vbar, gm, bc, x0, x1)
        u_new = g.u + dt * heat / g.m
        x_new, xf_new = scheme.move(g, r, vbar, model, dt)
        new_gas = Gas(x_new, v_new, u_new, g.m, xf_new)
        new_dust = None
        new_mem = Memory(r.F / g.m, heat / g.m, None, None, vf)
        dcode = jnp.zeros((), jnp.int32)
    else:
        new_gas, new_dust, new_mem, dcode = exchange_step(state, gc, dh, geom, cg, r, params, model, dt)
    new_mem = new_mem._replace(rate=jnp.max(r.cfl_rate))
    code, index, cfl = _flags(new_gas, geom, r, model, dt)
    err = record_error(state.err, code | dcode, state.step, state.t, index, cfl)
    return State(state.t + dt, state.step + 1, new_gas, new_dust, new_mem, err)


def initial_memory(state: State, params, model) -> State:
    """Rates (and the signal rate) at t = 0 for the first predictor (one evaluation with dt = 0)."""
    m0 = dataclasses.replace(model, dt=0.0)
    z = jnp.zeros_like(state.gas.x)
    zd = None if state.dust is None else jnp.zeros_like(state.dust.x)
    src = (z, z) if _exchange_sources(model, state) else (None, None)
    s = state._replace(mem=Memory(z, z, zd, zd, None if state.gas.xf is None else z, jnp.zeros((), z.dtype), *src))
    out = step(s, params, m0)
    return state._replace(mem=out.mem)


# ----------------------------------------------------------------------------------------- fixed steps

def _scan_steps(state, params, model, n):
    f = partial(step, model=model)
    if model.remat == "step":
        f = jax.checkpoint(f)

    def body(s, _):
        return f(s, params), None

    state, _ = jax.lax.scan(body, state, None, length=n)
    return state


def window(state0, params, model, record_fn: Callable, n_sub: int, n_rec: int, remat: str = "step"):
    """Fixed steps of ``model.dt`` from ``state0``: ``record_fn(state)`` at ``state0`` and after each of ``n_rec``
    records of ``n_sub`` steps, stacked (entry 0 at ``state0``), and the final state: ``(records, final)``.

    ``remat`` (:data:`REMAT`) chooses what reverse mode stores: ``"none"`` every step's residuals (memory ~
    steps x state size), ``"step"`` one State per step (``jax.checkpoint`` per step, the step recomputed),
    ``"two_level"`` one State per record and a record's ``n_sub`` steps recomputed in the backward pass
    (memory ~ records + n_sub States, one extra forward run). Traceable in ``params`` and ``state0``."""
    if remat not in REMAT:
        raise ValueError(f"remat must be one of {REMAT}, got {remat!r}")
    f = partial(step, model=model)
    if remat in ("step", "two_level"):
        f = jax.checkpoint(f)

    def rec(s, p):
        s, _ = jax.lax.scan(lambda c, _: (f(c, p), None), s, None, length=n_sub)
        return s, record_fn(s)

    if remat == "two_level":
        rec = jax.checkpoint(rec)
    sN, recs = jax.lax.scan(lambda s, _: rec(s, params), state0, None, length=n_rec)
    r0 = record_fn(state0)
    return jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a[None], b]), r0, recs), sN


def _advance_fixed(s, params, model):
    """One snapshot interval: n_rec records of n_sub steps each, then a snapshot."""

    def rec_body(s, _):
        s = _scan_steps(s, params, model, model.n_sub)
        return s, record(s, params, model)

    s, recs = jax.lax.scan(rec_body, s, None, length=model.n_rec)
    return s, (recs, snapshot(s, params, model))


# -------------------------------------------------------------------------------------- adaptive steps

def _f64(a):
    return jnp.asarray(a, jnp.float64)


def _choose_dt(rate, t, plan, land, t_land, model):
    """(dt [float64], plan) of the next adaptive step (module docstring).

    ``rate``: the signal-rate estimate [1/s]; ``plan``: the equal landing steps still planned (-1: none);
    ``land``: split the time left to ``t_land`` into equal steps."""
    rate = _f64(rate)
    cap = model.dt
    dt_c = jnp.where(rate > 0, model.dt_aim * model.cfl / jnp.where(rate > 0, rate, 1.0), cap)
    dt_c = jnp.minimum(dt_c, cap)
    rem = t_land - t
    n_fresh = jnp.maximum(1.0, jnp.ceil(rem / dt_c * (1.0 - _EPS_COUNT)))
    n_keep = jnp.maximum(1.0, plan - 1.0)
    dt_k = rem / n_keep
    est = dt_k * rate / model.cfl
    keep = (plan >= 2) & (est <= LAND_HI) & (est >= LAND_LO) & (dt_k <= cap)
    n = jnp.where(keep, n_keep, n_fresh)
    return jnp.where(land, rem / n, dt_c), jnp.where(land, n, -1.0)


def _adaptive_step(s, params, model, plan, land, t_land):
    """One accepted adaptive step from ``s``: ``(state, plan, dt)`` (module docstring).

    The redo is a ``lax.cond``, not a ``while_loop``: a loop around the step cost 60 % more per step on
    XLA:CPU (its carry is copied every step), a cond 5 %."""
    dtype = s.gas.x.dtype

    def attempt(rate, pl):
        dt, pl = _choose_dt(jax.lax.stop_gradient(rate), jax.lax.stop_gradient(s.t), pl, land, t_land, model)
        dt_p = dt.astype(dtype)
        sn = step(s, params, model, dt=dt_p)
        last = land & (pl == 1)
        sn = sn._replace(t=jnp.where(last, t_land, sn.t))  # land exactly on t_end
        c = _f64(jax.lax.stop_gradient(dt_p * sn.mem.rate))
        return sn, pl, c, dt_p

    def redo(o):
        # from s again with dt from the step's own measured rate, split afresh; a step above cfl is replaced
        # by its redo, one below cfl_low x cfl only by a redo that is closer to cfl without passing it
        r = attempt(o[0].mem.rate, -1.0)
        take = (o[2] > model.cfl) | ((r[2] <= model.cfl) & (r[2] > o[2]))
        return jax.tree.map(lambda a, b: jnp.where(take, a, b), r, o)

    out = attempt(s.mem.rate, plan)
    for _ in range(MAX_TRIES - 1):
        # below the band only when the step was not held down by the cap (then a redo would be the same)
        low = (out[2] < model.cfl_low * model.cfl) & (_f64(out[3]) < model.dt * (1.0 - 1e-9))
        out = jax.lax.cond((out[2] > model.cfl) | low, redo, lambda o: o, out)
    sn, pl, _, dt_p = out
    return sn, pl, dt_p


class StepLog(NamedTuple):
    """The steps of an adaptive run: ``dt`` (L,) the accepted steps in order (gas dtype; zeros past
    ``n``), ``n`` the number of steps logged, ``full`` whether some did not fit (L too short)."""

    dt: jnp.ndarray
    n: jnp.ndarray
    full: jnp.ndarray


def _lerp(a, b, w):
    """(1 - w) a + w b leaf by leaf, in each leaf's dtype; integer leaves take ``b``."""

    def one(x, y):
        if jnp.issubdtype(x.dtype, jnp.floating):
            ww = w.astype(x.dtype)
            return x + ww * (y - x)
        return y

    return jax.tree.map(one, a, b)


def _by_pid(q, pid):
    return jnp.zeros_like(q).at[pid].set(q)


def _snap_lerp(a, b, w):
    """Snapshot dicts of the two states around a snapshot time, interpolated: the gas index by index,
    the cloud parcel by parcel (its arrays of ``a`` reordered to ``b``'s order by parcel identity)."""
    if "dust_pid" in a:
        pa, pb = a["dust_pid"], b["dust_pid"]
        a = {k: (_by_pid(v, pa)[pb] if k.startswith("dust_") and k != "dust_pid" else v) for k, v in a.items()}
    out = _lerp(a, b, w)
    return out


def sample(state, params, model, record_fn: Callable, k0, n_rec: int, *, land=False, t_land=None,
           dts=None, dts_base=None, bound: Optional[int] = None, log: int = 0):
    r"""Step from ``state`` and return ``record_fn`` at the record times ``(k0 + j) * model.t_rec``,
    j = 1 .. n_rec, each interpolated linearly in time between the records of the two states around it.

    Steps: adaptive (``dts`` None) or replayed from ``dts`` (the accepted steps of an adaptive run: step G
    is ``dts[G - dts_base]``, ``dts_base`` default ``state.step``; a replayed step that ends within
    round-off of ``t_land`` lands on it, as the recorded one did). ``bound``: with ``dts``,
    the most steps between two records: the step loops are then bounded ``lax.scan`` s with a ``cond``
    (reverse-mode differentiable); without it, ``while_loop``\ s. ``land`` (traced bool) with ``t_land``:
    land exactly on ``t_land`` (adaptive only). ``log`` > 0: also return a :class:`StepLog` of that length.

    Returns ``(s0, s1, records, extra)``: the last states before and at or after the last record time,
    the records stacked over j, and ``extra`` = dict(log=StepLog or None).
    """
    t_rec = model.t_rec
    k0 = jnp.asarray(k0, jnp.float64)
    step0 = state.step if dts_base is None else dts_base
    t_land = jnp.asarray(jnp.inf if t_land is None else t_land, jnp.float64)
    land = jnp.asarray(land)
    dtype = state.gas.x.dtype
    L = max(int(log), 1)
    buf0 = StepLog(jnp.zeros((L,), dtype), jnp.zeros((), jnp.int32), jnp.zeros((), bool))

    replayed = lambda s, p, dt: step(s, p, model, dt)  # noqa: E731
    if model.remat == "step":
        replayed = jax.checkpoint(replayed)  # reverse mode through a replay keeps one State per step

    def one_step(s, plan, buf):
        if dts is None:
            sn, plan, dt_p = _adaptive_step(s, params, model, plan, land, t_land)
        else:
            dt_p = dts[jnp.clip(s.step - step0, 0, dts.shape[0] - 1)]
            sn = replayed(s, params, dt_p)
            sn = sn._replace(t=jnp.where(land & (jnp.abs(sn.t - t_land) <= 1e-12 * t_land), t_land, sn.t))
        if log:
            i = sn.step - 1 - step0
            ok = i < L
            buf = StepLog(buf.dt.at[jnp.clip(i, 0, L - 1)].set(jnp.where(ok, dt_p, buf.dt[jnp.clip(i, 0, L - 1)])),
                          jnp.where(ok, i + 1, buf.n), buf.full | ~ok)
        return sn, plan, buf

    def steps_to(s0, s1, plan, buf, t_k):
        """Step until s1.t >= t_k; (s0, s1, plan, buf, n steps)."""
        if bound is None:
            def cond(c):
                return c[1].t < t_k

            def body(c):
                _, s1, plan, buf, n = c
                sn, plan, buf = one_step(s1, plan, buf)
                return s1, sn, plan, buf, n + 1

            return jax.lax.while_loop(cond, body, (s0, s1, plan, buf, jnp.zeros((), jnp.int32)))

        def body(c, _):
            def go(c):
                _, s1, plan, buf, n = c
                sn, plan, buf = one_step(s1, plan, buf)
                return s1, sn, plan, buf, n + 1

            return jax.lax.cond(c[1].t < t_k, go, lambda c: c, c), None

        c, _ = jax.lax.scan(body, (s0, s1, plan, buf, jnp.zeros((), jnp.int32)), None, length=bound)
        return c

    r_start = record_fn(state)

    def rec_body(carry, j):
        s0, s1, r0, r1, plan, buf = carry
        t_k = (k0 + 1.0 + j) * t_rec
        s0, s1, plan, buf, n = steps_to(s0, s1, plan, buf, t_k)
        # the records of the bracketing pair: none new (n = 0: several record times in one step), the
        # later one (n = 1: the earlier is the last pair's later one) or both (n >= 2)
        r1n = jax.lax.cond(n > 0, lambda a: record_fn(a[0]), lambda a: a[1], (s1, r1))
        r0n = jax.lax.switch(jnp.minimum(n, 2), [lambda a: a[1], lambda a: a[2], lambda a: record_fn(a[0])],
                             (s0, r0, r1))
        span = s1.t - s0.t
        w = jnp.where(span > 0, (t_k - s0.t) / jnp.where(span > 0, span, 1.0), 1.0)
        rec = _lerp(r0n, r1n, jnp.clip(w, 0.0, 1.0))
        if "t" in rec:
            rec["t"] = t_k.astype(rec["t"].dtype)
        return (s0, s1, r0n, r1n, plan, buf), rec

    carry0 = (state, state, r_start, r_start, jnp.asarray(-1.0, jnp.float64), buf0)
    (s0, s1, _, _, _, buf), recs = jax.lax.scan(rec_body, carry0, jnp.arange(n_rec, dtype=jnp.float64))
    return s0, s1, recs, dict(log=buf if log else None)


def _snapshot_index(state, model):
    """Index of the snapshot interval a state starts: the state is the last one before that interval's
    start time (less than one record interval before it: a step is at most ``model.dt <= t_rec``) or
    exactly on it (landed, or t = 0)."""
    x = state.t / (model.t_rec * model.n_rec)
    return jnp.ceil(x - _EPS_COUNT / model.n_rec)


def _advance_adaptive(s, params, model, land, i=None, log=0, dts=None):
    i = _snapshot_index(s, model) if i is None else jnp.asarray(i, jnp.float64)
    t_land = (i + 1.0) * model.t_rec * model.n_rec
    s0, s1, recs, extra = sample(s, params, model, partial(record, params=params, model=model), i * model.n_rec,
                                 model.n_rec, land=land, t_land=t_land, log=log, dts=dts,
                                 dts_base=None if dts is None else 0)
    span = s1.t - s0.t
    w = jnp.where(span > 0, (t_land - s0.t) / jnp.where(span > 0, span, 1.0), 1.0)
    snap = _snap_lerp(snapshot(s0, params, model), snapshot(s1, params, model), jnp.clip(w, 0.0, 1.0))
    snap["t"] = t_land.astype(snap["t"].dtype)
    landed = s1.t <= t_land  # (s1.t >= t_land always) on it: landed, or a step that ended exactly there
    # the next interval starts from the last state before this one's end (it takes the crossing step
    # again); on landing (or a step ending exactly there), from that state
    out = jax.tree.map(lambda a, b: jnp.where(landed, b, a), s0, s1)
    return out, (recs, snap), extra


def _advance(s, params, model, land=False, i=None):
    if model.dt_mode == "adaptive":
        out, rs, _ = _advance_adaptive(s, params, model, land, i)
        return out, rs
    return _advance_fixed(s, params, model)


advance = jax.jit(_advance, static_argnames=("model",))
"""Jitted single snapshot interval, for host-side loops that report progress:
``advance(state, params, model, land=False, i=None) -> (state, (records, snapshot))``. Adaptive runs:
``land`` (the last interval of a run) ends exactly on the interval's end time; ``i`` is the interval's
index (default: from ``state.t``)."""

advance_logged = jax.jit(lambda s, params, model, land, i, log: _advance_adaptive(s, params, model, land, i, log),
                         static_argnames=("model", "log"))
"""Adaptive :func:`advance` that also returns the step log of the interval (``log``: its length):
``(state, (records, snapshot), dict(log=StepLog))``."""

advance_replay = jax.jit(lambda s, params, model, land, i, dts: _advance_adaptive(s, params, model, land, i, dts=dts)[:2],
                         static_argnames=("model",))
""":func:`advance` with the steps of a recorded run (``dts``: all its accepted steps, step G is ``dts[G]``)."""

start = jax.jit(lambda state0, params, model: (lambda s: (s, record(s, params, model)))(initial_memory(state0, params, model)),
                static_argnames=("model",))
"""Jitted start: fills the predictor memory and returns (state, record at t = 0)."""


@partial(jax.jit, static_argnames=("model",))
def simulate(state0: State, params, model):
    """Whole run in one jitted, differentiable call. Returns (final_state, records, snapshots, record0).

    records: pytree of arrays with leading shape (n_snap, n_rec); snapshots: leading (n_snap,). Adaptive
    runs (``model.dt_mode``) end exactly on ``t_end`` and differentiate in forward mode only (module
    docstring).
    """
    state0 = initial_memory(state0, params, model)
    rec0 = record(state0, params, model)
    idx = jnp.arange(model.n_snap)
    final, (recs, snaps) = jax.lax.scan(lambda s, i: _advance(s, params, model, i == model.n_snap - 1, i),
                                        state0, idx)
    return final, recs, snaps, rec0


def replay(state0, params, model, record_fn: Callable, k0: int, n_rec: int, dts, bound: int):
    """Records at ``(k0 + j) * t_rec``, j = 1 .. n_rec, of the run from ``state0`` with the recorded steps
    ``dts`` (a schedule held fixed: e.g. during a fit); bounded scans, so every derivative mode works.
    Returns ``(final_state, records)``."""
    _, s1, recs, _ = sample(state0, params, model, record_fn, k0, n_rec, dts=dts, bound=bound)
    return s1, recs
