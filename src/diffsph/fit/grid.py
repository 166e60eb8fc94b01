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
the burn window (the batch shares the per-step overhead of the stepper).

Results: :class:`GridResult` (``loss`` shaped like the grid, per-experiment model curves
``(n_points, n_frames)``) and :func:`write_grid_file` (HDF5, atomic); the figure is
:func:`diffsph.plots.landscape.plot_landscape`.
"""
from __future__ import annotations

import dataclasses
import json
import math
import re
import time
from typing import Optional, Sequence

import h5py
import jax
import jax.numpy as jnp
import numpy as np

from ..base.atomic import atomic_h5
from ..base.errors import ConfigError, DiffsphError
from ..base.text import jsonable
from .experiment import PARAM_NAMES, canonical_name
from .sharding import map_batches, round_batch

__all__ = ["GridAxis", "parse_axis", "GridResult", "evaluate_grid", "write_grid_file", "read_grid_file"]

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
                    batch_size=self.batch_size, n_devices=self.n_devices, wall_s=self.wall_s,
                    compile_s=self.compile_s, run_s=self._run_s,
                    points_per_s=self.n_points / self._run_s if self._run_s > 0 else None,
                    best=self.best(), finite=int(np.sum(np.isfinite(self.loss))))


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


def evaluate_grid(problem, axes: Sequence[GridAxis], mode: str = "frozen", batch_size: int = 256,
                  keep_curves: bool = True, devices=None, progress=None) -> GridResult:
    """The loss (and fitted curves) at every grid point; ``problem`` must be prepared."""

    axes = list(axes)
    seen = set()
    for a in axes:
        if a.name in seen:
            raise ConfigError(f"--param {a.name} is given twice")
        seen.add(a.name)
    names, V = grid_values(problem, axes)
    f = problem.theta_loss_fn(mode, names)
    data = problem.data(mode)

    def point(v, d):
        L, curves = f(v, d)
        return (L, curves) if keep_curves else (L, ())

    nd = len(devices) if devices is not None else jax.device_count()
    B = round_batch(min(batch_size, V.shape[0]), nd)
    t0 = time.perf_counter()
    # the batch function is compiled ahead of time and timed apart from the evaluations, so the rate
    # (points / run_s) is the evaluation's even when the whole grid is one batch
    tm = {}
    out = map_batches(point, V, data, batch_size=B, devices=devices, timings=tm,
                      progress=None if progress is None else (lambda i, n: progress(i, n)))
    wall = time.perf_counter() - t0
    compile_s = float(tm.get("compile_s", 0.0))
    run_s = float(tm.get("run_s", wall - compile_s))
    L = np.asarray(out[0]).reshape([a.n for a in axes] or [1])
    curves = [np.asarray(c) for c in out[1]] if keep_curves else None
    return GridResult(axes, L, curves, names, V, mode, B, nd, wall, compile_s, [e.name for e in problem.experiments],
                      run_s)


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
