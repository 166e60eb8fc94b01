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
    """Central differences with steps h_z in z, (p,) along the axes or (p, p) a step covariance along its
    principal axes (the resolution Jacobian's contract, diffsph.fit.problem._central)."""
    def J(z, args, h):
        if h.ndim == 1:
            E = jnp.diag(h)
        else:
            lam, Q = jnp.linalg.eigh(h)
            E = (Q * jnp.sqrt(lam)[None, :]).T
        R = jax.vmap(fun)(jnp.concatenate([z[None] + E, z[None] - E]))
        return jnp.linalg.solve(E, 0.5 * (R[:2] - R[2:])).T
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


def _valley_toy(beta=0.05):
    """A correlated pair (correlation -0.9994: a long valley) with a cubic term across the valley, zero with
    its derivatives at the least-squares optimum of the linear part (so that point stays the optimum)."""
    rng = np.random.default_rng(3)
    x = np.linspace(0.0, 1.0, 100)
    A2 = np.stack([x, x + 0.03 * np.sin(7.0 * x)], axis=1) * 4.0
    y = A2 @ np.array([1.0, -0.5]) + rng.standard_normal(100)
    t_ls = np.linalg.lstsq(A2, y, rcond=None)[0]
    w, V = np.linalg.eigh(np.linalg.inv(A2.T @ A2))
    u = V[:, 0] / np.sqrt(w[0])  # the across-valley coordinate, in units of its own standard error
    b = rng.standard_normal(100)

    def f(z):
        return jnp.asarray(A2) @ z - jnp.asarray(y) + beta * jnp.asarray(b) * jnp.dot(jnp.asarray(u), z - t_ls) ** 3
    return f, A2, t_ls


def _rough_both(kappa, scale):
    """The linear toy with a roughness of amplitude ``kappa`` (residual units) on ``scale`` standard errors
    in both parameters, with random phases per sample."""
    d = scale * SE_LS

    def f(z):
        return (jnp.asarray(A) @ z - jnp.asarray(Y) + kappa * jnp.sin(z[0] / d[0] + jnp.asarray(PHI))
                + kappa * jnp.sin(z[1] / d[1] + 2.0 * jnp.asarray(PHI)))
    return f


def test_principal_axis_differences_of_a_linear_model_are_its_exact_jacobian():
    """problem._central with a step covariance: differences along its principal axes, mapped back to the
    coordinates (J = (E^{-1} D)^T), give the Jacobian of a linear model to round-off, block by block."""
    from diffsph.fit.problem import _central

    rng = np.random.default_rng(5)
    B = [rng.standard_normal((7, 3)), rng.standard_normal((5, 3))]
    cols = [np.array([0, 1]), np.array([0, 2])]  # a shared coordinate and one of each block's own
    parts = [lambda z, d, B=B[k], c=cols[k]: jnp.asarray(B[:, :2]) @ z[c] + 1.0 for k in range(2)]
    S = np.array([[4.0, -1.9, 0.3], [-1.9, 1.0, 0.0], [0.3, 0.0, 0.5]]) * 1e-2  # correlated steps
    z = jnp.asarray([0.3, -0.2, 1.1])
    J = np.asarray(_central(parts, cols, z, (None, None), jnp.asarray(S), "vmap"))
    exact = np.zeros((12, 3))
    exact[:7, [0, 1]] = B[0][:, :2]
    exact[7:, [0, 2]] = B[1][:, :2]
    np.testing.assert_allclose(J, exact, rtol=0, atol=1e-12)


def test_confirming_differences_along_the_principal_axes_see_a_curved_valley_at_its_optimum():
    """At the optimum of a long valley with a cubic term across it, axis steps of 0.3 marginal standard
    errors cross the narrow direction ~40 of its own standard errors wide: their truncation error turns
    the Jacobian, and the test predicts a chi^2 decrease of ~0.25 where there is none. Steps of 0.3
    standard errors along the covariance's principal axes predict none (< 0.01), and their standard
    errors are the exact Jacobian's."""
    from diffsph.fit.optimize import stopping
    from diffsph.fit.optimize.lm import _LMModel

    f, A2, t_ls = _valley_toy()
    z = jnp.asarray(t_ls)
    r = np.asarray(f(z))
    F = 0.5 * float(r @ r)
    J0 = np.asarray(jax.jacfwd(f)(z))
    m0 = stopping.measure(_LMModel(J0, r, np.sum(J0 * J0, axis=0)), F, StatTest())
    conf = fd_confirm(f)
    out = {}
    for axes, h in (("coordinate", 0.3 * m0["se_z"]), ("principal", 0.09 * m0["cov_z"])):
        J = np.asarray(conf(z, None, jnp.asarray(h)))
        out[axes] = (stopping.measure(_LMModel(J, r, np.sum(J * J, axis=0)), F, StatTest()), J)
    assert out["coordinate"][0]["dchi2_pred"] > 0.1  # the trap of axis steps is real
    assert out["principal"][0]["dchi2_pred"] < 0.01
    np.testing.assert_allclose(out["principal"][0]["se_z"], m0["se_z"], rtol=0.02)


def test_realised_decrease_test_ends_a_fit_the_roughness_stalls_where_no_step_lowers_chi2():
    """A rough toy whose roughness (amplitude 0.005 in the residuals, on 0.1 standard errors) stalls LM
    ~0.25 standard errors from the smooth optimum: with the resolution Jacobian alone it ends
    ``no_progress`` (the predicted decrease, ~0.05, is the roughness). With the realised-decrease test it
    ends ``chi2_realised`` at a point whose loss is within 0.01 of chi^2 of the lowest loss on a fine grid
    over +-1 standard error: no further step could matter."""
    se = SE_LS
    f = _rough_both(0.005, 0.1)
    loss = jax.jit(jax.vmap(lambda z: 0.5 * jnp.sum(f(z) ** 2)))
    z0 = THETA_LS + np.array([2.0, 1.0]) * se
    plain = minimize("lm", f, z0, max_iter=50, tol=1e-8, gtol=1e-10,
                     options={"stat": StatTest(confirm=fd_confirm(f))})
    assert not plain.converged and plain.reason == "no_progress"
    res = minimize("lm", f, z0, max_iter=50, tol=1e-8, gtol=1e-10,
                   options={"stat": StatTest(confirm=fd_confirm(f), line=lambda Z, a: loss(Z))})
    assert res.converged and res.reason == "chi2_realised", res.convergence
    c = res.convergence
    assert c["test"].startswith("realised") and c["value"] <= c["threshold"] == 0.01
    assert len(c["line"]["dchi2"]) == 4 and max(c["line"]["dchi2"]) <= 0.01
    g = np.linspace(-1.0, 1.0, 201)
    G = np.array([[THETA_LS[0] + a * se[0], THETA_LS[1] + b * se[1]] for a in g for b in g])
    assert 2.0 * (res.loss - float(np.min(loss(jnp.asarray(G))))) < 0.01
    assert np.all(np.abs(res.z - THETA_LS) / se < 0.35)


def test_realised_decrease_test_does_not_stop_a_fit_stalled_far_from_the_optimum():
    """The stalled toy of the test above (a dip 5 standard errors out) with the realised-decrease test on:
    the linear model there promises far more than 1 of chi^2, so the test does not apply, and the fit
    still ends within 0.1 standard errors of the optimum."""
    loss = jax.jit(jax.vmap(lambda z: 0.5 * jnp.sum(rough(z) ** 2)))
    z0 = THETA_LS + np.array([5.0 * SE_LS[0], 0.0])
    res = minimize("lm", rough, z0, max_iter=50, tol=1e-8, gtol=1e-10,
                   options={"stat": StatTest(confirm=fd_confirm(rough), line=lambda Z, a: loss(Z))})
    assert res.converged and res.reason in ("gn_step", "chi2_decrease"), res.convergence
    assert np.all(np.abs(res.z - THETA_LS) / SE_LS < 0.1), (res.z - THETA_LS) / SE_LS


def test_no_statistical_or_realised_stop_on_a_fit_stalled_two_stderr_out_in_a_finely_rough_loss():
    """A roughness of amplitude 0.02 on 0.01 standard errors traps LM 2 standard errors from the optimum.
    A local derivative there is the roughness's (its errors ~15x too small), so resolution steps that
    start from it see the roughness too, and grow only ~2x a round: before the steps followed the errors
    to 1.5x in up to five rounds, the principal-axis model there predicted 0.03 of chi^2 and the
    realised-decrease test called the stalled fit converged. Now neither test passes there."""
    f = _rough_both(0.02, 0.01)
    loss = jax.jit(jax.vmap(lambda z: 0.5 * jnp.sum(f(z) ** 2)))
    z0 = THETA_LS + np.array([2.0, 1.0]) * SE_LS
    for axes in ("principal", "coordinate"):
        res = minimize("lm", f, z0, max_iter=60, tol=1e-8, gtol=1e-10,
                       options={"stat": StatTest(axes=axes, confirm=fd_confirm(f), line=lambda Z, a: loss(Z))})
        assert np.any(np.abs(res.z - THETA_LS) / SE_LS > 1.5)  # the trap is real
        assert not res.converged, (axes, res.reason, res.convergence)
        assert res.convergence["dchi2_pred"] > 1.0  # and the resolution model says how far it is
