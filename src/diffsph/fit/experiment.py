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

The measured camera curves of the paper are not public; the shipped curves in ``fitting/data``
are synthetic (see ``fitting/README.md``).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Optional, Sequence

import jax.numpy as jnp
import numpy as np

from ..base.errors import ConfigError
from ..burn.rates import PARAM_UNITS, BurnParams
from ..exact.shocktube import arrival_times, ideal_shock_tube
from ..scenes import build, load_scene
from .coupled import coupled_curve_fn
from .data import load_curve
from .data import window as clip
from .frozen import frozen_curve_fn, frozen_parcels
from .history import cache_path, run_inert_history

__all__ = ["PARAM_NAMES", "ALIASES", "UNITS", "canonical_name", "burn_params", "sample_curve", "ExperimentSpec",
           "Experiment"]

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
        return dict(cached=bool(path is not None and path.is_file()), steps=int(math.ceil(t_end / float(self.model.dt))),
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
        """The stored inert State at the start record."""
        self._need()
        return self.history.state_at(self.b0)

    def grid_fn(self, mode: str, remat: str = "step"):
        """``(params: BurnParams, data) -> intensity on the record grid`` for ``mode``."""
        self._need()
        if mode == "frozen":
            dm = self.model.dust
            return frozen_curve_fn(self.settings, dm.d0, dm.rho_mat, self.history.dt_rec, self.observable)
        if mode == "coupled":
            return coupled_curve_fn(self.model, self.history.n_sub, self.n_rec, self.observable, remat)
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
