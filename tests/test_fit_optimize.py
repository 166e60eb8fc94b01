"""Optimisers and the driver (diffsph.fit.optimize) on an analytic burn-pulse toy.

Toy model with the flavour of the real problem: particles heat towards the gas
temperature, ``T_p(t) = T_g - (T_g - T_0) exp(-t/tau_h)``, ignite when
``T_p = T_ign`` (ignition delay ``t_d(T_ign) = -tau_h log((T_g - T_ign)/(T_g - T_0))``,
smooth in ``T_ign``) and the intensity then decays with time constant ``tau``:
``s(t) = sigmoid((t - t_d)/w) exp(-(t - t_d)/tau)``.  Data: unknown camera scale,
5 % multiplicative noise plus a small additive floor, with sigma given.

All fits share one residual function taking the data through ``args`` so the
jitted evaluators compile once per method.
"""

import io
import math
import sys
from pathlib import Path

import numpy as np
import pytest

try:
    import diffsph.fit.optimize  # noqa: F401
except ImportError:  # running from a checkout without installing
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import jax
import jax.numpy as jnp
from jax.experimental import io_callback

from diffsph.fit.data import Curve
from diffsph.fit.loss import residuals
from diffsph.fit.optimize import (FitResult, curve_residual_fn, joint_residual_fn,
                                  load_checkpoint, minimize, save_checkpoint)
from diffsph.fit.progress import ProgressBar, format_line
from diffsph.fit.transforms import ParamSpace, ParamSpec, from_unconstrained
from diffsph.fit.uncertainty import fit_uncertainty


pytestmark = pytest.mark.usefixtures("x64")


from fit_toy import SCALE, SPACE, T, T_0, T_GAS, TAU_H, TRUTH, W, pulse  # noqa: E402,F401


def make_data(rng):
    s = np.asarray(jax.jit(pulse)(jnp.asarray(TRUTH)))
    y = SCALE * s * (1 + 0.05 * rng.standard_normal(s.size)) \
        + 1e-3 * SCALE * rng.standard_normal(s.size)
    sigma = np.sqrt((0.05 * SCALE * s) ** 2 + (1e-3 * SCALE) ** 2)
    return y, sigma


# A "simulator" that can be told to return NaN after a number of runs, and
# that counts how often it really ran (io_callback executes at run time).
SIM = {"calls": 0, "nan_after": None}


def _sim_flag():
    SIM["calls"] += 1
    bad = SIM["nan_after"] is not None and SIM["calls"] > SIM["nan_after"]
    return np.float64(np.nan if bad else 1.0)


def toy_residual(z, args):
    y, w = args
    flag = io_callback(_sim_flag, jax.ShapeDtypeStruct((), jnp.float64), ordered=False)
    return residuals(pulse(from_unconstrained(SPACE, z)) * flag, y, w)


@pytest.fixture(scope="module")
def dataset():
    y, sigma = make_data(np.random.default_rng(7))
    return (jnp.asarray(y), jnp.asarray(1.0 / sigma ** 2)), y, sigma


@pytest.fixture(autouse=True)
def _reset_sim():
    SIM.update(calls=0, nan_after=None)
    yield
    SIM.update(calls=0, nan_after=None)


@pytest.mark.parametrize("method", ["lm", "lbfgs"])
def test_recovers_truth_within_two_standard_errors(dataset, method):
    args, _, _ = dataset
    res = minimize(method, toy_residual, SPACE.z0(), args=args, space=SPACE, max_iter=200)
    assert res.converged, res.reason
    u = fit_uncertainty(res, toy_residual, args=args, space=SPACE, sigma_known=True)
    pull = np.abs(res.theta - TRUTH) / u.stderr
    assert np.all(pull < 2.0), (res.theta, u.stderr)
    assert np.all(np.diff(res.history) <= 1e-12 * res.history[0])  # monotone
    assert len(res.history) == res.iterations + 1
    assert res.eval_history[-1] == res.forward_evals


def test_methods_agree_and_counting(dataset):
    args, _, _ = dataset
    ref = minimize("lm", toy_residual, SPACE.z0(), args=args, space=SPACE)
    # every residual / Jacobian evaluation is counted: for jacfwd the primal runs once
    assert SIM["calls"] == ref.n_residual + ref.n_jacobian
    assert ref.forward_evals == ref.n_residual + ref.n_jacobian * (1 + 2)
    out = {}
    for method, kw in [("lbfgs", {}), ("adam", dict(max_iter=3000)), ("lm", dict(jac="rev"))]:
        SIM["calls"] = 0
        out[method] = r = minimize(method, toy_residual, SPACE.z0(), args=args, space=SPACE, **kw)
        if method == "lbfgs":  # each value-and-gradient runs the primal once
            assert SIM["calls"] == r.n_gradient
            assert r.forward_evals == 2 * r.n_gradient
        if method == "lm":
            assert r.forward_evals == r.n_residual + r.n_jacobian * (1 + 200)
    for method in ("lbfgs", "lm"):
        np.testing.assert_allclose(out[method].theta, ref.theta, rtol=1e-6)
        np.testing.assert_allclose(out[method].loss, ref.loss, rtol=1e-9)
    # the speculative Jacobian changes what is paid, not where the fit goes: the same iterates (here
    # bitwise; in general up to the round-off between the Jacobian's primal and the plain residual),
    # and one residual run saved per accepted step (here every step is accepted)
    SIM["calls"] = 0
    lazy = minimize("lm", toy_residual, SPACE.z0(), args=args, space=SPACE,
                    options=dict(speculate=False))
    assert SIM["calls"] == lazy.n_residual + lazy.n_jacobian
    np.testing.assert_array_equal(lazy.history, ref.history)
    np.testing.assert_array_equal(lazy.z, ref.z)
    assert ref.n_residual == 0 and lazy.n_residual == lazy.iterations
    assert lazy.forward_evals - ref.forward_evals == lazy.iterations
    # Adam with a constant step only hovers near the optimum
    assert out["adam"].reason in ("stalled", "max_iter") and not out["adam"].converged
    assert out["adam"].loss < 1.01 * ref.loss


def test_broyden_lm_reaches_the_same_optimum_with_fewer_jacobians(dataset):
    """The secant (Broyden rank-one) LM: the same optimum as the exact-Jacobian LM, fewer Jacobians,
    every evaluation counted, and the Jacobian it returns (for the standard errors) is the exact one
    at the returned point, not a secant estimate."""
    args, _, _ = dataset
    ref = minimize("lm", toy_residual, SPACE.z0(), args=args, space=SPACE)
    SIM["calls"] = 0
    r = minimize("lm", toy_residual, SPACE.z0(), args=args, space=SPACE, options=dict(broyden=True))
    assert r.converged
    assert SIM["calls"] == r.n_residual + r.n_jacobian
    assert r.forward_evals == r.n_residual + r.n_jacobian * (1 + 2)
    assert r.n_jacobian < ref.n_jacobian and r.n_residual > 0
    # both stop on ftol from different paths (measured: loss 1.5e-10, theta 5e-7 relative apart)
    np.testing.assert_allclose(r.loss, ref.loss, rtol=1e-9)
    np.testing.assert_allclose(r.theta, ref.theta, rtol=1e-5)
    J = np.asarray(jax.jit(jax.jacfwd(toy_residual))(jnp.asarray(r.z), args))
    np.testing.assert_allclose(r.jac, J, rtol=1e-10, atol=1e-12 * np.abs(J).max())


def test_user_jacobian(dataset):
    args, _, _ = dataset
    jac_fn = jax.jit(jax.jacfwd(toy_residual))
    r = minimize("lm", toy_residual, SPACE.z0(), args=args, jac=jac_fn, space=SPACE)
    ref = minimize("lm", toy_residual, SPACE.z0(), args=args, space=SPACE)
    np.testing.assert_allclose(r.theta, ref.theta, rtol=1e-8)


@pytest.mark.parametrize("method", ["lm", "lbfgs", "adam"])
def test_ctrl_c_returns_best_so_far(dataset, method):
    args, _, _ = dataset
    seen = []

    def cb(info):
        seen.append(info.loss)
        if info.iteration == 6:
            raise KeyboardInterrupt

    r = minimize(method, toy_residual, SPACE.z0(), args=args, space=SPACE, callback=cb)
    assert r.reason == "interrupted" and not r.converged
    assert r.iterations == 6 and len(seen) == 6
    assert math.isfinite(r.loss) and r.loss == min(r.history) == seen[-1]
    assert r.loss < r.history[0]
    np.testing.assert_allclose(r.theta, SPACE.theta_of(r.z))


@pytest.mark.parametrize("method,after,options", [
    ("lm", 3, {}), ("lm", 6, {}),                 # NaN at a speculative trial (residual + Jacobian)
    ("lm", 6, {"speculate": False}),              # NaN at a residual-only trial
    ("lm", 9, {"speculate": False}),              # NaN at the Jacobian of an accepted point
    ("lm", 4, {"broyden": True}),                 # NaN at a secant step's trial
    ("lbfgs", 3, None), ("adam", 5, None)])
def test_nan_returns_best_so_far(dataset, method, after, options):
    args, _, _ = dataset
    SIM["nan_after"] = after
    r = minimize(method, toy_residual, SPACE.z0(), args=args, space=SPACE, options=options)
    assert r.reason == "nonfinite" and not r.converged
    assert math.isfinite(r.loss) and r.loss == np.nanmin(r.history)
    assert r.loss <= r.history[0]
    # the returned point really has that loss
    SIM["nan_after"] = None
    rz = np.asarray(jax.jit(toy_residual)(jnp.asarray(r.z), args))
    np.testing.assert_allclose(0.5 * rz @ rz, r.loss, rtol=1e-12)


def test_nan_at_start(dataset):
    args, _, _ = dataset
    SIM["nan_after"] = 0
    r = minimize("lm", toy_residual, SPACE.z0(), args=args, space=SPACE)
    assert r.reason == "nonfinite" and r.iterations == 0
    np.testing.assert_array_equal(r.z, SPACE.z0())


def test_resume_continues_the_same_run(dataset, tmp_path):
    args, _, _ = dataset
    full = minimize("lm", toy_residual, SPACE.z0(), args=args, space=SPACE)
    part = minimize("lm", toy_residual, SPACE.z0(), args=args, space=SPACE, max_iter=3)
    assert part.reason == "max_iter" and part.iterations == 3
    save_checkpoint(tmp_path / "ck.npz", part)
    ck = load_checkpoint(tmp_path / "ck.npz")
    assert ck["iterations"] == 3 and ck["method"] == "lm"
    rest = minimize("lm", toy_residual, None, args=args, space=SPACE, resume=ck)
    assert rest.iterations == full.iterations
    np.testing.assert_allclose(rest.z, full.z, rtol=1e-12)
    np.testing.assert_allclose(rest.history, full.history, rtol=1e-12)
    # resuming recomputes one Jacobian at the saved point
    assert rest.n_jacobian == full.n_jacobian + 1
    # plain z + iteration count also works (fresh damping)
    again = minimize("lm", toy_residual, part.z, args=args, space=SPACE, start_iteration=3)
    assert again.converged and again.iterations > 3
    np.testing.assert_allclose(again.theta, full.theta, rtol=1e-6)


def test_callback_can_stop_and_progress_bar(dataset):
    args, _, _ = dataset
    r = minimize("lm", toy_residual, SPACE.z0(), args=args, space=SPACE,
                 callback=lambda info: info.iteration >= 2)
    assert r.reason == "callback" and r.iterations == 2
    quiet = io.StringIO()  # not a TTY: nothing written
    minimize("lm", toy_residual, SPACE.z0(), args=args, space=SPACE,
             callback=ProgressBar(50, names=SPACE.names, stream=quiet))
    assert quiet.getvalue() == ""
    loud = io.StringIO()
    bar = ProgressBar(50, names=SPACE.names, stream=loud, force=True, min_interval=0.0)
    minimize("lm", toy_residual, SPACE.z0(), args=args, space=SPACE, callback=bar)
    bar.close()
    text = loud.getvalue()
    # tqdm's bar: the budget, elapsed<remaining and the rate, and the loss and parameters as its postfix
    assert text.endswith("\n") and "/50 [" in text and "<" in text and "it/s" in text
    assert "T_ign=" in text and "loss" in text
    assert format_line(5, 10, 1.5, [1.0, 2.0], ["a", "b"], 7, width=4) == "loss 1.5  evals 7  a=1 b=2"


def test_degenerate_model_is_not_reported_as_converged():
    # hard ignition switch: T_ign never reached in the window -> curve identically 0
    t = np.linspace(0, 1e-3, 50)
    y = np.exp(-t / 3e-4)
    space = ParamSpace([ParamSpec("t_d", 2e-3, 0.0, 5e-3), ParamSpec("tau", 3e-4, 1e-6, 1.0, "log")])

    def model(th):
        return jnp.where(t > th[0], jnp.exp(-(t - th[0]) / th[1]), 0.0)

    fn = curve_residual_fn(model, Curve(t, y, None, "mem"), space)
    for method in ("lm", "lbfgs"):
        r = minimize(method, fn, space.z0(), has_aux=True, space=space)
        assert r.reason == "degenerate_model" and not r.converged
        assert bool(r.aux["degenerate"])
        np.testing.assert_allclose(r.loss, 0.5 * np.sum(y * y))


@pytest.mark.extra
def test_optx_lm_reaches_the_built_in_lm_optimum(dataset):
    """The optional optimistix method (extra ``diffsph[optx]``) lands on the built-in LM's optimum."""
    pytest.importorskip("optimistix", reason="needs the optional extra diffsph[optx] (pip install \"diffsph[optx]\")")
    args, _, _ = dataset
    ref = minimize("lm", toy_residual, SPACE.z0(), args=args, space=SPACE)
    r = minimize("optx-lm", toy_residual, SPACE.z0(), args=args, space=SPACE)
    np.testing.assert_allclose(r.theta, ref.theta, rtol=1e-6)
    np.testing.assert_allclose(r.loss, ref.loss, rtol=1e-9)


def test_optx_lm_without_the_extra_names_the_pip_command(monkeypatch):
    from diffsph.base import extras
    from diffsph.base.errors import MissingExtraError

    monkeypatch.setattr(extras.importlib.util, "find_spec", lambda name: None)
    with pytest.raises(MissingExtraError, match=r'pip install "diffsph\[optx\]"'):
        minimize("optx-lm", toy_residual, SPACE.z0())


def test_bad_arguments():
    with pytest.raises(ValueError, match="unknown method"):
        minimize("newton", toy_residual, SPACE.z0())
    with pytest.raises(ValueError, match="only jac='fwd'"):
        minimize("optx-lm", toy_residual, SPACE.z0(), jac="rev")
    assert FitResult.__dataclass_fields__["reason"]


def test_joint_fit_shared_and_per_experiment_parameters():
    # two experiments: own ignition temperature each, shared decay time
    space = ParamSpace([ParamSpec("T_ign", 900.0, 400.0, 1400.0, shared=False),
                        ParamSpec("tau", 2e-3, 1e-5, 1e-1, "log")], n_experiments=2)
    truths = [np.array([718.0, 0.8e-3]), np.array([792.0, 0.8e-3])]
    rng = np.random.default_rng(11)
    curves = []
    for th in truths:
        s = np.asarray(jax.jit(pulse)(jnp.asarray(th)))
        curves.append(Curve(T, (2.0 + len(curves)) * s * (1 + 0.02 * rng.standard_normal(s.size)),
                            None, f"exp{len(curves)}"))
    fn = joint_residual_fn([pulse, pulse], curves, space)
    r = minimize("lm", fn, space.z0(), has_aux=True, space=space)
    assert r.converged, r.reason
    u = fit_uncertainty(r, fn, has_aux=True, space=space, sigma_known=False, n_linear=2,
                        kind="sandwich")
    assert u.dof == 400 - 3 - 2 and u.separable
    pull = np.abs(r.theta - [718.0, 792.0, 0.8e-3]) / u.stderr
    assert np.all(pull < 3.0), (r.theta, u.stderr)
    np.testing.assert_allclose(r.aux["scale"], [2.0, 3.0], rtol=2e-2)
    assert space.names == ("T_ign[0]", "T_ign[1]", "tau")
