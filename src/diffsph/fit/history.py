r"""The inert history of an experiment: one inert two-phase run (the burn model switched off), recorded
per parcel, with stored States and the shock's reflection time; cached on disk.

The run is recorded every ``history_dt`` (default 5 us; ``n_sub`` steps of the fixed step, or -- adaptive
steps (``numerics.dt_mode = "adaptive"``) -- interpolated linearly in time between the two steps around each record time,
:func:`diffsph.core.integrator.sample`) with, for every cloud parcel (ordered by its identity ``pid``,
since the cloud is re-sorted along x each step):

* ``Td``  particle temperature [K] (drives the ignition switch),
* ``Tg``  gas temperature interpolated at the parcel [K] (O&H burn time, eq. 14),
* ``Re``  particle Reynolds number with the initial diameter d0 [-] (eq. 9's enhancement),
* ``theta_d`` cloud volume fraction at the parcel [-] (only for ``theta_factor="volume_fraction"``).

The same run also provides, at every chunk boundary (default every 0.1 ms), the full simulator
:class:`~diffsph.core.state.State`, so ``coupled`` mode starts from a stored inert state just before
the earliest ignition the T_ign bounds allow, the step schedule of an adaptive run (every accepted step,
``InertHistory.steps``: a coupled evaluation replays it, so the steps do not change with the parameters
and the loss stays smooth), and the reflection time of the incident shock at the end
wall (the experiments' time reference, :func:`diffsph.host.measure.reflection_time`). Histories are
cached on disk (:func:`cache_dir`), keyed by the resolved scene (without its burn section), the history
settings, the JAX version and a hash of the simulator's source files (:data:`SIMULATOR_PACKAGES`).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import time
from functools import partial
from pathlib import Path
from typing import NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np

from ..base.atomic import atomic_path
from ..base.cache import cache_dir
from ..base.errors import ConfigError, SimulationError
from ..core import integrator
from ..core.cloud import gas_at
from ..core.diagnostics import gas_fields, probe
from ..core.exchange import relaxation_rates
from ..host.api import error_text
from ..host.measure import reflection_time_or_nan, wall_sensor

__all__ = ["InertHistory", "parcel_record", "run_inert_history", "reflection_time", "cache_dir",
           "SIMULATOR_PACKAGES"]


# ----------------------------------------------------------------------------
# per-parcel record of an inert run
# ----------------------------------------------------------------------------

def parcel_record(state, model):
    """Per-parcel arrays at ``state``, ordered by parcel identity (``pid``).

    Returns a dict: ``Td``, ``Tg``, ``Re`` (at the current diameter, which equals d0 in an inert
    run), ``theta_d`` (M,), and scalars ``t``, ``max_Td``, ``p_sensors``/``T_sensors``
    (n_sensors,) for the time reference.  Uses the simulator's own interpolation of the gas at the
    parcels (:func:`diffsph.core.cloud.gas_at`) and its Reynolds number
    (:func:`diffsph.core.exchange.relaxation_rates`).
    """
    f, geom, cg = gas_fields(state, model)
    g, d = state.gas, state.dust
    ga = gas_at(cg, f["rho"], g.v, g.u, f["p"], f["theta"], model)
    _, _, Re, _ = relaxation_rates(d, ga, cg, model)

    def by_pid(q):
        return jnp.zeros_like(q).at[d.pid].set(q)

    return dict(
        t=state.t,
        Td=by_pid(d.T),
        Tg=by_pid(ga.T),
        Re=by_pid(Re),
        theta_d=by_pid(cg.theta_d),
        max_Td=jnp.max(d.T),
        p_sensors=probe(model, g.x, f["p"]),
        T_sensors=probe(model, g.x, f["T"]),
        err_code=state.err.code,
    )


@partial(jax.jit, static_argnames=("model", "n_sub", "n_rec"))
def _history_chunk(state, model, n_sub, n_rec):
    def rec_body(s, _):
        s, _ = jax.lax.scan(lambda c, _: (integrator.step(c, None, model), None), s, None, length=n_sub)
        return s, parcel_record(s, model)

    return jax.lax.scan(rec_body, state, None, length=n_rec)


@partial(jax.jit, static_argnames=("model", "log"))
def _adaptive_chunk(state, model, i, log):
    """One chunk of adaptive steps: ``model.n_rec`` records from chunk boundary ``i``; returns the last state
    before the next boundary (:func:`diffsph.core.integrator.sample`), the records and the step log."""
    s0, s1, recs, extra = integrator.sample(state, None, model, lambda s: parcel_record(s, model),
                                            i * model.n_rec, model.n_rec, log=log)
    landed = s1.t <= (i + 1.0) * model.n_rec * model.t_rec  # a step that ended exactly on the boundary
    out = jax.tree.map(lambda a, b: jnp.where(landed, b, a), s0, s1)
    return out, recs, extra["log"]


_start = jax.jit(lambda s, model: integrator.initial_memory(s, None, model), static_argnames=("model",))
_record0 = jax.jit(parcel_record, static_argnames=("model",))


class InertHistory(NamedTuple):
    """Particle histories of one inert run on a uniform record grid ``t = k * dt_rec``.

    t (n,), Td/Tg/Re/theta_d (n, M) ordered by pid, m0 (M,) initial parcel masses, max_Td (n,),
    p_sensors/T_sensors (n, n_sensors), dt_rec, n_sub (steps per record of the fixed step; adaptive:
    ``dt_rec / model.dt``), chunk (records per stored state), states: a State pytree whose leaves have
    a leading axis over the stored chunk boundaries (record indices ``0, chunk, 2 chunk, ...``; adaptive:
    the last state before each boundary time, or on it), t_reflection (s, or nan),
    wall_s (run time; 0 when read from the cache), cached (bool), steps: the accepted steps of an adaptive
    run in order (float (n_steps,), step G of the run is ``steps[G]``; None for a fixed step).
    """

    t: np.ndarray
    Td: np.ndarray
    Tg: np.ndarray
    Re: np.ndarray
    theta_d: np.ndarray
    m0: np.ndarray
    max_Td: np.ndarray
    p_sensors: np.ndarray
    T_sensors: np.ndarray
    dt_rec: float
    n_sub: int
    chunk: int
    states: object
    t_reflection: float
    wall_s: float
    cached: bool
    steps: Optional[np.ndarray] = None

    @property
    def n(self) -> int:
        return int(self.t.shape[0])

    def state_at(self, b: int):
        """The stored State at chunk boundary ``b`` (record index ``b * chunk``), as jax arrays."""
        return jax.tree.map(lambda a: jnp.asarray(a[b]), self.states)

    def boundary_before(self, t: float) -> int:
        """Index of the last stored chunk boundary at or before time ``t`` (0 if none)."""
        tb = self.t[:: self.chunk][: self.n_boundaries]
        return int(max(0, np.searchsorted(tb, t, side="right") - 1))

    @property
    def n_boundaries(self) -> int:
        return int(jax.tree.leaves(self.states)[0].shape[0])

    @property
    def adaptive(self) -> bool:
        return self.steps is not None

    def window_data(self, b: int):
        """What a coupled evaluation from chunk boundary ``b`` takes as data: the stored State, and for an
        adaptive run the step schedule from there on (``dict(state, dts)``)."""
        st = self.state_at(b)
        if not self.adaptive:
            return st
        g = int(np.asarray(self.states.step)[b])
        return dict(state=st, dts=jnp.asarray(self.steps[g:]))

    def window_bound(self, b: int, n_rec: int) -> int:
        """The most steps a coupled evaluation from boundary ``b`` over ``n_rec + 1`` records takes between
        two record times (the length of its bounded step scans), from the schedule."""
        g = int(np.asarray(self.states.step)[b])
        # the clock as the stepper sums it: t_{G+1} = t_G + dt_G, one float64 addition after the other
        t = np.add.accumulate(np.concatenate([[float(np.asarray(self.states.t)[b])], self.steps[g:].astype(float)]))
        k0 = b * self.chunk
        tk = (k0 + np.arange(n_rec + 1)) * self.dt_rec
        first = np.searchsorted(t, tk, side="left")  # steps done when s.t >= t_k first holds
        if first[-1] >= t.size:
            raise ValueError("the step schedule ends before the window")
        return int(max(1, np.max(np.diff(np.concatenate([[0], first])))))

    def first_time_above(self, T: float) -> float:
        """First record time at which the hottest parcel exceeds ``T`` (inf if never)."""
        i = np.nonzero(self.max_Td > T)[0]
        return float(self.t[i[0]]) if i.size else math.inf


def reflection_time(t, p_sensors, model, cfg) -> float:
    """Arrival of the incident shock at the end wall (= its reflection): the one rule of
    :func:`diffsph.host.measure.reflection_time` on the end-wall sensor; nan without one."""
    return reflection_time_or_nan(t, p_sensors, cfg)


#: the packages whose source decides an inert history (the simulator below the host layer); a cached
#: history is invalid when any of their files changes
SIMULATOR_PACKAGES = ("base", "core", "physics", "burn", "exact", "scenes")


def _source_hash() -> str:
    """Hash of the simulator's source: every file of :data:`SIMULATOR_PACKAGES` (by package, so
    moving or adding a file there changes it, and nothing outside them does)."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for pkg in SIMULATOR_PACKAGES:
        for p in sorted((root / pkg).rglob("*")):
            if p.suffix not in (".py", ".toml") or not p.is_file():
                continue
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()[:16]


def _cache_key(cfg, n_sub, chunk, t_end) -> str:
    scene = {k: v for k, v in cfg.items() if k not in ("burn", "run", "scene")}
    payload = dict(scene=scene, n_sub=int(n_sub), chunk=int(chunk), t_end=float(t_end), jax=jax.__version__,
                   x64=bool(jax.config.jax_enable_x64), src=_source_hash(), v=2)
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()[:24]


def _save_npz(path: Path, arrays: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path, ".npz") as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **arrays)


def _grid(dt: float, history_dt: float, chunk_dt: float):
    """(steps per record, record spacing [s], records per stored State) of a history."""
    n_sub = max(1, int(round(history_dt / dt)))
    dt_rec = n_sub * dt
    return n_sub, dt_rec, max(1, int(round(chunk_dt / dt_rec)))


def cache_path(setup, cfg, *, t_end: Optional[float] = None, after_reflection: Optional[float] = None,
               history_dt: float = 5e-6, chunk_dt: float = 1e-4) -> Optional[Path]:
    """Where :func:`run_inert_history` caches this history (None: no cache directory); ``is_file()``
    says whether a run would be skipped."""
    cdir = cache_dir()
    if cdir is None:
        return None
    n_sub, _, chunk = _grid(float(setup.model.dt), history_dt, chunk_dt)
    key_end = float(t_end) if t_end is not None else -float(after_reflection)
    return cdir / f"inert-{_cache_key(cfg, n_sub, chunk, key_end)}.npz"


def run_inert_history(setup, cfg, *, t_end: Optional[float] = None, history_dt: float = 5e-6,
                      chunk_dt: float = 1e-4, after_reflection: Optional[float] = None,
                      use_cache: bool = True, progress=None) -> InertHistory:
    """Run the scene of ``setup`` inertly (burn model off) and record the particle histories.

    Either to ``t_end`` [s], or -- ``after_reflection`` [s] -- until that long after the incident
    shock's reflection at the end wall (detected on the fly).  ``history_dt`` sets the record
    spacing (rounded to a whole number of steps), ``chunk_dt`` the spacing of stored States.
    ``progress(t)`` is called after every chunk.  Raises :class:`SimulationError` if the run goes
    bad and :class:`ConfigError` if the scene has no cloud.
    """
    if setup.state.dust is None:
        raise ConfigError(f"scene {cfg['scene']['name']!r} has no particle cloud (cloud.enabled = false)")
    model = dataclasses.replace(setup.model, burn=None)
    dt = float(model.dt)
    n_sub, dt_rec, chunk = _grid(dt, history_dt, chunk_dt)
    adaptive = model.dt_mode == "adaptive"
    hmodel = dataclasses.replace(model, n_sub=n_sub, n_rec=chunk, n_snap=1)
    if t_end is None and after_reflection is None:
        raise ValueError("give t_end or after_reflection")
    limit = float(t_end) if t_end is not None else 4.0 * float(cfg["run"]["t_end"])
    path = cache_path(setup, cfg, t_end=t_end, after_reflection=after_reflection, history_dt=history_dt,
                      chunk_dt=chunk_dt) if use_cache else None
    treedef = jax.tree.structure(setup.state)
    if path is not None:
        if path.is_file():
            try:
                return _load(path, treedef, dt_rec, n_sub, chunk)
            except Exception:  # a corrupt cache entry is recomputed
                pass
    t0 = time.perf_counter()
    state = _start(setup.state, model)
    recs = [jax.tree.map(lambda a: np.asarray(a)[None], _record0(state, model))]
    states = [jax.device_get(state)]
    t_ref = math.nan
    iw = wall_sensor(cfg["sensors"]["names"], cfg["sensors"]["positions"], model.x_max)
    if t_end is None and iw is None:
        raise ConfigError(f"scene {cfg['scene']['name']}: no end-wall sensor to time the reflection; "
                          "use time_reference = \"rupture\"")
    p_rise = 1.2 * cfg["right"]["p"]
    t_rise = math.nan
    logs, log_len = [], 512
    while True:
        if adaptive:
            while True:  # a step log too short for the chunk: run it again with a longer one
                new, r, lg = _adaptive_chunk(state, hmodel, float(len(states) - 1), log_len)
                if not bool(lg.full):
                    break
                log_len *= 2
            g0 = int(state.step)
            logs.append((g0, np.asarray(lg.dt)[: int(lg.n)]))
            state = new
        else:
            state, r = _history_chunk(state, model, n_sub, chunk)
        r = jax.device_get(r)
        recs.append(r)
        code = int(state.err.code)
        if code != 0:
            raise SimulationError(f"inert run of {cfg['scene']['name']}: " + error_text(state.err, cfg, state))
        states.append(jax.device_get(state))
        t_now = float(state.t)
        if progress is not None:
            progress(t_now)
        if t_end is not None:
            if t_now >= t_end - 0.5 * dt_rec:
                break
            continue
        if math.isnan(t_rise):
            up = np.nonzero(np.asarray(r["p_sensors"])[:, iw] > p_rise)[0]
            if up.size:
                t_rise = float(np.asarray(r["t"])[up[0]])
        # the half-rise crossing needs the plateau after the arrival: measure 0.2 ms past the rise
        if math.isnan(t_ref) and not math.isnan(t_rise) and t_now > t_rise + 2e-4:
            tt = np.concatenate([np.asarray(x["t"]) for x in recs])
            ps = np.concatenate([np.asarray(x["p_sensors"]) for x in recs])
            t_ref = reflection_time(tt, ps, model, cfg)
        if not math.isnan(t_ref) and t_now >= t_ref + after_reflection:
            break
        if t_now > limit:
            raise ConfigError(f"scene {cfg['scene']['name']}: the incident shock did not reach the end wall "
                              f"by t = {t_now:.4g} s")
    rec = {k: np.concatenate([np.asarray(x[k]) for x in recs]) for k in recs[0]}
    if math.isnan(t_ref):
        t_ref = reflection_time(rec["t"], rec["p_sensors"], model, cfg)
    stacked = jax.tree.map(lambda *a: np.stack(a), *states)
    steps = None
    if adaptive:
        # the chunks overlap by the crossing step each takes past its end (the next one takes it again)
        n_all = max(g + len(d) for g, d in logs)
        steps = np.zeros(n_all, np.asarray(logs[0][1]).dtype)
        for g, d in logs:
            steps[g:g + len(d)] = d
    hist = InertHistory(
        t=np.asarray(rec["t"], float), Td=rec["Td"], Tg=rec["Tg"], Re=rec["Re"], theta_d=rec["theta_d"],
        m0=np.zeros(0) if setup.state.dust is None else np.asarray(
            jnp.zeros_like(setup.state.dust.m0).at[setup.state.dust.pid].set(setup.state.dust.m0)),
        max_Td=rec["max_Td"], p_sensors=rec["p_sensors"], T_sensors=rec["T_sensors"], dt_rec=dt_rec,
        n_sub=n_sub, chunk=chunk, states=stacked, t_reflection=float(t_ref),
        wall_s=time.perf_counter() - t0, cached=False, steps=steps)
    if path is not None:
        try:
            _save(path, hist)
        except OSError:
            pass  # an unwritable cache only costs time
    return hist


def _save(path: Path, h: InertHistory) -> None:
    leaves = jax.tree.leaves(h.states)
    arrays = {f: np.asarray(getattr(h, f)) for f in ("t", "Td", "Tg", "Re", "theta_d", "m0", "max_Td",
                                                     "p_sensors", "T_sensors")}
    arrays.update({f"state_{i}": np.asarray(a) for i, a in enumerate(leaves)})
    arrays["meta"] = np.asarray([h.dt_rec, h.n_sub, h.chunk, h.t_reflection, len(leaves)], float)
    if h.steps is not None:
        arrays["steps"] = np.asarray(h.steps)
    _save_npz(path, arrays)


def _load(path: Path, treedef, dt_rec, n_sub, chunk) -> InertHistory:
    with np.load(path, allow_pickle=False) as d:
        meta = d["meta"]
        n_leaves = int(meta[4])
        if n_leaves != treedef.num_leaves or int(meta[1]) != n_sub or int(meta[2]) != chunk:
            raise ValueError("cache entry does not match")
        states = jax.tree.unflatten(treedef, [d[f"state_{i}"] for i in range(n_leaves)])
        f = {k: d[k] for k in ("t", "Td", "Tg", "Re", "theta_d", "m0", "max_Td", "p_sensors", "T_sensors")}
        steps = d["steps"] if "steps" in d else None
    return InertHistory(**f, dt_rec=float(meta[0]), n_sub=int(meta[1]), chunk=int(meta[2]), states=states,
                        t_reflection=float(meta[3]), wall_s=0.0, cached=True, steps=steps)
