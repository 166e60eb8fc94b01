"""Profile-likelihood intervals (diffsph.fit.profile): exact for linear models, honest for curved ones."""
from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest

from diffsph.fit.optimize import minimize
from diffsph.fit.profile import profile_intervals, profile_issues
from diffsph.fit.transforms import ParamSpace, ParamSpec
from diffsph.fit.uncertainty import fit_uncertainty

pytestmark = pytest.mark.usefixtures("x64")

X = np.linspace(0.0, 1.0, 40)


def _fit(space, residual, data):
    res = minimize("lm", residual, _z0(space), max_iter=100,
                   tol=1e-12, gtol=1e-14, has_aux=True, args=data, space=space)
    unc = fit_uncertainty(res, residual, sigma_known=True, space=space, n_linear=0, has_aux=True, args=data)
    return res, unc


def _z0(space):
    from diffsph.fit.transforms import to_unconstrained

    return to_unconstrained(space, np.asarray(space.theta0, float))


def _one_parameter(model, t0, sigma):
    """(space, residual) of the one-parameter model y = model(t) with noise sigma."""
    space = ParamSpace([ParamSpec("t", t0, -1e3, 1e3)])

    def residual(z, data):
        from diffsph.fit.transforms import from_unconstrained

        return (model(from_unconstrained(space, z)[0]) - data) / sigma, {}

    return space, residual


def test_profile_interval_of_a_linear_model_equals_the_gauss_newton_error():
    """r = (a + b x - y)/sigma: the profile of each parameter is exactly quadratic, so the
    Delta chi^2 = 1 interval is theta +- stderr (to the refinement tolerance)."""
    rng = np.random.default_rng(3)
    sigma = 0.05
    y = 0.3 + 1.7 * X + sigma * rng.standard_normal(X.size)
    # wide bounds: the transform is nearly linear near the optimum, so L is quadratic in z too
    space = ParamSpace([ParamSpec("a", 0.0, -1e3, 1e3), ParamSpec("b", 1.0, -1e3, 1e3)])

    def residual(z, data):
        from diffsph.fit.transforms import from_unconstrained

        th = from_unconstrained(space, z)
        return (th[0] + th[1] * X - data) / sigma, {}

    res, unc = _fit(space, residual, jnp.asarray(y))
    prof = profile_intervals(residual, res.z, float(res.loss), unc.cov_z, space=space, args=jnp.asarray(y),
                             delta=0.5, jac="fwd")
    for k, n in enumerate(space.names):
        pr = prof[n]
        assert pr["half_width"] == pytest.approx(unc.stderr[k], rel=2e-3)
        assert 0.5 * (pr["lower"] + pr["upper"]) == pytest.approx(float(res.theta[k]), abs=2e-3 * unc.stderr[k])
    assert profile_issues(prof, dict(zip(space.names, unc.stderr))) == []


def test_profile_interval_of_a_curved_model_matches_the_analytic_likelihood_ratio():
    """Data y_i = c + noise with the model c = exp(t) (t free, one parameter): L(t) = (exp(t) - ybar)^2 m / 2 sigma^2,
    so the interval in t is log(ybar -+ sigma/sqrt(m)) -- asymmetric; the profile finds both ends."""
    rng = np.random.default_rng(5)
    sigma, c = 0.5, 1.0
    y = c + sigma * rng.standard_normal(X.size)
    ybar, m = float(np.mean(y)), X.size
    space, residual = _one_parameter(jnp.exp, 0.5, sigma)

    res, unc = _fit(space, residual, jnp.asarray(y))
    prof = profile_intervals(residual, res.z, float(res.loss), unc.cov_z, space=space, args=jnp.asarray(y),
                             delta=0.5, refine=6)
    pr = prof["t"]
    se = sigma / math.sqrt(m)
    assert pr["lower"] == pytest.approx(math.log(ybar - se), abs=1e-4)
    assert pr["upper"] == pytest.approx(math.log(ybar + se), abs=1e-4)
    # the asymmetry is real: the lower side is longer than the upper one
    assert (float(res.theta[0]) - pr["lower"]) > (pr["upper"] - float(res.theta[0]))


def test_profile_flags_a_parameter_the_data_do_not_bound():
    """A parameter that only enters through a saturating function (tanh(t) with t >> 1) is unbounded above."""
    sigma = 0.1
    y = np.ones_like(X) * 0.99995
    space, residual = _one_parameter(jnp.tanh, 2.0, sigma)

    res, unc = _fit(space, residual, jnp.asarray(y))
    prof = profile_intervals(residual, res.z, float(res.loss), unc.cov_z, space=space, args=jnp.asarray(y),
                             delta=0.5, max_expand=4)
    assert prof["t"]["upper"] is None
    kinds = {i["kind"] for i in profile_issues(prof, {"t": float(unc.stderr[0])})}
    assert "profile_open" in kinds


def test_profile_reports_a_better_point_than_an_unconverged_optimum():
    """Started from a point that is not the minimum, the profile finds lower losses and says so."""
    sigma = 0.05
    y = 0.3 + 1.7 * X
    space = ParamSpace([ParamSpec("a", 0.0, -1e3, 1e3), ParamSpec("b", 1.0, -1e3, 1e3)])

    def residual(z, data):
        from diffsph.fit.transforms import from_unconstrained

        th = from_unconstrained(space, z)
        return (th[0] + th[1] * X - data) / sigma, {}

    res, unc = _fit(space, residual, jnp.asarray(y))
    from diffsph.fit.transforms import to_unconstrained

    z_off = to_unconstrained(space, np.asarray(res.theta) + np.array([0.0, 3 * unc.stderr[1]]))
    L_off = 0.5 * float(jnp.sum(residual(z_off, jnp.asarray(y))[0] ** 2))
    prof = profile_intervals(residual, z_off, L_off, unc.cov_z, space=space, args=jnp.asarray(y), delta=0.5, jac="fwd")
    assert prof["a"]["min_dL"] < -1.0  # re-optimising b at fixed a undoes the offset
    zb = to_unconstrained(space, np.asarray(prof["a"]["best_theta"]))
    L_best = 0.5 * float(jnp.sum(residual(zb, jnp.asarray(y))[0] ** 2))
    assert L_best - L_off == pytest.approx(prof["a"]["min_dL"], rel=1e-6)  # best_theta is where it was seen
    kinds = [i["kind"] for i in profile_issues(prof, dict(zip(space.names, unc.stderr)))]
    assert "better_point" in kinds


def _loss_batch(residual):
    import jax

    return jax.jit(jax.vmap(lambda z, d: 0.5 * jnp.sum(residual(z, d)[0] ** 2), in_axes=(0, None)))


def test_gn_screen_passes_a_linear_model_and_flags_a_curved_one():
    """The screen's ratio is exactly 1 at both ends of every Gauss-Newton interval of a linear model
    (correlated parameters included: the ends lie along the conditional optimum); for the exp(t) model
    with a large relative error the rise at the ends is asymmetric and the parameter is flagged."""
    from diffsph.fit.profile import gn_screen

    rng = np.random.default_rng(3)
    sigma = 0.05
    y = 0.3 + 1.7 * X + sigma * rng.standard_normal(X.size)
    space = ParamSpace([ParamSpec("a", 0.0, -1e3, 1e3), ParamSpec("b", 1.0, -1e3, 1e3)])

    def residual(z, data):
        from diffsph.fit.transforms import from_unconstrained

        th = from_unconstrained(space, z)
        return (th[0] + th[1] * X - data) / sigma, {}

    res, unc = _fit(space, residual, jnp.asarray(y))
    assert abs(unc.corr[0, 1]) > 0.8
    sc = gn_screen(_loss_batch(residual), res.z, float(res.loss), unc.cov_z, 1.0, jnp.asarray(y), names=space.names)
    for n in space.names:
        assert sc[n]["rho_lower"] == pytest.approx(1.0, rel=1e-3) and sc[n]["rho_upper"] == pytest.approx(1.0, rel=1e-3)
        assert not sc[n]["flagged"]
    # curved: y = exp(t) + noise with sigma 0.5 on 40 points at exp(t) = 0.25: a 40 % relative error in exp(t)
    y2 = 0.25 + 0.5 * np.random.default_rng(5).standard_normal(X.size)
    space1, residual1 = _one_parameter(jnp.exp, -1.0, 0.5)
    res1, unc1 = _fit(space1, residual1, jnp.asarray(y2))
    sc1 = gn_screen(_loss_batch(residual1), res1.z, float(res1.loss), unc1.cov_z, 1.0, jnp.asarray(y2))
    d = sc1["theta[0]"]
    assert d["flagged"] and (d["rho_lower"] < 1 / 1.5 ** 2 or d["rho_upper"] > 1.5 ** 2)
