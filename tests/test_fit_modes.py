"""Fit fidelities: frozen and coupled model curves, their derivatives against finite differences, the
coupled continuation against the simulator's own full reactive run, vmapped coupled batches, device
sharding, and a frozen-mode twin recovery -- all at the coarse test resolution (dx = 16 mm).

The acceptance figures at the shipped configs' resolution (dx = 8 mm) come from
``benchmarks/fit_acceptance.py`` (``benchmarks/results/fit_acceptance.json``).
"""
from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffsph.fit import driver
from diffsph.fit import config as fitconfig
from diffsph.fit.data import Curve

from test_fit_driver import fit_cache, write_config  # noqa: F401  (the session's shared history cache)

T_TEST = np.array([1.39e-5, 725.0])  # (c2, T_ign): a point with a sizeable gradient


@pytest.fixture(scope="module")
def prob(tmp_path_factory):
    fc = fitconfig.load_fit_config(write_config(tmp_path_factory.mktemp("modes")))
    return driver.Problem(fc).prepare()


def _loss(prob, mode):
    f = prob.theta_loss_fn(mode)
    data = prob.data(mode)
    return (lambda th: f(th[None, :], data)[0]), data


def _check_fd(L, theta, rel=1e-3, steps=(1e-4, 3e-5)):
    """Forward-mode gradient vs central differences at relative steps ``steps`` (the best one counts).

    The coupled loss is piecewise smooth: the reactive SPH run has kinks (limiters, latches, drag-law
    branches, ...) whose effect on the loss is ~1e-6 relative, on T_ign scales of 1e-5..1e-4 relative,
    so central differences over such steps straddle them; below that scale the loss is smooth and the
    differences converge to the forward-mode derivative (measured: 3e-6 relative at a 1e-8 step)."""
    g = np.asarray(jax.jit(jax.jacfwd(L))(jnp.asarray(theta)))
    Lj = jax.jit(L)
    out = []
    for i in range(theta.size):
        best = np.inf
        for s in steps:
            h = s * abs(theta[i])
            e = np.zeros_like(theta)
            e[i] = h
            fd = (float(Lj(jnp.asarray(theta + e))) - float(Lj(jnp.asarray(theta - e)))) / (2 * h)
            best = min(best, abs(fd - g[i]) / abs(fd))
        out.append(best)
        assert best < rel, (i, g[i], best)
    return g, out


def test_frozen_gradient_matches_central_differences(prob):
    L, _ = _loss(prob, "frozen")
    g, err = _check_fd(L, T_TEST.copy())
    assert np.all(np.abs(g) > 0)


@pytest.mark.slow
def test_coupled_gradient_matches_central_differences(prob):
    L, _ = _loss(prob, "coupled")
    g, err = _check_fd(L, T_TEST.copy(), steps=(1e-6, 1e-7, 1e-8))
    assert np.all(np.abs(g) > 0)


@pytest.mark.slow
def test_coupled_continuation_is_the_full_reactive_run(prob):
    """From the stored inert state, the coupled window reproduces the simulator's own reactive run
    (integrator.advance with the burn model on from t = 0), record by record."""
    from diffsph.core import integrator
    from diffsph.fit.experiment import burn_params

    e = prob.experiments[0]
    h = e.history
    params = burn_params(e.base_params, prob.names, jnp.asarray(T_TEST))
    n_win = 2 * h.chunk  # 0.2 ms past the start state
    f = jax.jit(e.grid_fn("coupled"))
    I = np.asarray(f(params, e.coupled_data()))[: n_win + 1]
    model = dataclasses.replace(e.model, n_sub=h.n_sub, n_rec=h.chunk, n_snap=1)
    s, _ = integrator.start(e.setup.state, params, model)
    rates = []
    for _ in range(e.b0 + 2):
        s, (r, _) = integrator.advance(s, params, model)
        rates.append(np.asarray(r["burn_rate"]))
    full = np.concatenate(rates)[e.k0 - 1: e.k0 + n_win]
    assert int(s.err.code) == 0
    scale = np.max(np.abs(I))
    assert scale > 0
    np.testing.assert_allclose(I, full, rtol=0, atol=1e-7 * scale)


@pytest.mark.slow
def test_vmapped_coupled_batch_equals_serial_runs(prob):
    from diffsph.fit.grid import GridAxis, evaluate_grid

    ax = GridAxis("T_ign", 722.0, 728.0, 2)
    res = evaluate_grid(prob, [ax], mode="coupled", batch_size=2, keep_curves=False)
    L, _ = _loss(prob, "coupled")
    Lj = jax.jit(L)
    serial = [float(Lj(jnp.asarray([prob.space.theta0[0], T]))) for T in ax.values]
    np.testing.assert_allclose(res.loss, serial, rtol=1e-9)


def test_jacobian_kinds_agree_with_block_structure(tmp_path):
    """jvp (per-parameter tangents, block-structured for joint fits) equals jax.jacfwd; central differences
    (one vmapped batch per experiment) agree to O(step^2) and forward differences to O(step) -- on a
    two-experiment frozen problem with c2 shared and T_ign per experiment."""
    p = write_config(tmp_path)
    text = p.read_text().replace("bounds = [650.0, 820.0]", "bounds = [650.0, 820.0]\nshared = false")
    text += text[text.index("[[experiment]]"):].replace('name = "exp6"', 'name = "exp6b"')
    p.write_text(text.replace("init = 718.0", "init = [718.0, 724.0]"))
    fc = fitconfig.load_fit_config(p)
    pr = driver.Problem(fc).prepare()
    assert pr.space.names == ("c2", "T_ign[0]", "T_ign[1]")
    r = pr.residual_fn("frozen")
    data = pr.data("frozen")
    z = jnp.asarray(pr.space.z0())
    J_fwd = np.asarray(jax.jit(jax.jacfwd(lambda z: r(z, data)[0]))(z))
    J_jvp = np.asarray(pr.jac_arg("frozen", "jvp")(z, data))
    J_fd = np.asarray(pr.jac_arg("frozen", "fd", 1e-4)(z, data))
    n0 = pr.experiments[0].curve.n
    assert np.all(J_fwd[:n0, 2] == 0) and np.all(J_fwd[n0:, 1] == 0)  # the blocks
    scale = np.abs(J_fwd).max(axis=0)
    np.testing.assert_allclose(J_jvp, J_fwd, rtol=0, atol=1e-12 * scale.max())
    assert np.max(np.abs(J_fd - J_fwd) / scale) < 1e-4
    # forward differences (the centre is the residual at z): first order in the step
    errs = []
    for step in (1e-4, 1e-5):
        J_f, (r_f, aux_f) = pr.jac_arg("frozen", "fd_forward", step)(z, data)
        errs.append(np.max(np.abs(np.asarray(J_f) - J_fwd) / scale))
        np.testing.assert_allclose(np.asarray(r_f), np.asarray(r(z, data)[0]), rtol=0, atol=1e-13)
        np.testing.assert_allclose(np.asarray(aux_f["scale"]), np.asarray(r(z, data)[1]["scale"]), rtol=1e-13)
    # first order: the error falls 10x per decade of step (measured 7.1e-3 at 1e-4: h/2 |r''| of the frozen
    # curve in T_ign, whose switch width is 5 K)
    assert errs[0] < 1e-2 and 8.0 < errs[0] / errs[1] < 12.0, errs
    # the central batch looped (lax.map, as coupled runs use it) equals the vmapped one
    from diffsph.fit.problem import _central
    parts, cols = pr.residual_parts("frozen", "none"), pr._columns(2)
    h = jnp.full((3,), 1e-3)
    Jv = np.asarray(jax.jit(lambda z, d: _central(parts, cols, z, d, h, "vmap"))(z, data))
    Jm = np.asarray(jax.jit(lambda z, d: _central(parts, cols, z, d, h, "map"))(z, data))
    np.testing.assert_allclose(Jm, Jv, rtol=0, atol=1e-9 * np.abs(Jv).max())
    # and looped on the host (the coupled runs' batch, FD_BATCH), traced here: the same columns
    Jl = np.asarray(jax.jit(lambda z, d: _central(parts, cols, z, d, h, "loop"))(z, data))
    np.testing.assert_allclose(Jl, Jv, rtol=0, atol=1e-9 * np.abs(Jv).max())


def test_coupled_evaluations_share_one_compiled_run(prob, monkeypatch):
    """A coupled fit's residual, its forward- and central-difference Jacobians and its batched losses all
    run one compiled single run per experiment (FD_BATCH["coupled"] == "loop"), compiled once; the host
    loop gives the numbers the traced residual gives, and its rows on two threads the numbers of one."""
    from diffsph.fit.optimize.evaluators import is_host
    from diffsph.fit.problem import FD_BATCH, _z_steps

    ev = sys.modules["diffsph.fit.optimize.evaluators"]  # the module (the package exports a function of its name)
    monkeypatch.setattr(ev, "LOOP_THREADS", 2)
    assert FD_BATCH["coupled"] == "loop"
    data = prob.data("coupled")
    z = jnp.asarray(prob.space.z0())
    r = prob.residual_fn("coupled")
    assert is_host(r)
    r0, aux0 = r(z, data)
    J_f, (r_f, _) = prob.jac_arg("coupled", "fd_forward", 1e-3)(z, data)
    J_d = np.asarray(prob.jac_arg("coupled", "fd", 1e-3)(z, data))
    h = jnp.full((z.size,), 1e-3)
    J_c = np.asarray(prob.resolution_jac("coupled")(z, data, h))
    Z = jnp.stack([z, z + 1e-3])
    L = np.asarray(prob.loss_batch("coupled")(Z, data))
    cores = prob._core[("coupled", "none")]
    assert len(prob._core) == 1 and all(c._cache_size() == 1 for c in cores)  # compiled once, shared
    # the forward differences' centre is the residual; the batched loss is the residual's
    np.testing.assert_array_equal(np.asarray(r_f), np.asarray(r0))
    assert L[0] == pytest.approx(0.5 * float(jnp.sum(r0 ** 2)), rel=1e-14)
    assert L[1] == pytest.approx(0.5 * float(jnp.sum(r(Z[1], data)[0] ** 2)), rel=1e-14)
    # the Jacobians' columns are the differences of single residual calls at the same steps
    hz = np.asarray(_z_steps(prob.space, z, 1e-3))
    for i in range(z.size):
        e = jnp.zeros_like(z).at[i].set(hz[i])
        up, dn = np.asarray(r(z + e, data)[0]), np.asarray(r(z - e, data)[0])
        np.testing.assert_allclose(J_d[:, i], (up - dn) / (2 * hz[i]), rtol=1e-12, atol=1e-12 * np.abs(J_d).max())
        np.testing.assert_allclose(np.asarray(J_f)[:, i], (up - np.asarray(r0)) / hz[i], rtol=1e-12,
                                   atol=1e-12 * np.abs(J_d).max())
    assert np.all(np.abs(J_d).max(axis=0) > 0)
    # the rows on the calling thread alone: bit for bit the threaded columns
    monkeypatch.setattr(ev, "LOOP_THREADS", 1)
    np.testing.assert_array_equal(np.asarray(prob.resolution_jac("coupled")(z, data, h)), J_c)
    # the traced (jitted) residual: the same numbers to round-off
    r_t, aux_t = jax.jit(r)(z, data)
    np.testing.assert_allclose(np.asarray(r_t), np.asarray(r0), rtol=0, atol=1e-9 * np.abs(np.asarray(r0)).max())
    np.testing.assert_allclose(np.asarray(aux_t["curves"][0]), np.asarray(aux0["curves"][0]), rtol=1e-9)


@pytest.mark.slow  # thorough tier: benchmarks/thorough_tests.py (the README's command leaves it out for time)
def test_frozen_twin_recovery_within_two_stderr(prob, tmp_path):
    """Data made by the frozen model itself at known parameters (6 % noise, baseline, exposure): the fit
    from Table 3 test 3 recovers them within two reported standard errors."""
    e = prob.experiments[0]
    truth = np.array([1.1e-5, 730.0])
    f = jax.jit(e.curve_fn("frozen", prob.names))
    clean = np.asarray(f(jnp.asarray(truth), e.frozen_data()))
    clean = 1000 * clean / clean.max()
    rng = np.random.default_rng(7)
    sd = np.sqrt((0.06 * clean) ** 2 + 5.0**2)
    y = 30.0 + clean + sd * rng.standard_normal(clean.shape)
    curve = Curve(e.curve.t, y, sd, "twin")
    o = driver.run_fit(prob.fc, curves=[curve])
    r = o.report
    assert r["converged"], r["reason"]
    for name, true in zip(("c2", "T_ign"), truth):
        assert abs(r["params"][name] - true) <= 2 * r["stderr"][name], (name, r["params"], r["stderr"])
    assert abs(r["params"]["T_ign"] - 730.0) < 5.0
    assert 0.5 < r["reduced_chi2"] < 1.6


def test_sharded_batches_over_two_host_devices(tmp_path):
    """map_batches on a 1-D mesh of 2 CPU devices (XLA_FLAGS set before JAX starts, in a subprocess)."""
    code = textwrap.dedent("""
        import json, numpy as np, jax, jax.numpy as jnp
        from diffsph.fit.sharding import map_batches, batch_mesh
        assert jax.device_count() == 2
        xs = np.linspace(0.0, 1.0, 37)[:, None] * np.ones((1, 3))
        seen = []
        f = lambda x, a: (jnp.sum(jnp.sin(x) * a), x * 2.0)
        out = map_batches(f, xs, jnp.arange(3.0), batch_size=8)
        ref = np.sum(np.sin(xs) * np.arange(3.0), axis=1)
        print(json.dumps(dict(err=float(np.max(np.abs(out[0] - ref))), n=int(out[0].shape[0]),
                              devices=int(batch_mesh().devices.size))))
    """)
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout.strip().splitlines()[-1])
    assert r["devices"] == 2 and r["n"] == 37 and r["err"] < 1e-12
