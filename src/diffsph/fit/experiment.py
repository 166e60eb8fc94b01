r"""One experiment of a fit: its scene, its measured curve, its inert history and its model curves.

An :class:`Experiment` ties together

* the scene (a built-in name or a TOML file, plus overrides: the fit's resolution overrides,
  the burn model and settings of the fit config, the experiment's own overrides),
* the measured curve (:func:`diffsph.fit.data.load_curve`, windowed on the data clock),
* the time reference: data time zero is the incident shock's reflection at the end wall
  (``time_reference = "reflection"``, measured in the inert run exactly as ``diffsph run``
  reports ``t_reflection_s``) or the membrane rupture (``"rupture"``, the simulation clock; ``"membrane"`` is its old name);
  ``time_shift`` [s] is added to the file's times first,
* the camera exposure: the model curve is averaged over ``[t - e/2, t + e/2]`` around each
  frame's time stamp (``exposure = 0``: sampled instantaneously),
* the inert history (:func:`diffsph.fit.history.run_inert_history`) run once, to the end of the
  window, which gives the frozen histories, the stored start state of coupled mode and the
  reflection time.

The model curve of either mode lives on the history's record grid ``t_k = k dt_rec`` from the
start record ``k0`` (the last stored state before the hottest particle gets within ``margin`` of
the lowest allowed T_ign) to the end; :func:`sample_curve` maps it onto the data times.
Parameters enter as a vector in a fixed name order (:func:`burn_params`).

Frozen mode is :mod:`diffsph.fit.frozen` (the surrogate with the gas held); coupled mode is below.

The measured camera curves of the paper are not public; the shipped curves in ``fitting/data``
are synthetic (see ``fitting/README.md``).

Coupled mode: the full reactive two-phase SPH run at every evaluation
----------------------------------------------------------------------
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
(reverse mode) both work.  Reverse mode stores the scan's carries; ``remat`` chooses how
(:data:`diffsph.core.integrator.REMAT`):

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
import math
from typing import Optional, Sequence

import jax.numpy as jnp
import numpy as np

from ..base.errors import ConfigError
from ..burn.observable import parcel_intensity
from ..burn.rates import PARAM_UNITS, BurnParams
from ..core import integrator
from ..core.cloud import gas_at
from ..core.diagnostics import gas_fields
from ..core.exchange import burn_rate, relaxation_rates
from ..exact.shocktube import arrival_times, ideal_shock_tube
from ..scenes import build, load_scene
from .data import load_curve
from .data import window as clip
from .frozen import frozen_curve_fn, frozen_parcels
from .history import cache_path, run_inert_history

__all__ = ["PARAM_NAMES", "ALIASES", "UNITS", "canonical_name", "burn_params", "sample_curve", "ExperimentSpec",
           "Experiment", "parcel_burn_rates", "window_rates", "replay_rates", "free_rates", "coupled_curve_fn"]

#: fittable parameters: the BurnParams fields (SI, see diffsph.burn.rates.BurnParams), and their units
PARAM_NAMES = BurnParams._fields
UNITS = PARAM_UNITS
#: accepted spellings
ALIASES = {"E_a2": "Ea2", "E_a1": "Ea1", "Tign": None, "Z": None}


def canonical_name(name: str) -> Optional[str]:
    """The BurnParams field for a parameter name (``E_a2`` -> ``Ea2``), or None if unknown."""
    if name in PARAM_NAMES:
        return name
    return ALIASES.get(name)


def burn_params(base, names: Sequence[str], values):
    """``base`` (a BurnParams) with the fields ``names`` replaced by ``values[i]`` (traceable)."""
    values = jnp.asarray(values)
    return base._replace(**{n: values[i] for i, n in enumerate(names)})


def sample_curve(I, t0: float, dt_rec: float, t_obs, exposure: float = 0.0):
    """Model intensity at the frame times ``t_obs`` from ``I`` on the grid ``t0 + k dt_rec``.

    Without exposure: linear interpolation.  With exposure ``e``: the mean of the piecewise
    linear ``I`` over ``[t - e/2, t + e/2]`` (difference of its running integral); zero before the
    grid (nothing burns before the start state).  Linear in ``I``, so smooth in the parameters.
    """
    n = I.shape[0]
    grid = t0 + dt_rec * np.arange(n)
    t_obs = np.asarray(t_obs, float)
    if exposure <= 0:
        return jnp.interp(t_obs, grid, I, left=0.0, right=I[-1])
    C = jnp.concatenate([jnp.zeros((1,), I.dtype), jnp.cumsum(0.5 * (I[1:] + I[:-1]) * dt_rec)])
    hi = jnp.interp(t_obs + 0.5 * exposure, grid, C, left=0.0, right=C[-1])
    lo = jnp.interp(t_obs - 0.5 * exposure, grid, C, left=0.0, right=C[-1])
    return (hi - lo) / exposure


# ------------------------------------------------------------------------------------------------ coupled mode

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
    """Reactive run of ``n_rec`` records x ``n_sub`` steps from ``state0`` (:func:`diffsph.core.integrator.window`).

    Returns ``(intensity (n_rec + 1,), dust_mass (n_rec + 1,), err_code, final_state)``; entry 0
    is at ``state0``.  ``model`` must carry the burn settings (``model.burn``); traceable in
    ``params`` (and ``state0``).
    """
    (I, md), sN = integrator.window(state0, params, model, lambda s: _observe(s, params, model, observable),
                                    n_sub, n_rec, remat)
    return I, md, sN.err.code, sN


def replay_rates(data, params, model, k0: int, n_rec: int, bound: int, observable: str = "burn_rate",
                 remat: str = "step"):
    """Reactive run from ``data["state"]`` replaying the schedule ``data["dts"]``: the intensity and dust mass
    at the record times ``(k0 + j) * model.t_rec``, j = 0 .. n_rec (``model.t_rec``: the history's record
    interval), ``(I (n_rec + 1,), dust_mass (n_rec + 1,), err_code, final_state)``. ``bound``: the most
    steps between two record times (:meth:`~diffsph.fit.history.InertHistory.window_bound`). ``remat``:
    ``"none"`` keeps every step's residuals in reverse mode, otherwise ``jax.checkpoint`` per step."""
    if remat not in integrator.REMAT:
        raise ValueError(f"remat must be one of {integrator.REMAT}, got {remat!r}")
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


@dataclasses.dataclass(frozen=True)
class ExperimentSpec:
    """What the fit config says about one experiment (paths already resolved)."""

    name: str
    scene: str
    curve: str
    overrides: tuple = ()
    T_ign: Optional[float] = None
    time_reference: str = "reflection"
    time_shift: float = 0.0
    exposure: float = 0.0


class Experiment:
    """A built experiment (see the module docstring).

    ``spec`` ExperimentSpec; ``overrides`` the scene overrides applied before the experiment's own
    (the fit's resolution as ``--set`` texts, then its burn section as a typed ``(label, table)`` pair,
    :func:`diffsph.scenes.load.load_scene`); ``window`` [t0, t1] on the data clock [s]; ``history_dt`` record
    spacing [s]; ``observable`` ``burn_rate`` | ``burn_rate_rad``.
    Building loads and validates the scene and the curve (cheap); :meth:`prepare` runs the inert
    history (expensive, cached).
    """

    def __init__(self, spec: ExperimentSpec, overrides: Sequence[str], window, history_dt: float = 5e-6,
                 observable: str = "burn_rate", chunk_dt: float = 1e-4, use_cache: bool = True,
                 curve=None):
        self.spec = spec
        self.name = spec.name
        ov = list(overrides) + list(spec.overrides)
        try:
            self.cfg = load_scene(spec.scene, ov)
        except ConfigError as e:
            raise ConfigError(f"experiment {spec.name!r}: {e}") from None
        if not self.cfg["cloud"]["enabled"]:
            raise ConfigError(f"experiment {spec.name!r}: scene {spec.scene!r} has no particle cloud")
        if self.cfg["burn"]["model"] == "none":
            raise ConfigError(f"experiment {spec.name!r}: no burn model (set fit.burn_model)")
        self.setup = build(self.cfg)
        self.model = self.setup.model
        base = self.setup.params
        if spec.T_ign is not None:
            base = base._replace(T_ign=jnp.asarray(float(spec.T_ign), jnp.asarray(base.T_ign).dtype))
        self.base_params = base
        self.window = (float(window[0]), float(window[1]))
        raw = curve if curve is not None else load_curve(spec.curve, time_reference_shift=spec.time_shift)
        self.curve = clip(raw, *self.window)
        self.history_dt = float(history_dt)
        self.chunk_dt = float(chunk_dt)
        self.observable = observable
        self.use_cache = use_cache
        self.history = None
        self.k0 = None
        self.step_schedule = "held"  # adaptive steps, coupled mode: held | free (fit.step_schedule)

    # -- inert history -------------------------------------------------------------------------
    @property
    def settings(self):
        return self.model.burn

    def _history_end(self):
        """(t_end, after_reflection) of :meth:`prepare`'s inert history."""
        end = self.curve.t[-1] + 0.5 * self.spec.exposure + 4 * self.history_dt
        if self.spec.time_reference == "reflection":
            return None, max(end, 0.0) + 1e-5
        return end + 1e-5, None

    def inert_plan(self) -> dict:
        """What :meth:`prepare` will run before it runs: ``{cached, steps, particles, cloud_particles}``.
        ``steps`` to the history's end; with the reflection as time zero that end is the ideal
        shock tube's reflection time (:func:`diffsph.exact.shocktube.arrival_times`) plus the window
        and the 0.2 ms the measurement waits past the rise."""
        t_end, after = self._history_end()
        path = cache_path(self.setup, self.cfg, t_end=t_end, after_reflection=after, history_dt=self.history_dt,
                          chunk_dt=self.chunk_dt) if self.use_cache else None
        if t_end is None:
            c = self.cfg
            st = ideal_shock_tube(c["left"]["p"], c["left"]["rho"], c["right"]["p"], c["right"]["rho"],
                                  c["gas"]["gamma"], c["gas"]["R"])
            t_refl = arrival_times([], c["domain"]["x_membrane"], c["domain"]["x_max"], st).t_end
            t_end = t_refl + after + 2e-4 + self.chunk_dt
        m = self.setup.meta
        # steps per simulated second: the fixed step's, or the adaptive a-priori estimate's (scenes.setup.steps_estimate)
        rate = m.get("steps_estimate", self.model.n_steps) / float(self.cfg["run"]["t_end"])
        return dict(cached=bool(path is not None and path.is_file()), steps=int(math.ceil(t_end * rate)),
                    particles=int(m["particles"]), cloud_particles=int(m["cloud_particles"]), t_end_s=float(t_end))

    def prepare(self, T_low: float, margin: Optional[float] = None, progress=None) -> "Experiment":
        """Run (or load) the inert history and choose the start record for ``T_ign >= T_low``.

        ``margin`` [K] below ``T_low`` at which burning is taken to start: default 12 switch
        widths for the smooth switch (its tail there is exp(-12) = 6e-6), 1 K for the sharp one.
        """
        e = self.spec.exposure
        if self.history is None:
            t_end, after = self._history_end()
            self.history = run_inert_history(self.setup, self.cfg, t_end=t_end, after_reflection=after,
                                             history_dt=self.history_dt, chunk_dt=self.chunk_dt,
                                             use_cache=self.use_cache, progress=progress)
        h = self.history
        self.t_ref = h.t_reflection if self.spec.time_reference == "reflection" else 0.0
        if math.isnan(self.t_ref):
            raise ConfigError(f"experiment {self.name!r}: could not time the shock reflection at the end wall")
        self.t_obs = self.curve.t + self.t_ref  # data times on the simulation clock
        if self.t_obs[-1] + 0.5 * e > h.t[-1] + 1e-12:
            raise ConfigError(f"experiment {self.name!r}: the inert history ends at {h.t[-1]:.6g} s, before the "
                              f"window's end {self.t_obs[-1]:.6g} s")
        if margin is None:
            margin = 12.0 * self.settings.width if self.settings.smooth else 1.0
        t_ign = h.first_time_above(float(T_low) - margin)
        if not math.isfinite(t_ign):
            raise ConfigError(f"experiment {self.name!r}: no particle reaches {T_low - margin:.1f} K (lowest T_ign "
                              f"{T_low:g} K minus {margin:g} K) before {h.t[-1]:.4g} s: nothing would burn")
        self.T_low = float(T_low)
        self.b0 = h.boundary_before(t_ign)
        self.k0 = self.b0 * h.chunk
        self.t0 = float(h.t[self.k0])
        self.n_rec = h.n - 1 - self.k0
        return self

    def _need(self):
        if self.k0 is None:
            raise RuntimeError(f"experiment {self.name}: call prepare() first")

    # -- model curves --------------------------------------------------------------------------
    def frozen_data(self):
        """The history arrays from the start record (a pytree of jax arrays)."""
        self._need()
        h, k = self.history, self.k0
        return ((jnp.asarray(h.Td[k:]), jnp.asarray(h.Tg[k:]), jnp.asarray(h.Re[k:]), jnp.asarray(h.theta_d[k:])),
                jnp.asarray(h.m0))

    def coupled_data(self):
        """The stored inert State at the start record (adaptive steps: with the step schedule from there)."""
        self._need()
        return self.history.window_data(self.b0)

    def window_steps(self) -> int:
        """The steps of one coupled evaluation: ``n_rec`` records of ``n_sub`` steps (fixed), or the replayed
        schedule's from the start state to the end of the window (adaptive)."""
        self._need()
        h = self.history
        if not h.adaptive:
            return int(self.n_rec * h.n_sub)
        return int(h.steps.size - int(np.asarray(h.states.step)[self.b0]))

    def mean_dt(self) -> float:
        """The fixed step, or the mean accepted step of the adaptive inert history [s]."""
        h = self.history
        if h is None or not h.adaptive:
            return float(self.model.dt)
        return float(np.mean(h.steps))

    def grid_fn(self, mode: str, remat: str = "step"):
        """``(params: BurnParams, data) -> intensity on the record grid`` for ``mode``."""
        self._need()
        if mode == "frozen":
            dm = self.model.dust
            return frozen_curve_fn(self.settings, dm.d0, dm.rho_mat, self.history.dt_rec, self.observable)
        if mode == "coupled":
            h = self.history
            replay = (self.k0, h.window_bound(self.b0, self.n_rec)) if h.adaptive else None
            return coupled_curve_fn(self.model, h.n_sub, self.n_rec, self.observable, remat, replay,
                                    hold=self.step_schedule == "held")
        raise ValueError(f"mode must be 'frozen' or 'coupled', got {mode!r}")

    def data(self, mode: str):
        return self.frozen_data() if mode == "frozen" else self.coupled_data()

    def curve_fn(self, mode: str, names: Sequence[str], remat: str = "step"):
        """``(values (len(names),), data) -> model curve at the data times`` (traceable)."""
        g = self.grid_fn(mode, remat)
        base, t0, dt, t_obs, e = self.base_params, self.t0, self.history.dt_rec, self.t_obs, self.spec.exposure
        names = tuple(names)

        def f(values, data):
            return sample_curve(g(burn_params(base, names, values), data), t0, dt, t_obs, e)

        return f

    def grid_times(self) -> np.ndarray:
        """Record-grid times of the model curves on the *data* clock."""
        self._need()
        return self.t0 + self.history.dt_rec * np.arange(self.n_rec + 1) - self.t_ref

    def cloud_temperature(self, values, names) -> float:
        """Burn-rate weighted mean gas temperature at the burning parcels [K], from the frozen
        histories: the temperature at which tau_b2 "at the cloud" is quoted."""
        self._need()
        p = burn_params(self.base_params, tuple(names), values)
        dm = self.model.dust
        data = self.frozen_data()
        R, _ = frozen_parcels(data, p, self.settings, dm.d0, dm.rho_mat, self.history.dt_rec)
        R, Tg = np.asarray(R), np.asarray(data[0][1])
        return float(np.sum(R * Tg) / np.sum(R))
