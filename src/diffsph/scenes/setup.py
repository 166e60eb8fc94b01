"""What every scene builder shares: the :class:`Setup` a run starts from, the gas model, the time grid,
gas states with masses from the summation, and the assembly of the initial State.

Masses are initialised *from the summation* (shared calibration notes): m_a = theta_g rho(x_a) / n_a
with n_a the kernel number density of the actual initial lattice, so the initial SPH density equals
the intended one exactly (a plain rho dx leaves a 0.18 % bias that stalls convergence).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import jax.numpy as jnp

from ..base.errors import ConfigError
from ..core.gas import scheme
from ..core.kernels import get_kernel
from ..core.model import GasModel, Model
from ..core.state import Gas, Memory, State, no_error
from . import lattice


@dataclass
class Setup:
    """A built scene: the initial ``state``, the burn ``params`` (a BurnParams pytree, or None), the static
    ``model`` and ``meta`` (names, counts, estimates for the summary)."""

    state: State
    params: object
    model: Model
    meta: dict


def gas_model(cfg, x, bc) -> GasModel:
    n, d = cfg["numerics"], cfg["domain"]
    ker = get_kernel(n["kernel"])
    if n["scheme"] == "gsph":
        K = 1  # nearest-neighbour pairs
    else:
        K = n["stencil"] or lattice.auto_stencil(x, n["eta"], ker.support, bc, d["x_min"], d["x_max"])
    if len(x) <= K + 1:
        raise ConfigError(f"numerics: {len(x)} particles are too few for a stencil of {K} neighbours per side")
    return GasModel(cfg["gas"]["gamma"], cfg["gas"]["R"], n["kernel"], n["eta"], K, n["alpha"], n["beta"],
                    n["alpha_u"], n["av_switch"], n["scheme"], n["second_order"], n["limiter"], n["predictor"])


#: the most steps a run can take: the step counter of ``State`` is an int32
MAX_STEPS = 2**31 - 1
#: the most records a run keeps in memory (``run.n_snapshots * run.records_per_snapshot``; each holds the
#: sensors and diagnostics, and two-phase runs with ``run.parcel_records`` a row per parcel)
MAX_RECORDS = 10**7
#: adaptive steps: the a-priori signal-speed bounds carry a safety margin (1.5 in the tubes, 1.2 in the
#: dusty shock) that the step from the flow does not need; the step estimate divides it out (module
#: ``diffsph.host.cost``: an estimate, printed before a run; the run counts its real steps)
APRIORI_MARGIN = 1.5


def dt_mode(cfg) -> str:
    """``numerics.dt_mode``, except that a signal-speed bound ``numerics.vmax`` > 0 asks for a fixed step."""
    n = cfg["numerics"]
    return "fixed" if n["vmax"] > 0 else n["dt_mode"]


def time_grid(cfg, dt_max: float):
    """(dt, n_sub, n_rec, n_snap) of the run (``diffsph.core.model.Model``).

    fixed: the largest step below ``dt_max`` (the a-priori bound) that fits a whole number ``n_sub`` of steps
    in every record interval; adaptive: ``dt`` is the largest step allowed, ``numerics.dt_max`` or the record
    interval t_rec = t_end / (n_snap n_rec) (0), rounded down to t_rec / n_sub. Refuses a grid the run cannot
    hold (:data:`MAX_STEPS`, :data:`MAX_RECORDS`; adaptive: the a-priori estimate :func:`steps_estimate`)
    with an error naming ``run.t_end`` / the record counts, before anything is allocated."""
    r, n = cfg["run"], cfg["numerics"]
    n_snap, n_rec = r["n_snapshots"], r["records_per_snapshot"]
    if n_snap * n_rec > MAX_RECORDS:
        raise ConfigError(f"run: n_snapshots x records_per_snapshot = {n_snap * n_rec:.3g} records; at most "
                          f"{MAX_RECORDS:.0e} are kept in memory")
    if not (math.isfinite(dt_max) and dt_max > 0):
        raise ConfigError(f"numerics: the stable time step is {dt_max!r} s; check the states, cfl and vmax")
    steps = r["t_end"] / dt_max
    if steps > MAX_STEPS:
        raise ConfigError(f"run.t_end = {r['t_end']:.6g} s needs about {steps:.3g} steps of dt = {dt_max:.3g} s; "
                          f"a run takes at most {MAX_STEPS} (the int32 step counter)")
    if dt_mode(cfg) == "adaptive":
        t_rec = r["t_end"] / (n_snap * n_rec)
        cap = n["dt_max"] or t_rec
        n_sub = max(1, math.ceil(t_rec / cap * (1.0 - 1e-12)))
    else:
        n_sub = max(1, math.ceil(r["t_end"] / (dt_max * n_snap * n_rec)))
    if n_sub * n_rec * n_snap > MAX_STEPS:
        raise ConfigError(f"run: {n_sub * n_rec * n_snap:.3g} steps (t_end and the record counts); a run takes "
                          f"at most {MAX_STEPS} (the int32 step counter)")
    return r["t_end"] / (n_sub * n_rec * n_snap), n_sub, n_rec, n_snap


def steps_estimate(cfg, dt_max: float, model: Model) -> int:
    """The steps a run is expected to take (``Setup.meta["steps_estimate"]``: the progress bar's total and
    the cost model's, :func:`diffsph.host.cost.estimate_run`): fixed, ``model.n_steps`` exactly; adaptive,
    t_end / (dt_max x :data:`APRIORI_MARGIN` x dt_aim) from the a-priori step ``dt_max`` at the same cfl
    (measured: Sod 450 particles 898 estimated / 525 taken; exp6_inert at dx 8 mm to 4 ms 5052 / 1769 --
    an estimate from above), at least ``model.n_steps``."""
    if model.dt_mode != "adaptive":
        return int(model.n_steps)
    est = cfg["run"]["t_end"] / (dt_max * APRIORI_MARGIN * model.dt_aim)
    return int(max(model.n_steps, math.ceil(est)))


def step_rule(cfg) -> dict:
    """The :class:`~diffsph.core.model.Model` fields of the time-step rule."""
    n = cfg["numerics"]
    if dt_mode(cfg) == "adaptive" and n["cfl_low"] >= n["dt_aim"]:
        raise ConfigError(f"numerics.cfl_low = {n['cfl_low']} must be below numerics.dt_aim = {n['dt_aim']} "
                          "(otherwise every adaptive step is redone)")
    return dict(dt_mode=dt_mode(cfg), cfl=n["cfl"], dt_aim=n["dt_aim"], cfl_low=n["cfl_low"])


def gas_state(x, xf, rho, vel, u, theta, gm, bc, x_min, x_max, dtype):
    """Gas state with masses from the summation: m = theta rho / n (n on the actual lattice; for
    gsph n = 1/V of the initial cells, so m = theta rho V exactly)."""
    xj = jnp.asarray(x)
    xfj = jnp.asarray(xf) if gm.scheme == "gsph" else None
    geom = scheme.geometry(xj, gm, bc, x_min, x_max, xfj)
    m = jnp.asarray(theta * rho) / geom.n
    cast = lambda a: None if a is None else jnp.asarray(a, dtype)
    return Gas(cast(xj), cast(vel), cast(u), cast(m), cast(xfj))


def assemble(cfg, g: Gas, dust, params, model: Model, **meta_extra) -> Setup:
    """The initial State (zero predictor memory, no error) and the Setup's metadata."""
    if model.gas.predictor == "hancock":
        if model.gas.scheme != "gsph":
            raise ConfigError("numerics.predictor = 'hancock' needs numerics.scheme = 'gsph' (it moves the Riemann "
                              "solver's reconstructed pair states)")
    zeros = jnp.zeros_like(g.x)
    zd = None if dust is None else jnp.zeros_like(dust.x)
    src = (zeros, zeros) if (dust is not None and model.gas.predictor == "hancock") else (None, None)
    mem = Memory(zeros, zeros, zd, zd, None if g.xf is None else zeros, jnp.zeros((), g.x.dtype), *src)
    # the clock is float64 in every precision: summing dt in float32 drifts by 3e-4 over 7e4 steps
    state = State(jnp.zeros((), jnp.float64), jnp.zeros((), jnp.int32), g, dust, mem, no_error(jnp.float64))
    meta = dict(
        scene=cfg["scene"]["name"], kind=cfg["scene"]["kind"], particles=int(g.x.shape[0]),
        contact_index=-1, stencil=model.gas.K, dt=model.dt, steps=model.n_steps,
        sensor_names=list(cfg["sensors"]["names"]), vmax_estimate=None,
        cloud_particles=0 if dust is None else int(dust.x.shape[0]),
    )
    meta.update(meta_extra)
    return Setup(state, params, model, meta)
