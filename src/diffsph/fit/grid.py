r"""Loss landscapes: the fit loss and model curves on a full parameter grid, in vmapped batches.

``diffsph grid CONFIG.toml --param NAME=LO:HI:N[:log] ...`` (:mod:`diffsph.cli.fit`) evaluates
the same loss as ``diffsph fit`` (closed-form scale and baseline per experiment, summed over the
experiments) at every point of the outer product of the axes; the other parameters stay at the
config's start values.  ``NAME`` is a free parameter of the config (``c2``; for a per-experiment
parameter ``T_ign`` sets every experiment's copy and ``T_ign[1]`` one of them) or any other burn
parameter (``K``, ``c2``, ``Ea2``/``E_a2``, ``T_ign``, ``Ea1``, ``Z_hyb``), which is then varied
from its fixed value.  Points are evaluated in batches of ``batch_size`` through one
``jax.jit(jax.vmap(...))`` spread over all devices (:mod:`diffsph.fit.sharding`); in ``frozen``
mode a point costs a burn-ODE integration (microseconds), in ``coupled`` mode a reactive run of
the burn window (the batch shares the per-step overhead of the stepper). In a multi-process run
(:mod:`diffsph.fit.processes`) the devices are every process's and each batch is split over all of
them; every process gets every result.

A grid is planned (:func:`plan_grid`: the points, the batch, a key hashing what determines them) and
then evaluated batch by batch (:func:`evaluate_grid`); after each batch the finished ones can be
saved (:class:`GridPartial`, :func:`write_partial`) and a later run of the same plan resumes from them
(:func:`read_partial` refuses a checkpoint of another plan), evaluating only the missing batches:
the rows of a batch come out of the same compiled call either way, so a resumed grid's loss equals
an uninterrupted one's to the bit.

Results: :class:`GridResult` (``loss`` shaped like the grid, per-experiment model curves
``(n_points, n_frames)``) and :func:`write_grid_file` (HDF5, atomic); the figure is
:func:`diffsph.plots.landscape.plot_landscape`.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
import time
from pathlib import Path
from typing import Optional, Sequence

import h5py
import jax
import jax.numpy as jnp
import numpy as np

from .. import __version__
from ..base.atomic import atomic_h5
from ..base.errors import ConfigError, DiffsphError
from ..base.text import jsonable
from .experiment import PARAM_NAMES, canonical_name
from .processes import share
from .sharding import batch_rows, iter_batches

__all__ = ["GridAxis", "parse_axis", "GridResult", "GridPlan", "plan_grid", "GridPartial", "partial_path",
           "write_partial", "read_partial", "saved_batches", "evaluate_grid", "write_grid_file", "read_grid_file"]

_AXIS = re.compile(r"^\s*(?P<name>[A-Za-z_][A-Za-z0-9_]*(?:\[\d+\])?)\s*=\s*(?P<spec>.+)$")


@dataclasses.dataclass(frozen=True)
class GridAxis:
    name: str  # as given (canonical field name, optionally with [k])
    lo: float
    hi: float
    n: int
    log: bool = False

    @property
    def values(self) -> np.ndarray:
        if self.n == 1:
            return np.asarray([self.lo])
        if self.log:
            return np.geomspace(self.lo, self.hi, self.n)
        return np.linspace(self.lo, self.hi, self.n)

    @property
    def field(self) -> str:
        return self.name.split("[")[0]

    @property
    def experiment(self) -> Optional[int]:
        return int(self.name.split("[")[1][:-1]) if "[" in self.name else None


def parse_axis(text: str) -> GridAxis:
    """``NAME=LO:HI:N[:log]`` -> :class:`GridAxis` (ConfigError naming the argument)."""
    m = _AXIS.match(text)
    where = f"--param {text!r}"
    if not m:
        raise ConfigError(f"{where}: expected NAME=LO:HI:N[:log], e.g. T_ign=700:760:31")
    name, spec = m["name"], m["spec"].split(":")
    base = name.split("[")[0]
    canon = canonical_name(base)
    if canon is None:
        raise ConfigError(f"{where}: unknown parameter {base!r} (known: {', '.join(PARAM_NAMES)})")
    name = canon + name[len(base):]
    if len(spec) not in (3, 4) or (len(spec) == 4 and spec[3].strip().lower() not in ("log", "lin", "linear")):
        raise ConfigError(f"{where}: expected NAME=LO:HI:N[:log]")
    try:
        lo, hi = float(spec[0]), float(spec[1])
    except ValueError:
        raise ConfigError(f"{where}: LO and HI must be numbers") from None
    try:
        n = int(spec[2])
    except ValueError:
        raise ConfigError(f"{where}: N must be a positive integer") from None
    log = len(spec) == 4 and spec[3].strip().lower() == "log"
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ConfigError(f"{where}: LO and HI must be finite")
    if n < 1:
        raise ConfigError(f"{where}: N must be a positive integer")
    if n > 1 and not lo < hi:
        raise ConfigError(f"{where}: need LO < HI")
    if log and lo <= 0:
        raise ConfigError(f"{where}: a log axis needs LO > 0")
    if canon in PARAM_NAMES and lo <= 0:
        raise ConfigError(f"{where}: {canon} must be > 0")
    return GridAxis(name, lo, hi, n, log)


@dataclasses.dataclass
class GridResult:
    axes: list
    loss: np.ndarray  # shape (n1, n2, ...)
    curves: Optional[list]  # per experiment (n_points, n_frames) fitted model curves (data units)
    names: tuple  # parameter vector order of ``values``
    values: np.ndarray  # (n_points, n_exp, n_names) evaluated parameter vectors
    mode: str
    batch_size: int
    n_devices: int
    wall_s: float
    compile_s: float  # the ahead-of-time compile of the batch function
    experiments: list  # names
    run_s: Optional[float] = None  # the evaluations alone (wall - compile - host overhead)
    batches: Optional[dict] = None  # total, evaluated (by this call), resumed (from a checkpoint)
    n_processes: int = 1  # the processes whose devices shared the batches (diffsph.fit.processes)

    @property
    def n_points(self) -> int:
        return int(self.loss.size)

    @property
    def _run_s(self) -> float:
        return float(self.run_s) if self.run_s is not None else max(self.wall_s - self.compile_s, 0.0)

    def best(self) -> dict:
        i = int(np.nanargmin(self.loss)) if np.any(np.isfinite(self.loss)) else 0
        idx = np.unravel_index(i, self.loss.shape)
        return dict(index=[int(j) for j in idx], loss=float(self.loss[idx]),
                    params={a.name: float(a.values[j]) for a, j in zip(self.axes, idx)})

    def summary(self) -> dict:
        return dict(mode=self.mode, n_points=self.n_points, shape=list(self.loss.shape),
                    axes={a.name: dict(lo=a.lo, hi=a.hi, n=a.n, log=a.log) for a in self.axes},
                    batch_size=self.batch_size, n_devices=self.n_devices, n_processes=self.n_processes,
                    wall_s=self.wall_s,
                    compile_s=self.compile_s, run_s=self._run_s,
                    points_per_s=self.n_points / self._run_s if self._run_s > 0 else None,
                    best=self.best(), finite=int(np.sum(np.isfinite(self.loss))), batches=self.batches)


def _value_matrix(problem, axes):
    """(names, base values (n_exp, n_names), per-axis setter) for the grid evaluator."""
    space = problem.space
    names = list(problem.names)
    extra = [a.field for a in axes if a.field not in names]
    for f in extra:
        if f not in names:
            names.append(f)
    n_exp = len(problem.experiments)
    base = np.zeros((n_exp, len(names)))
    th0 = jnp.asarray(space.theta0)
    for k, e in enumerate(problem.experiments):
        sel = np.asarray(space.select(th0, k))
        for j, nm in enumerate(names):
            base[k, j] = sel[j] if j < len(problem.names) else float(getattr(e.base_params, nm))
    for a in axes:
        if a.experiment is not None and not 0 <= a.experiment < n_exp:
            raise ConfigError(f"--param {a.name}: experiment index out of range (0..{n_exp - 1})")
    return tuple(names), base


def grid_values(problem, axes):
    names, base = _value_matrix(problem, axes)
    mesh = np.meshgrid(*[a.values for a in axes], indexing="ij")
    pts = np.stack([m.ravel() for m in mesh], axis=1) if axes else np.zeros((1, 0))
    V = np.repeat(base[None], pts.shape[0], axis=0)
    for i, a in enumerate(axes):
        j = names.index(a.field)
        if a.experiment is None:
            V[:, :, j] = pts[:, i:i + 1]
        else:
            V[:, a.experiment, j] = pts[:, i]
    return names, V


@dataclasses.dataclass(frozen=True)
class GridPlan:
    """What a grid evaluates and how it is cut: every point's parameter vector (``values``
    ``(n_points, n_exp, n_names)`` in the order ``names``), the mode, the batch (rows per compiled
    call, a multiple of the device count) and whether curves are kept; ``key`` (hex) hashes all of it
    with the config, the curves and the diffsph version: two plans with the same key give the same
    batches (:func:`plan_grid`). Batch ``k`` is the points ``k * batch_size`` to ``(k + 1) *
    batch_size`` (the last one shorter)."""
    axes: tuple
    names: tuple
    values: np.ndarray
    mode: str
    batch_size: int
    n_devices: int
    keep_curves: bool
    key: str

    @property
    def n_points(self) -> int:
        return int(self.values.shape[0])

    @property
    def n_batches(self) -> int:
        return -(-self.n_points // self.batch_size)


def plan_grid(problem, axes: Sequence[GridAxis], mode: str = "frozen", batch_size: int = 256,
              keep_curves: bool = True, devices=None, identity: str = "") -> GridPlan:
    """The :class:`GridPlan` of a grid (``problem`` need not be prepared): the points, the batch of
    ``batch_size`` rounded by :func:`diffsph.fit.sharding.batch_rows` to the device count (``devices``,
    default all of ``jax.devices()``, every process's in a multi-process run), and the key over
    ``identity`` (the CLI gives the config text and its ``--set`` overrides), the mode, the axes,
    every point's values, the batch, ``keep_curves``, every experiment's curve (time, intensity,
    sigma) and the diffsph version."""
    axes = tuple(axes)
    seen = set()
    for a in axes:
        if a.name in seen:
            raise ConfigError(f"--param {a.name} is given twice")
        seen.add(a.name)
    names, V = grid_values(problem, axes)
    nd = len(devices) if devices is not None else jax.device_count()
    B = batch_rows(V.shape[0], batch_size, nd)
    h = hashlib.sha256()
    head = dict(format="diffsph-grid-plan", version=__version__, identity=identity, mode=mode, batch_size=B,
                keep_curves=bool(keep_curves), names=list(names),
                axes=[[a.name, a.lo, a.hi, a.n, a.log] for a in axes])
    h.update(json.dumps(head, sort_keys=True).encode())
    h.update(np.ascontiguousarray(V, dtype=np.float64).tobytes())
    for e in problem.experiments:
        for arr in (e.curve.t, e.curve.y, e.curve.sigma):
            h.update(b"-" if arr is None else np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    return GridPlan(axes, tuple(names), V, mode, B, nd, bool(keep_curves), h.hexdigest())


@dataclasses.dataclass
class GridPartial:
    """The finished batches of a grid: ``done`` ``(n_batches,)`` bool, ``loss`` ``(n_points,)``,
    ``curves`` per experiment ``(n_points, n_frames)`` (None without curves); rows of batches not done
    hold NaN. The checkpoint of a grid that stopped part way (:func:`write_partial`)."""
    done: np.ndarray
    loss: np.ndarray
    curves: Optional[list]

    @classmethod
    def empty(cls, plan: GridPlan, problem) -> "GridPartial":
        n = plan.n_points
        curves = [np.full((n, e.curve.n), np.nan) for e in problem.experiments] if plan.keep_curves else None
        return cls(np.zeros(plan.n_batches, bool), np.full(n, np.nan), curves)

    @property
    def n_done(self) -> int:
        return int(np.sum(self.done))


def partial_path(dest) -> Path:
    """Where the checkpoint of a grid written to ``dest`` lives: ``dest`` + ``.partial``, beside it."""
    dest = Path(dest)
    return dest.with_name(dest.name + ".partial")


_PARTIAL_FORMAT = "diffsph-grid-partial"


def write_partial(path, plan: GridPlan, part: GridPartial) -> None:
    """The checkpoint (HDF5, atomic: a reader sees the previous one or this one)::

        /   attrs: format="diffsph-grid-partial", key (the plan's), batch_size, n_points, n_batches
        /done (n_batches,) bool;  /loss (n_points,);  /curves/<k> (n_points, n_frames) per experiment
    """
    def fill(f):
        f.attrs.update(dict(format=_PARTIAL_FORMAT, format_version=1, key=plan.key, batch_size=plan.batch_size,
                            n_points=plan.n_points, n_batches=plan.n_batches))
        f["done"] = part.done
        f["loss"] = part.loss
        if part.curves is not None:
            g = f.create_group("curves")
            for k, c in enumerate(part.curves):
                g[str(k)] = c

    try:
        atomic_h5(path, fill)
    except OSError as e:
        raise DiffsphError(f"cannot write the grid checkpoint {path}: {e.strerror or e}") from None


def read_partial(path, plan: GridPlan, problem) -> GridPartial:
    """The checkpoint at ``path`` for ``plan``; a file that is not a grid checkpoint, or one of another
    grid (its key differs from the plan's), is refused with one line (:class:`DiffsphError`)."""
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise DiffsphError(f"{path}: not a grid checkpoint ({e}); remove it, or pass --restart") from None
    with f:
        if f.attrs.get("format") != _PARTIAL_FORMAT:
            raise DiffsphError(f"{path}: not a diffsph grid checkpoint; remove it, or pass --restart")
        if f.attrs.get("key") != plan.key:
            raise DiffsphError(
                f"{path}: the checkpoint of a different grid (config, curves, axes, mode, batch size "
                f"{int(f.attrs.get('batch_size', -1))} or --no-curves differ from this command's, batch size "
                f"{plan.batch_size}); rerun its own command to finish it, or pass --restart to discard it")
        part = GridPartial(np.asarray(f["done"][()], bool), np.asarray(f["loss"][()], float),
                           [np.asarray(f["curves"][str(k)][()]) for k in range(len(problem.experiments))]
                           if plan.keep_curves else None)
    want = GridPartial.empty(plan, problem)
    if part.done.shape != want.done.shape or part.loss.shape != want.loss.shape or (
            part.curves is not None and [c.shape for c in part.curves] != [c.shape for c in want.curves]):
        raise DiffsphError(f"{path}: a damaged grid checkpoint (its arrays do not match the grid); remove it, or "
                           "pass --restart")
    return part


def saved_batches(path, plan: GridPlan) -> int:
    """How many batches of ``plan`` the checkpoint at ``path`` holds (0: none, or no checkpoint of it)."""
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != _PARTIAL_FORMAT or f.attrs.get("key") != plan.key:
                return 0
            return int(np.sum(f["done"][()]))
    except (OSError, KeyError):
        return 0


def evaluate_grid(problem, axes: Sequence[GridAxis] = (), mode: str = "frozen", batch_size: int = 256,
                  keep_curves: bool = True, devices=None, progress=None, plan: Optional[GridPlan] = None,
                  resume: Optional[GridPartial] = None, on_batch=None) -> GridResult:
    """The loss (and fitted curves) at every grid point; ``problem`` must be prepared.

    ``plan`` (:func:`plan_grid`) replaces ``axes``, ``mode``, ``batch_size`` and ``keep_curves``.
    ``resume``: the finished batches of an earlier run of the same plan (:func:`read_partial`), which
    are not evaluated again; in a multi-process run process 0's is used by every process
    (:func:`diffsph.fit.processes.share`). ``on_batch(part)`` is called after every evaluated batch
    with the :class:`GridPartial` so far (the CLI writes it as the checkpoint). ``progress(done,
    total)`` counts points, the resumed ones included."""
    if plan is None:
        plan = plan_grid(problem, axes, mode, batch_size, keep_curves, devices)
    f = problem.theta_loss_fn(plan.mode, plan.names)
    data = problem.data(plan.mode)

    def point(v, d):
        L, curves = f(v, d)
        return (L, curves) if plan.keep_curves else (L, ())

    part = resume if resume is not None else GridPartial.empty(plan, problem)
    done, loss, curves = share((part.done.astype(np.int32), part.loss, tuple(part.curves or ())))
    part = GridPartial(done.astype(bool), loss.copy(), [c.copy() for c in curves] if plan.keep_curves else None)
    resumed = part.n_done
    t0 = time.perf_counter()
    # the batch function is compiled ahead of time and timed apart from the evaluations, so the rate
    # (points / run_s) is the evaluation's even when the whole grid is one batch
    tm = {}
    evaluated = 0
    skip = set(np.flatnonzero(part.done).tolist())
    done_points = int(sum(min(plan.batch_size, plan.n_points - k * plan.batch_size) for k in skip))
    for k, i0, (L, curves) in iter_batches(point, plan.values, data, batch_size=plan.batch_size, devices=devices,
                                          skip=skip, timings=tm):
        m = L.shape[0]
        part.loss[i0:i0 + m] = L
        if plan.keep_curves:
            for c, ck in zip(part.curves, curves):
                c[i0:i0 + m] = ck
        part.done[k] = True
        evaluated += 1
        done_points += m
        if on_batch is not None:
            on_batch(part)
        if progress is not None:
            progress(done_points, plan.n_points)
    wall = time.perf_counter() - t0
    compile_s = float(tm.get("compile_s", 0.0))
    run_s = float(tm.get("run_s", wall - compile_s))
    shape = [a.n for a in plan.axes] or [1]
    return GridResult(list(plan.axes), part.loss.reshape(shape), part.curves, plan.names, plan.values, plan.mode,
                      plan.batch_size, plan.n_devices, wall, compile_s, [e.name for e in problem.experiments], run_s,
                      batches=dict(total=plan.n_batches, evaluated=evaluated, resumed=resumed),
                      n_processes=jax.process_count())


def write_grid_file(path, result: GridResult, problem, config_text: str = "") -> None:
    """HDF5 (atomic)::

        /                attrs: format="diffsph-grid", mode, summary (JSON), config_toml
        /axes/<name>     values; attrs lo, hi, n, log
        /loss            shape (n1, n2, ...)
        /names           parameter order of /values;  /values (n_points, n_exp, n_names)
        /experiments/<e> time_s, intensity, [sigma], curves (n_points, n_frames)
    """
    def fill(f):
        f.attrs["format"] = "diffsph-grid"
        f.attrs["format_version"] = 1
        f.attrs["mode"] = result.mode
        f.attrs["summary"] = json.dumps(jsonable(result.summary()))
        f.attrs["config_toml"] = config_text
        g = f.create_group("axes")
        for a in result.axes:
            d = g.create_dataset(a.name, data=a.values)
            d.attrs.update(dict(lo=a.lo, hi=a.hi, n=a.n, log=a.log))
        f["axis_order"] = np.asarray([a.name for a in result.axes], dtype="S")
        f["loss"] = result.loss
        f["names"] = np.asarray(result.names, dtype="S")
        f["values"] = result.values
        ex = f.create_group("experiments")
        for k, e in enumerate(problem.experiments):
            h = ex.create_group(e.name)
            h["time_s"] = e.curve.t
            h["intensity"] = e.curve.y
            if e.curve.sigma is not None:
                h["sigma"] = e.curve.sigma
            if result.curves is not None:
                h["curves"] = result.curves[k]

    try:
        atomic_h5(path, fill)
    except OSError as e:
        raise DiffsphError(f"cannot write {path}: {e.strerror or e}") from None


def read_grid_file(path) -> dict:
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise DiffsphError(f"{path}: not an HDF5 file ({e})") from None
    with f:
        if f.attrs.get("format") != "diffsph-grid":
            raise DiffsphError(f"{path}: not a diffsph grid file")
        order = [s.decode() for s in f["axis_order"][()]]
        return dict(mode=str(f.attrs["mode"]), summary=json.loads(f.attrs["summary"]), loss=f["loss"][()],
                    axes={n: f["axes"][n][()] for n in order}, axis_order=order,
                    log={n: bool(f["axes"][n].attrs["log"]) for n in order},
                    experiments={n: {k: v[()] for k, v in g.items()} for n, g in f["experiments"].items()})
