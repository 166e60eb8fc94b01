"""The global start (diffsph.fit.start): a coarse vmapped grid before LM finds the deeper of two basins.

The toy (tests/fit_toy.py's burn pulse) is fitted to data that hold two pulses: the model's one pulse
matches either, so the loss has two basins; LM from the config's start near the shallow one stays there,
the grid start finds the deep one. The problem object is duck-typed: what :func:`grid_start` asks of a
:class:`diffsph.fit.problem.Problem` (space, names, experiments, data, theta_loss_fn, sigma_known).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffsph.base.errors import ConfigError
from diffsph.fit.loss import scaled_fit
from diffsph.fit.optimize import minimize
from diffsph.fit.start import basins, default_axes, grid_start, start_axes
from diffsph.fit.transforms import ParamSpace, ParamSpec, from_unconstrained

from fit_toy import pulse

jax.config.update("jax_enable_x64", True)

DEEP = np.array([600.0, 0.2e-3])
SHALLOW = np.array([1250.0, 0.2e-3])
SIGMA = 0.05
_rng = np.random.default_rng(3)
Y = 3.7 * np.asarray(pulse(DEEP) + 0.6 * pulse(SHALLOW)) + SIGMA * _rng.standard_normal(200)
W = np.full(200, SIGMA ** -2)
#: the config's start lies in the shallow basin
SPACE = ParamSpace([ParamSpec("T_ign", 1200.0, 400.0, 1400.0), ParamSpec("tau", 0.25e-3, 1e-5, 1e-1, "log")])
ST = dict(method="grid", mode="", points=7, axes=[], batch_size=0, starts=1, basin_dchi2=10.0)


class _Exp:
    base_params = None


class ToyProblem:
    space, names, experiments, sigma_known = SPACE, ("T_ign", "tau"), [_Exp()], True

    def data(self, mode):
        return (jnp.asarray(Y),)

    def theta_loss_fn(self, mode, names):
        def f(values, data):
            ft = scaled_fit(pulse(values[0]), data[0], jnp.asarray(W), True)
            return ft.loss, ()
        return f


def residual(z, data):
    th = from_unconstrained(SPACE, z)
    return scaled_fit(pulse(th), data[0], jnp.asarray(W), True).residuals


def _fit(z0):
    return minimize("lm", residual, z0, max_iter=60, args=ToyProblem().data("frozen"), space=SPACE)


def test_global_start_finds_the_deeper_basin_of_a_two_basin_toy():
    """The one-pulse model fits either pulse of the data: LM from the config's start (in the shallow
    basin) ends there; from the grid's best basin it ends in the deep one, ~490 lower."""
    plain = _fit(SPACE.z0())
    assert plain.converged and plain.theta[0] > 1200.0  # the shallow basin
    g = grid_start(ToyProblem(), ST, "frozen")
    rep = g["report"]
    assert rep["n_points"] == 49 and len(rep["basins"]) >= 2
    # the grid's best basin is the deep one; the shallow one is reported as a basin too
    assert rep["basins"][0]["params"]["T_ign"] < 700.0
    assert any(b["params"]["T_ign"] > 1200.0 for b in rep["basins"][1:])
    res = _fit(g["starts"][0])
    assert res.converged and res.theta[0] < 700.0
    assert res.loss < plain.loss - 100.0


def test_basins_are_the_points_below_all_their_neighbours():
    x, y = np.meshgrid(np.linspace(-2, 2, 21), np.linspace(-1, 1, 11), indexing="ij")
    L = (x * x - 1.0) ** 2 + y * y + 0.3 * x  # minima near x = -1 (deeper) and x = +1
    b = basins(L)
    assert len(b) == 2 and L[b[0]] < L[b[1]]
    assert b[0][0] < 10 < b[1][0] and b[0][1] == b[1][1] == 5


def test_start_axes_default_to_interior_cells_and_refuse_other_parameters():
    ax = default_axes(SPACE, 5)
    assert [a.n for a in ax] == [5, 5] and ax[1].log and not ax[0].log
    assert SPACE.lo[0] < ax[0].values[0] and ax[0].values[-1] < SPACE.hi[0]
    np.testing.assert_allclose(ax[0].values, 400.0 + 1000.0 * (np.arange(5) + 0.5) / 5)
    with pytest.raises(ConfigError, match="not a free parameter"):
        start_axes(SPACE, dict(ST, axes=["K=1e5:1e6:3:log"]))
    with pytest.raises(ConfigError, match="outside the bounds"):
        start_axes(SPACE, dict(ST, axes=["T_ign=300:900:3"]))
