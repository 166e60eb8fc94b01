"""The statistical stopping tests of LM (diffsph.fit.optimize.stopping): converged when a further step
could not matter to the data, measured at the resolution the loss has.

Toys with a known answer: a linear model (the Gauss--Newton step is exact), a linear model with a known
small-scale roughness whose local minima stall a fit several standard errors from the optimum, and a
fit cut off by its iteration budget.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffsph.fit.optimize import minimize
from diffsph.fit.optimize.stopping import StatTest

jax.config.update("jax_enable_x64", True)

N = 120
_rng = np.random.default_rng(14)
A = np.stack([np.linspace(0.0, 1.0, N), np.cos(np.linspace(0.0, 3.0, N))], axis=1) * 3.0
THETA_TRUE = np.array([1.0, -0.5])
Y = A @ THETA_TRUE + _rng.standard_normal(N)  # sigma = 1
THETA_LS = np.linalg.lstsq(A, Y, rcond=None)[0]
SE_LS = np.sqrt(np.diag(np.linalg.inv(A.T @ A)))
#: the rough toy: r = A theta - y + KAPPA sin(theta_0 / DELTA + phi_i), a roughness of amplitude KAPPA (in
#: the residuals' units, sigma = 1) on the scale DELTA << stderr, with a random phase per sample so that its
#: derivative turns the local Jacobian's direction
KAPPA, DELTA = 0.01 * SE_LS[0], 1e-4 * SE_LS[0]
PHI = _rng.uniform(0.0, 2 * np.pi, N)


def linear(z):
    return (jnp.asarray(A) @ z - jnp.asarray(Y))


def rough(z):
    return jnp.asarray(A) @ z - jnp.asarray(Y) + KAPPA * jnp.sin(z[0] / DELTA + jnp.asarray(PHI))


def fd_confirm(fun):
    """Central differences with steps h_z in z (the resolution Jacobian's contract)."""
    def J(z, args, h):
        E = jnp.diag(h)
        R = jax.vmap(fun)(jnp.concatenate([z[None] + E, z[None] - E]))
        return ((R[:2] - R[2:]) / (2.0 * h[:, None])).T
    return jax.jit(J)


def test_statistical_stop_on_a_linear_model_lands_within_a_tenth_of_a_stderr():
    res = minimize("lm", linear, np.zeros(2), max_iter=20, tol=1e-300, gtol=1e-300,
                   options={"stat": StatTest(sigma_known=True)})
    assert res.converged and res.reason in ("gn_step", "chi2_decrease")
    assert np.all(np.abs(res.z - THETA_LS) / SE_LS < 0.1)
    c = res.convergence
    assert c["converged"] and c["reason"] == res.reason and c["value"] <= c["threshold"]
    # the numbers are in the data's units: the GN step in standard errors bounds the chi^2 decrease
    assert c["gn_step_stderr"] ** 2 <= c["dchi2_pred"] + 1e-12


def test_stalled_fit_on_a_rough_loss_passes_a_local_test_but_not_the_one_at_the_loss_resolution():
    """From 5 standard errors out, LM on the local (AD) Jacobian of the rough toy settles in a dip of the
    roughness: there the local Jacobian sees a stationary point and the statistical test on it passes
    (the trap is real). Confirmed with central differences at 0.3 stderr, the fit is not converged there;
    it goes on with resolution Jacobians and stops within 0.1 stderr of the least-squares optimum."""
    z0 = THETA_LS + np.array([5.0 * SE_LS[0], 0.0])
    trapped = minimize("lm", rough, z0, max_iter=50, tol=1e-8, gtol=1e-10, options={"stat": StatTest()})
    assert trapped.converged and abs(trapped.z[0] - THETA_LS[0]) / SE_LS[0] > 4.0  # the trap is real
    res = minimize("lm", rough, z0, max_iter=50, tol=1e-8, gtol=1e-10,
                   options={"stat": StatTest(confirm=fd_confirm(rough))})
    assert res.converged and res.reason in ("gn_step", "chi2_decrease"), res.convergence
    assert res.convergence["jacobian"].startswith("central differences")
    assert np.all(np.abs(res.z - THETA_LS) / SE_LS < 0.1), (res.z - THETA_LS) / SE_LS
    # the result carries the resolution Jacobian: its errors are the least-squares ones
    se = np.sqrt(np.diag(np.linalg.inv(res.jac.T @ res.jac)))
    np.testing.assert_allclose(se, SE_LS, rtol=0.05)


def test_a_fit_cut_off_by_max_iter_is_not_converged_and_says_how_far_it_was():
    z0 = np.array([THETA_LS[0] + 30 * SE_LS[0], THETA_LS[1] - 30 * SE_LS[1]])
    res = minimize("lm", linear, z0, max_iter=1, tol=1e-8, gtol=1e-10,
                   options={"stat": StatTest(confirm=fd_confirm(linear)), "lambda0": 1e3})
    assert res.reason == "max_iter" and not res.converged
    c = res.convergence
    assert c["converged"] is False and c["reason"] == "max_iter"
    assert c["gn_step_stderr"] > 0.1 and c["dchi2_pred"] > 0.01


@pytest.mark.parametrize("sigma_known", [True, False])
def test_stderr_of_the_stopping_test_is_the_gauss_newton_error(sigma_known):
    """The test's standard errors are those of diffsph.fit.uncertainty (s^2 = 1, or 2L/dof)."""
    from diffsph.fit.optimize.lm import _LMModel
    from diffsph.fit.optimize.stopping import measure
    from diffsph.fit.uncertainty import gauss_newton_uncertainty

    J = np.asarray(A)
    r = np.asarray(linear(jnp.asarray(THETA_LS + 0.3 * SE_LS)))
    model = _LMModel(J, r, np.sum(J * J, axis=0) * np.array([3.0, 0.2]))
    F = 0.5 * float(r @ r)
    m = measure(model, F, StatTest(sigma_known=sigma_known, n_linear=1))
    u = gauss_newton_uncertainty(J, F, sigma_known=sigma_known, n_linear=1)
    np.testing.assert_allclose(m["se_z"], u.stderr_z, rtol=1e-10)
    h = -np.linalg.lstsq(J, r, rcond=None)[0]
    assert m["step"] == pytest.approx(np.max(np.abs(h) / u.stderr_z), rel=1e-10)
