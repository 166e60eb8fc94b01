"""Closed-form scaled-curve loss (diffsph.fit.loss)."""

import sys
from pathlib import Path

import numpy as np
import pytest

try:
    import diffsph.fit.loss  # noqa: F401
except ImportError:  # running from a checkout without installing
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import jax
import jax.numpy as jnp

from diffsph.fit.loss import loss, residuals, scaled_fit, weights_from_sigma

scipy_optimize = pytest.importorskip("scipy.optimize")
scipy_linalg = pytest.importorskip("scipy.linalg")


pytestmark = pytest.mark.usefixtures("x64")


T = np.linspace(0.0, 4e-3, 120)

# everything jitted: eager op-by-op dispatch compiles every primitive separately
_fit = jax.jit(scaled_fit, static_argnums=3)
_res = jax.jit(residuals, static_argnums=3)
_dloss_ds = jax.jit(jax.grad(loss), static_argnums=3)


def pulse(theta, t=T):
    """Burn-intensity-like pulse: smooth ignition at t_d(T_ign), decay tau."""
    T_ign, tau = theta[0], theta[1]
    td = -0.5e-3 * jnp.log((1500.0 - T_ign) / 1200.0)
    x = t - td
    return jax.nn.sigmoid(x / 5e-5) * jnp.exp(-x / tau)


_pulse = jax.jit(pulse)


def _data(seed=0):
    rng = np.random.default_rng(seed)
    s = np.asarray(_pulse(jnp.array([700.0, 9e-4])))
    y = 3.0 * s * (1 + 0.05 * rng.standard_normal(s.size)) + 0.2
    sigma = 0.05 * 3.0 * s + 0.01
    return s, y, sigma


@pytest.mark.parametrize("weighted", [False, True])
def test_scale_matches_scipy(weighted):
    s, y, sigma = _data()
    s = s * (1 + 0.3 * np.sin(T * 3e3))  # model shape differs from the data
    w = 1 / sigma ** 2 if weighted else np.ones_like(y)
    fit = _fit(jnp.asarray(s), jnp.asarray(y), jnp.asarray(w) if weighted else None, False)
    sw = np.sqrt(w)
    exact = scipy_linalg.lstsq((sw * s)[:, None], sw * y)[0][0]  # direct (QR/SVD) solve
    ref = scipy_optimize.least_squares(lambda a: sw * (a[0] * s - y), [1.0],
                                       xtol=1e-15, ftol=1e-15, gtol=1e-15)
    np.testing.assert_allclose(float(fit.scale), exact, rtol=1e-12)
    np.testing.assert_allclose(float(fit.scale), ref.x[0], rtol=1e-8)
    np.testing.assert_allclose(float(fit.loss), ref.cost, rtol=1e-10)
    np.testing.assert_allclose(np.asarray(fit.residuals), ref.fun, rtol=1e-7, atol=1e-9)
    assert not bool(fit.degenerate) and float(fit.baseline) == 0.0


@pytest.mark.parametrize("weighted", [False, True])
def test_scale_and_baseline_match_scipy(weighted):
    s, y, sigma = _data(1)
    w = 1 / sigma ** 2 if weighted else np.ones_like(y)
    fit = _fit(jnp.asarray(s), jnp.asarray(y), jnp.asarray(w) if weighted else None, True)
    sw = np.sqrt(w)
    exact = scipy_linalg.lstsq(np.column_stack([sw * s, sw]), sw * y)[0]
    ref = scipy_optimize.least_squares(lambda p: sw * (p[0] * s + p[1] - y),
                                       [1.0, 0.0], xtol=1e-15, ftol=1e-15, gtol=1e-15)
    np.testing.assert_allclose([float(fit.scale), float(fit.baseline)], exact, rtol=1e-11)
    np.testing.assert_allclose([float(fit.scale), float(fit.baseline)], ref.x, rtol=1e-7)
    np.testing.assert_allclose(float(fit.loss), ref.cost, rtol=1e-10)


def test_scale_invariance_and_extreme_units():
    s, y, _ = _data()
    for fb in (False, True):
        r0 = np.asarray(_res(jnp.asarray(s), jnp.asarray(y), None, fb))
        for k in (1e-200, 1e-30, 1e30, 1e200):
            rk = np.asarray(_res(jnp.asarray(s * k), jnp.asarray(y), None, fb))
            np.testing.assert_allclose(rk, r0, rtol=1e-10, atol=1e-13)
    # float32 burn rates of 1e-25 would underflow in s**2 without normalisation
    s32 = jnp.asarray(s * 1e-25, jnp.float32)
    r32 = _res(s32, jnp.asarray(y, jnp.float32), None, False)
    assert r32.dtype == jnp.float32
    r64 = np.asarray(_res(jnp.asarray(s), jnp.asarray(y), None, False))
    np.testing.assert_allclose(np.asarray(r32), r64, rtol=1e-4, atol=1e-5)


def _model_loss(th, y, w, fit_baseline):
    return loss(pulse(jnp.array([th[0], jnp.exp(th[1])])), y, w, fit_baseline)


def _model_res(th, y, w, fit_baseline):
    return residuals(pulse(jnp.array([th[0], jnp.exp(th[1])])), y, w, fit_baseline)


_f = jax.jit(_model_loss, static_argnums=3)
_g = jax.jit(jax.grad(_model_loss), static_argnums=3)


@pytest.mark.parametrize("fit_baseline", [False, True])
def test_gradient_through_closed_form_matches_finite_differences(fit_baseline):
    _, y, sigma = _data(2)
    y, w = jnp.asarray(y), jnp.asarray(1 / sigma ** 2)
    # gradient w.r.t. model parameters (T_ign, log tau)
    th0 = np.array([720.0, np.log(8e-4)])
    f = lambda th: float(_f(jnp.asarray(th), y, w, fit_baseline))
    g = np.asarray(_g(jnp.asarray(th0), y, w, fit_baseline))
    fd = []
    for k, h in enumerate([1e-3, 1e-6]):
        e = np.zeros(2)
        e[k] = h
        # 4th-order central difference
        fd.append((-f(th0 + 2 * e) + 8 * f(th0 + e) - 8 * f(th0 - e) + f(th0 - 2 * e)) / (12 * h))
    np.testing.assert_allclose(g, np.array(fd), rtol=1e-6)


def test_forward_and_reverse_jacobians_agree():
    _, y, _ = _data(2)
    y = jnp.asarray(y)
    th0 = jnp.array([720.0, np.log(8e-4)])

    @jax.jit
    def both(th):
        Jf = jax.jacfwd(_model_res)(th, y, None, True)
        Jr = jax.jacrev(_model_res)(th, y, None, True)
        g = jax.grad(_model_loss)(th, y, None, True)
        return Jf, Jr, g, _model_res(th, y, None, True)

    Jf, Jr, g, r = map(np.asarray, both(th0))
    np.testing.assert_allclose(Jf, Jr, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(Jf.T @ r, g, rtol=1e-9)


def test_zero_model_curve_is_flagged_with_finite_loss_and_zero_gradient():
    _, y, sigma = _data()
    y, w = jnp.asarray(y), jnp.asarray(1 / sigma ** 2)
    z = jnp.zeros_like(y)
    fit = _fit(z, y, w, False)
    assert bool(fit.degenerate)
    np.testing.assert_allclose(np.asarray(fit.residuals), -np.sqrt(w) * y)
    np.testing.assert_allclose(float(fit.loss), 0.5 * float(np.sum(w * y * y)))
    g = _dloss_ds(z, y, w, False)
    assert np.all(np.asarray(g) == 0.0)
    # it is the worst value the loss can take: any non-zero curve does at least as well
    s, _, _ = _data(3)
    assert float(_fit(jnp.asarray(s), y, w, False).loss) <= float(fit.loss)
    # with a baseline a constant curve is the degenerate case
    c = jnp.full_like(y, 2.5)
    fb = _fit(c, y, w, True)
    assert bool(fb.degenerate)
    ybar = float(np.sum(w * y) / np.sum(w))
    np.testing.assert_allclose(float(fb.baseline), ybar)
    np.testing.assert_allclose(np.asarray(fb.residuals), np.sqrt(w) * (ybar - y), atol=1e-12)
    assert np.all(np.isfinite(np.asarray(_dloss_ds(c, y, w, True))))


def test_nan_model_propagates_and_is_not_degenerate():
    _, y, _ = _data()
    fit = _fit(jnp.full(y.shape, jnp.nan), jnp.asarray(y), None, False)
    assert not bool(fit.degenerate)
    assert np.isnan(float(fit.loss))


def test_weights_and_shapes():
    assert weights_from_sigma(None) is None
    np.testing.assert_allclose(np.asarray(weights_from_sigma(np.array([0.5, 2.0]))), [4.0, 0.25])
    with pytest.raises(ValueError, match="equal length"):
        scaled_fit(jnp.ones(5), jnp.ones(6))
