r"""A global start: a coarse grid over the free parameters before the first LM stage.

The coupled loss can have more than one basin (on exp6 with O&H: the valley of the true ignition and
a second one of late ignition with a very short burn; on K&V records LM from Table 3 stalls in a
shallow side valley of the rough coupled loss). LM finds the bottom of the basin it starts in, so a
fit config can ask for a global look first (``[start]``, :data:`diffsph.fit.config.FIT_SCHEMA`):

1. the fit's loss (the same closed-form scale and baseline per experiment, :meth:`Problem.theta_loss_fn`)
   on a tensor grid -- by default ``points`` values per free parameter at the centres of ``points``
   equal cells of its bounds (in log for log-scale parameters: the bounds themselves are never
   evaluated), or the axes given as ``NAME=LO:HI:N[:log]`` (:func:`diffsph.fit.grid.parse_axis`) --
   in ``frozen`` or ``coupled`` mode as the config says (default: the first stage's mode), in vmapped
   batches spread over every device (:func:`diffsph.fit.sharding.map_batches`, as ``diffsph grid``);
   the config's start point is evaluated with it;
2. the grid's *basins*: points lower than every neighbour (the 3^d - 1 surrounding grid points),
   sorted by loss;
3. the first stage runs from the ``starts`` lowest basins (and the config's start, if it is lower than
   all of them), and the fit goes on from the one that ends lowest.

Everything is reported (``report["start"]``: the grid's size, mode, cost, every basin with its loss,
the start chosen); a basin other than the one the fit ends in whose grid loss lies within
``basin_dchi2`` of chi^2 (units of s^2) of the best grid point is flagged as the issue ``other_basin``.
"""
from __future__ import annotations

import itertools
import math
import time

import numpy as np

from ..base.errors import ConfigError
from .grid import GridAxis, grid_values, parse_axis
from .sharding import map_batches

__all__ = ["default_axes", "start_axes", "basins", "theta_at", "grid_start"]


def default_axes(space, points: int) -> list:
    """One axis per free parameter (spec): ``points`` cell centres of its bounds (log cells for log scale)."""
    axes = []
    for sp in space.specs:
        lo, hi, n = float(sp.lo), float(sp.hi), int(points)
        k = (np.arange(n) + 0.5) / n
        if sp.scale == "log":
            v = lo * (hi / lo) ** k
            axes.append(GridAxis(sp.name, float(v[0]), float(v[-1]), n, True))
        else:
            v = lo + (hi - lo) * k
            axes.append(GridAxis(sp.name, float(v[0]), float(v[-1]), n, False))
    return axes


def start_axes(space, st: dict) -> list:
    """The grid of a ``[start]`` table: its ``axes`` (NAME=LO:HI:N[:log]; every one a free parameter) or
    the default ones (:func:`default_axes`)."""
    if not st["axes"]:
        return default_axes(space, st["points"])
    axes = [parse_axis(t) for t in st["axes"]]
    names = set(space.spec_names)
    for a in axes:
        if a.field not in names or a.experiment is not None:
            raise ConfigError(f"start.axes: {a.name!r} is not a free parameter of the fit "
                              f"(free: {', '.join(space.spec_names)})")
        for v in a.values:
            sp = space.specs[space.spec_names.index(a.field)]
            if not sp.lo < v < sp.hi:
                raise ConfigError(f"start.axes: {a.name} = {v:g} lies outside the bounds [{sp.lo:g}, {sp.hi:g}]")
    return axes


def basins(loss: np.ndarray) -> list:
    """Grid indices (tuples) of the points lower than every existing neighbour (3^d - 1 of them), by loss."""
    L = np.where(np.isfinite(loss), loss, np.inf)
    out = []
    shape = L.shape
    for idx in itertools.product(*[range(n) for n in shape]):
        v = L[idx]
        if not math.isfinite(v):
            continue
        low = True
        for off in itertools.product(*[(-1, 0, 1)] * len(shape)):
            if not any(off):
                continue
            j = tuple(i + o for i, o in zip(idx, off))
            if all(0 <= a < n for a, n in zip(j, shape)) and L[j] < v:
                low = False
                break
        if low:
            out.append(idx)
    return sorted(out, key=lambda i: L[i])


def theta_at(space, names, values) -> np.ndarray:
    """The flat theta of :class:`~diffsph.fit.transforms.ParamSpace` from one grid point's values
    ``(n_exp, len(names))`` (the grid evaluator's layout)."""
    theta = np.asarray(space.theta0, float).copy()
    for k in range(space.size):
        j = names.index(space.specs[space.spec_index[k]].name)
        e = max(int(space.experiment[k]), 0)
        theta[k] = values[e, j]
    return theta


def grid_start(prob, st: dict, mode: str, log=None) -> dict:
    """Evaluate the start grid of ``[start]`` table ``st`` in ``mode`` and return ``dict(starts=[z ...],
    report=...)``: the z of the lowest basins (at most ``st["starts"]``, plus the config's start when it
    is lower than all), lowest first."""
    log = log or (lambda s: None)
    space = prob.space
    axes = start_axes(space, st)
    names, V = grid_values(prob, axes)
    init = V[:1].copy()
    th0 = np.asarray(space.theta0)
    for k in range(len(prob.experiments)):
        init[0, k, :len(prob.names)] = np.asarray(space.select(th0, k))
    f = prob.theta_loss_fn(mode, names)
    data = prob.data(mode)
    t0 = time.perf_counter()
    batch = st["batch_size"] or (1024 if mode == "frozen" else 64)
    L = map_batches(lambda v, d: f(v, d)[0], np.concatenate([V, init]), data, batch_size=batch)
    wall = time.perf_counter() - t0
    L = np.asarray(L, float)
    L_grid, L_init = L[:-1].reshape([a.n for a in axes]), float(L[-1])
    found = basins(L_grid)
    s2 = 1.0 if prob.sigma_known else math.nan
    flat = [int(np.ravel_multi_index(i, L_grid.shape)) for i in found]
    rows = [dict(loss=float(L_grid[i]), params={a.name: float(a.values[j]) for a, j in zip(axes, i)})
            for i in found]
    cand = [(float(L_grid[i]), theta_at(space, names, V[fi])) for i, fi in zip(found, flat)][: int(st["starts"])]
    if not cand or L_init < cand[0][0]:
        cand.insert(0, (L_init, th0.copy()))
    starts = [np.asarray(space.z_of(np.clip(th, np.nextafter(space.lo, space.hi), np.nextafter(space.hi, space.lo))))
              for _, th in cand]
    rep = dict(method="grid", mode=mode, n_points=int(L_grid.size), shape=list(L_grid.shape),
               axes={a.name: dict(lo=a.lo, hi=a.hi, n=a.n, log=a.log) for a in axes}, wall_s=wall,
               batch_size=int(batch), loss_init=L_init, basins=rows, n_starts=len(starts),
               start_losses=[c[0] for c in cand], finite=int(np.sum(np.isfinite(L_grid))), s2=s2)
    log(f"start: {L_grid.size} {mode} grid points in {wall:.1f} s, {len(rows)} basin(s), best loss "
        f"{rows[0]['loss'] if rows else math.nan:.6g} (config start {L_init:.6g})")
    return dict(starts=starts, report=rep)
