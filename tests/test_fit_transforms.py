"""Bounded parameter transforms (diffsph.fit.transforms)."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

try:
    import diffsph.fit.transforms  # noqa: F401
except ImportError:  # running from a checkout without installing
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import jax
import jax.numpy as jnp

from diffsph.fit.transforms import (ParamError, ParamSpace, ParamSpec, from_unconstrained,
                                    to_unconstrained, transform_jacobian)


pytestmark = pytest.mark.usefixtures("x64")


def _space():
    # every kind: interval (linear), log-logit, log (0,inf), identity, lower, upper,
    # and a per-experiment parameter
    return ParamSpace([
        ParamSpec("T_ign", 718.0, 500.0, 1400.0),
        ParamSpec("c2", 0.0139, 1e-5, 10.0, "log"),
        ParamSpec("K", [2.2e5, 2.8e4, 2.35e4], 0.0, math.inf, "log", shared=False),
        ParamSpec("E_a2", 30.85),
        ParamSpec("tau", 1e-3, 0.0),
        ParamSpec("neg", -2.0, hi=-1.0),
    ], n_experiments=3)


def test_layout_and_select():
    sp = _space()
    assert sp.names == ("T_ign", "c2", "K[0]", "K[1]", "K[2]", "E_a2", "tau", "neg")
    assert sp.kinds == ("interval", "interval", "identity", "identity", "identity",
                        "identity", "lower", "upper")
    th = np.arange(1.0, 9.0)
    np.testing.assert_array_equal(np.asarray(sp.select(th, 1)), [1, 2, 4, 6, 7, 8])
    assert float(sp.as_dict(th, 2)["K"]) == 5.0


def test_round_trip_both_ways():
    sp = _space()
    th0 = sp.theta0
    z0 = sp.z0()
    np.testing.assert_allclose(sp.theta_of(z0), th0, rtol=1e-13)
    z = np.random.default_rng(0).normal(scale=3.0, size=sp.size)
    np.testing.assert_allclose(sp.z_of(sp.theta_of(z)), z, rtol=1e-9, atol=1e-9)
    # the traceable functions agree with the host conveniences
    np.testing.assert_allclose(np.asarray(jax.jit(lambda q: from_unconstrained(sp, q))(z)),
                               sp.theta_of(z))
    np.testing.assert_allclose(
        np.asarray(jax.jit(lambda q: to_unconstrained(sp, q))(sp.theta_of(z))), z,
        rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("zval", [-1e308, -1e4, -800.0, -40.0, 40.0, 800.0, 1e4, 1e308])
def test_extreme_z_stays_in_bounds_and_finite(zval):
    sp = _space()
    th = sp.theta_of(np.full(sp.size, zval))
    assert np.all(np.isfinite(th))
    assert np.all(th >= sp.lo) and np.all(th <= sp.hi)
    d = sp.jacobian_diag(np.full(sp.size, zval))
    assert np.all(np.isfinite(d)) and np.all(d >= 0)


def test_jacobian_matches_finite_differences():
    sp = _space()
    z = np.random.default_rng(1).normal(size=sp.size)
    d = sp.jacobian_diag(z)
    h = 1e-6
    fd = np.array([(sp.theta_of(z + h * e) - sp.theta_of(z - h * e))[k] / (2 * h)
                   for k, e in enumerate(np.eye(sp.size))])
    np.testing.assert_allclose(d, fd, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(transform_jacobian(sp, jnp.asarray(z))), np.diag(d))
    # log-logit: d theta/dz = theta * (log hi - log lo) s (1 - s)
    sgm = 1 / (1 + np.exp(-z[1]))
    np.testing.assert_allclose(d[1], sp.theta_of(z)[1] * np.log(10 / 1e-5) * sgm * (1 - sgm),
                               rtol=1e-12)


@pytest.mark.parametrize("spec,words", [
    (ParamSpec("a", 1.0, 2.0, 1.0), "need lo < hi"),
    (ParamSpec("a", 1.0, -1.0, 2.0, "log"), "lo >= 0"),
    (ParamSpec("a", 1.0, 0.0, 2.0, "cubic"), "scale must be"),
    (ParamSpec("a", 2.0, 0.0, 2.0), "strictly inside"),
    (ParamSpec("a", float("nan"), 0.0, 2.0), "strictly inside"),
    (ParamSpec("a", [1.0, 1.5], 0.0, 2.0), "init must be one value"),
])
def test_bad_specs_name_the_parameter(spec, words):
    with pytest.raises(ParamError, match=words) as ei:
        ParamSpace([spec])
    assert "'a'" in str(ei.value)


def test_duplicate_and_out_of_bounds():
    with pytest.raises(ParamError, match="twice"):
        ParamSpace([ParamSpec("a", 1.0), ParamSpec("a", 2.0)])
    with pytest.raises(ParamError, match="per experiment"):
        ParamSpace([ParamSpec("K", [1.0, 2.0], 0.0, shared=False)], n_experiments=3)
    sp = ParamSpace([ParamSpec("a", 1.0, 0.0, 2.0), ParamSpec("b", 1.0, 0.0)])
    with pytest.raises(ParamError, match="'b' = -1.0 is not strictly inside"):
        sp.z_of(np.array([1.0, -1.0]))
    with pytest.raises(ParamError, match="shape"):
        sp.z_of(np.array([1.0]))
