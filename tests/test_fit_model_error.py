"""The resolution model-error term (diffsph.fit.model_error): Richardson's factor, the running maximum, the
weights it gives the fit, the config, and a frozen fit that carries it into its report and chi^2."""
from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffsph.base.errors import ConfigError
from diffsph.fit import config as fitconfig
from diffsph.fit import driver
from diffsph.fit.model_error import richardson_factor, running_max

from test_fit_driver import fit_cache, write_config  # noqa: F401  (the session's shared history cache)


@pytest.mark.parametrize("h, h_c, p, k", [(8e-3, 4e-3, 1.0, 2.0), (8e-3, 16e-3, 1.0, 1.0), (8e-3, 4e-3, 2.0, 4.0 / 3.0),
                                          (8e-3, 2e-3, 1.0, 4.0 / 3.0), (8e-3, 4e-3, 0.5, 2 ** 0.5 / (2 ** 0.5 - 1))])
def test_richardson_factor_is_the_error_of_a_power_law_curve(h, h_c, p, k):
    """For I(h) = I0 + C h^p the factor times |I(h) - I(h_c)| is exactly |I(h) - I0|."""
    C, I0 = 3.7, 1.25
    I = lambda x: I0 + C * x ** p  # noqa: E731
    f = richardson_factor(h, h_c, p)
    assert f == pytest.approx(k, rel=1e-12)
    assert f * abs(I(h) - I(h_c)) == pytest.approx(abs(I(h) - I0), rel=1e-12)


def test_richardson_factor_refuses_the_same_or_nonpositive_spacing():
    with pytest.raises(ConfigError, match="own dx"):
        richardson_factor(8e-3, 8e-3, 1.0)
    with pytest.raises(ConfigError, match="positive"):
        richardson_factor(8e-3, 4e-3, 0.0)


def test_running_max_covers_a_shift_of_spread_samples():
    e = np.array([0.0, 0.0, 5.0, 0.0, 0.0, 1.0, 0.0])
    np.testing.assert_array_equal(running_max(e, 0), e)
    np.testing.assert_array_equal(running_max(e, 1), [0, 5, 5, 5, 1, 1, 1])
    # a spike shifted by one sample is still covered
    assert np.all(running_max(e, 1) >= np.roll(e, 1) * (np.arange(7) > 0))


def test_config_section_is_validated(tmp_path):
    p = write_config(tmp_path)
    fc = fitconfig.load_fit_config(p)
    assert fc.model_error == {"method": "none", "dx": 0.0, "order": 1.0, "spread": 1}
    fc = fitconfig.load_fit_config(p, ['model_error.method="resolution"', "model_error.dx=32e-3"])
    assert fc.model_error["method"] == "resolution" and fc.model_error["dx"] == 32e-3
    for bad, what in (('model_error.method="richardson"', "method"), ("model_error.order=0", "order"),
                      ("model_error.dx=-1e-3", "dx"), ("model_error.spread=-1", "spread"),
                      ("model_error.size=2", "unknown key")):
        with pytest.raises(ConfigError, match=what):
            fitconfig.load_fit_config(p, [bad])


@pytest.fixture(scope="module")
def prob(tmp_path_factory):
    fc = fitconfig.load_fit_config(write_config(tmp_path_factory.mktemp("merr")))
    return driver.Problem(fc).prepare()


def test_model_sigma_adds_to_sigma_in_quadrature(prob):
    """The loss with a model-error term e equals the loss of the same data whose sigma is sqrt(sigma^2 + e^2)."""
    e = prob.experiments[0]
    sig = np.asarray(e.curve.sigma, float)
    em = 0.5 * sig + 0.1 * np.abs(np.asarray(e.curve.y, float))
    th = jnp.asarray([[1.39e-5, 725.0]])
    L = lambda: float(jax.jit(prob.theta_loss_fn("frozen"))(th, prob.data("frozen"))[0])  # noqa: E731
    L0 = L()
    prob.set_model_sigma([em])
    try:
        L1 = L()
        np.testing.assert_allclose(prob.sigma(0), np.sqrt(sig ** 2 + em ** 2), rtol=1e-15)
        # the same by hand: the residuals at the closed-form scale and baseline with the combined weights
        from diffsph.fit.loss import scaled_fit

        s = np.asarray(e.curve_fn("frozen", prob.names)(th[0], prob.data("frozen")[0]))
        ft = scaled_fit(jnp.asarray(s), jnp.asarray(e.curve.y), jnp.asarray(1.0 / (sig ** 2 + em ** 2)), True)
        assert L1 == pytest.approx(float(ft.loss), rel=1e-12)
        assert L1 < L0  # larger sigma, smaller chi^2
    finally:
        prob.set_model_sigma(None)
    assert L() == pytest.approx(L0, rel=1e-14)
    with pytest.raises(ValueError, match="shape"):
        prob.set_model_sigma([em[:-1]])


@pytest.mark.slow
def test_frozen_fit_reports_its_resolution_error(tmp_path):
    """A frozen fit at dx 16 mm with the term against dx 32 mm: the report carries it, the chi^2 is that of the
    combined sigma, and the fit's errors grow."""
    p = write_config(tmp_path)
    base = fitconfig.load_fit_config(p)
    fc = fitconfig.load_fit_config(p, ['model_error.method="resolution"', "model_error.dx=32e-3"])
    plain = driver.run_fit(base)
    with_term = driver.run_fit(fc)
    me = with_term.report["model_error"]
    assert me["mode"] == "frozen" and me["dx_m"] == 16e-3 and me["dx_compare_m"] == 32e-3 and me["factor"] == 1.0
    assert me["experiments"][0]["rms_ratio"] > 0
    assert "model_error" not in plain.report
    assert with_term.report["reduced_chi2"] < plain.report["reduced_chi2"]
    for n in ("c2", "T_ign"):
        assert with_term.report["stderr"][n] > plain.report["stderr"][n]
    json.dumps(with_term.report)  # plain JSON
