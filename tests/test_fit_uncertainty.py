"""Gauss-Newton uncertainties and identifiability flags (diffsph.fit.uncertainty)."""

import sys
from pathlib import Path

import numpy as np
import pytest

try:
    import diffsph.fit.uncertainty  # noqa: F401
except ImportError:  # running from a checkout without installing
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import jax
import jax.numpy as jnp

from diffsph.fit.loss import residuals
from diffsph.fit.optimize import minimize
from diffsph.fit.transforms import ParamSpace, ParamSpec, from_unconstrained
from diffsph.fit.uncertainty import fit_uncertainty, gauss_newton_uncertainty


pytestmark = pytest.mark.usefixtures("x64")


from fit_toy import SCALE, SPACE, T, T_0, T_GAS, TAU_H, TRUTH, W, pulse  # noqa: E402,F401


def toy_residual(z, args):
    y, w = args
    return residuals(pulse(from_unconstrained(SPACE, z)), y, w)


def test_monte_carlo_fisher_errors_match_the_spread():
    """30 noise realisations: the spread of the estimates matches the reported
    stderr (factor 1.5) and most estimates lie within 2 stderr of the truth.
    (L-BFGS reaches the same optima to 1e-6: tests/test_fit_optimize.py.)  Without sigma the Fisher form mis-states the errors
    of multiplicative noise, the sandwich form does not."""
    s = np.asarray(jax.jit(pulse)(jnp.asarray(TRUTH)))
    sigma = np.sqrt((0.05 * SCALE * s) ** 2 + (1e-3 * SCALE) ** 2)
    w = jnp.asarray(1 / sigma ** 2)
    ones = jnp.ones_like(w)
    rng = np.random.default_rng(2024)
    est, err, est_nw, err_nw, err_sw = [], [], [], [], []
    for k in range(30):
        y = SCALE * s * (1 + 0.05 * rng.standard_normal(s.size)) \
            + 1e-3 * SCALE * rng.standard_normal(s.size)
        args = (jnp.asarray(y), w)
        r = minimize("lm", toy_residual, SPACE.z0(), args=args, space=SPACE)
        assert r.converged, r.reason
        u = fit_uncertainty(r, toy_residual, args=args, space=SPACE, sigma_known=True)
        assert u.s2 == 1.0 and u.separable
        est.append(r.theta)
        err.append(u.stderr)
        # the same data fitted without sigma
        args_nw = (jnp.asarray(y), ones)
        r2 = minimize("lm", toy_residual, SPACE.z0(), args=args_nw, space=SPACE)
        u2 = fit_uncertainty(r2, toy_residual, args=args_nw, space=SPACE, sigma_known=False)
        u3 = fit_uncertainty(r2, toy_residual, args=args_nw, space=SPACE, sigma_known=False,
                             kind="sandwich")
        np.testing.assert_allclose(u2.s2, 2 * r2.loss / (200 - 2 - 1))
        est_nw.append(r2.theta)
        err_nw.append(u2.stderr)
        err_sw.append(u3.stderr)
    est, err = np.array(est), np.array(err)
    ratio = err.mean(0) / est.std(0, ddof=1)
    assert np.all((ratio > 1 / 1.5) & (ratio < 1.5)), ratio
    pulls = np.abs(est - TRUTH) / err
    assert np.mean(pulls < 2.0) >= 0.85, pulls
    assert np.all(np.abs(est.mean(0) - TRUTH) < 3 * err.mean(0) / np.sqrt(30))
    spread_nw = np.array(est_nw).std(0, ddof=1)
    ratio_sw = np.array(err_sw).mean(0) / spread_nw
    assert np.all((ratio_sw > 1 / 1.5) & (ratio_sw < 1.5)), ratio_sw
    ratio_fisher_nw = np.array(err_nw).mean(0) / spread_nw
    assert np.any(ratio_fisher_nw < 0.75), ratio_fisher_nw  # documented pitfall


def test_linear_model_matches_textbook_covariance():
    rng = np.random.default_rng(0)
    X = np.column_stack([np.ones(40), np.linspace(0, 1, 40), np.linspace(0, 1, 40) ** 2])
    sig = rng.uniform(0.5, 2.0, 40)
    y = X @ [1.0, -2.0, 0.5] + sig * rng.standard_normal(40)
    beta = np.linalg.lstsq(X / sig[:, None], y / sig, rcond=None)[0]
    J = X / sig[:, None]
    r = J @ beta - y / sig
    L = 0.5 * r @ r
    u = gauss_newton_uncertainty(J, L, sigma_known=True, n_linear=0, theta=beta)
    cov = np.linalg.inv(J.T @ J)
    np.testing.assert_allclose(u.cov, cov, rtol=1e-10)
    np.testing.assert_allclose(u.stderr, np.sqrt(np.diag(cov)), rtol=1e-10)
    np.testing.assert_allclose(u.reduced_chi2, 2 * L / 37)
    u2 = gauss_newton_uncertainty(J, L, sigma_known=False, n_linear=0)
    np.testing.assert_allclose(u2.cov, cov * 2 * L / 37, rtol=1e-10)
    d = np.diag(np.linalg.inv(np.sqrt(np.diag(cov))[:, None] * np.eye(3)))
    np.testing.assert_allclose(u.corr, cov * np.outer(d, d), rtol=1e-10, atol=1e-14)
    # theta = theta(z): cov_theta = D cov_z D
    D = np.array([2.0, 0.5, 3.0])
    u3 = gauss_newton_uncertainty(J, L, sigma_known=True, n_linear=0, dtheta_dz_diag=D)
    np.testing.assert_allclose(u3.cov, cov * np.outer(D, D), rtol=1e-10)
    np.testing.assert_allclose(u3.corr, u.corr, rtol=1e-10, atol=1e-14)


TT = np.linspace(0.0, 1.0, 60)


def _product_fit(scale):
    """Decay rate a*b: only the product is determined by the data."""
    space = ParamSpace([ParamSpec("a", 1.0, 0.01, 100.0, scale),
                        ParamSpec("b", 1.5, 0.01, 100.0, scale)])
    y = jnp.asarray(np.exp(-2.0 * TT) * (1 + 0.01 * np.sin(40 * TT)))

    def fn(z):
        th = from_unconstrained(space, z)
        return residuals(jnp.exp(-th[0] * th[1] * TT), y)

    if scale == "log":  # full path: fit, then uncertainty from the fit's J
        r = minimize("lm", fn, space.z0(), space=space)
        np.testing.assert_allclose(np.prod(r.theta), 2.0, rtol=1e-2)  # the product is found
        return fit_uncertainty(r, fn, space=space, sigma_known=False)
    z = jnp.asarray(space.z_of(np.array([1.0, 2.0])))
    J, rr = jax.jit(lambda q: (jax.jacfwd(fn)(q), fn(q)))(z)
    return gauss_newton_uncertainty(J, 0.5 * float(rr @ rr), sigma_known=False,
                                    dtheta_dz_diag=space.jacobian_diag(z),
                                    theta=np.array([1.0, 2.0]), names=space.names)


@pytest.mark.parametrize("scale", ["linear", "log"])
def test_product_of_parameters_is_flagged_not_separable(scale):
    u = _product_fit(scale)
    assert not u.separable
    kinds = {i.kind for i in u.issues}
    assert "null_direction" in kinds, u.report()
    nd = [i for i in u.issues if i.kind == "null_direction"][0]
    assert set(nd.params) == {"a", "b"}
    assert np.all(np.isinf(u.stderr)) and not np.any(u.identifiable)
    assert u.condition > 1e10
    if scale == "log":  # log-logit with equal bounds: direction (1, -1)/sqrt 2
        np.testing.assert_allclose(np.abs(nd.vector), [2 ** -0.5] * 2, atol=0.05)
        assert nd.vector[0] * nd.vector[1] < 0
    assert "cannot separate" in u.report()


def test_strong_correlation_and_no_effect_flags():
    rng = np.random.default_rng(3)
    f1 = np.exp(-TT / 0.30)
    f2 = np.exp(-TT / 0.31)  # nearly the same shape
    J = np.column_stack([f1, f2, rng.standard_normal(60), np.zeros(60)])
    u = gauss_newton_uncertainty(J, 1.0, sigma_known=True, names=["A", "B", "C", "D"])
    kinds = {i.kind: i for i in u.issues}
    assert "correlation" in kinds and set(kinds["correlation"].params) == {"A", "B"}
    assert abs(kinds["correlation"].value) > 0.99
    assert "no_effect" in kinds and kinds["no_effect"].params == ("D",)
    assert np.all(np.isfinite(u.stderr[:3])) and np.isinf(u.stderr[3])
    assert np.isnan(u.corr[3, 0]) and np.isfinite(u.corr[0, 1])
    # exactly singular: pseudo-inverse, inf for the null combination, no crash
    Js = np.column_stack([f1, 2 * f1, rng.standard_normal(60)])
    us = gauss_newton_uncertainty(Js, 1.0, sigma_known=True, names=["A", "B", "C"])
    assert np.isinf(us.stderr[0]) and np.isinf(us.stderr[1]) and np.isfinite(us.stderr[2])
    assert {i.kind for i in us.issues} >= {"null_direction", "ill_conditioned"}


def test_no_degrees_of_freedom_is_reported():
    J = np.eye(3)[:, :2]
    u = gauss_newton_uncertainty(J, 0.1, sigma_known=False, n_linear=1)
    assert u.dof == 0 and np.all(np.isnan(u.stderr))
    assert "no_dof" in {i.kind for i in u.issues}
