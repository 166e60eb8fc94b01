"""Gradients of the final burnt mass with respect to the burn parameters, through the whole
differentiable run (``diffsph.core.integrator.simulate``), against central finite differences.

Scene: a closed 50 mm box of air at 1100 K / 2.4 MPa with a cloud of 10 um aluminium starting at
600 K. The particles heat through T_ign = 800 K (smooth switch, width 10 K) after about 0.1 ms and
burn part of their mass by t_end = 0.3 ms, so the burnt mass depends smoothly on T_ign and on the
burn-time parameters (K for K&V; c2 and E_a2 for O&H).

Finite-difference steps: the gas uses first-order Riemann-solver SPH (``second_order = false``).
The MUSCL limiter of the default scheme makes the burnt mass only piecewise smooth in the
parameters: the burning feeds back on the gas through the mass merge. An FD pair that straddles a
limiter kink then errs by up to ~1e-2 at dT_ign = 0.1 K. First order is smooth, and the central
differences converge as h^2: at dT_ign = 0.1 K the error is 4e-4, at 0.01 K it is 3e-6. The steps
are 0.01 K for T_ign (1e-3 of the switch width) and 1e-4 relative for K, c2 and E_a2. The
truncation error is then 1e-6 to 1e-7, and the round-off (1e-16 f/h) is below 1e-10, both far
inside the 1e-3 tolerance.

Both tests compile a forward and a reverse-mode run (about 30-60 s on two cores): marked slow.
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffsph  # noqa: F401  (enables float64)
from diffsph.scenes import load as config
from diffsph.core import integrator
from diffsph.scenes import build

pytestmark = pytest.mark.slow

FD_STEP = {"K": 1e-4, "c2": 1e-4, "Ea2": 1e-4}  # relative
FD_STEP_T = 0.01  # K, absolute


def heating_box(model, **burn):
    # scene burn_box with 10 um particles starting at 600 K, at rest, heated through T_ign = 800 K
    # thermo = "constant" (c_d = 900): the heating the K and c2 values below were chosen for; the burn gradients
    # do not depend on the particle thermophysics (tests/test_physics_thermo.py checks those through melting)
    over = ["cloud.thermo=\"constant\"", "cloud.diameter=10e-6", "cloud.T0=600.0", "cloud.u0=0.0", f'burn.model="{model}"', "burn.T_ign=800.0",
            "burn.width=10.0", "run.t_end=3e-4", "run.n_snapshots=1", "run.records_per_snapshot=2",
            "numerics.second_order=false"] + [f"burn.{k}={v!r}" for k, v in burn.items()]
    cfg = config.load_scene("burn_box", over)
    su = build(cfg)

    def burnt(params):
        final, _, _, _ = integrator.simulate(su.state, params, su.model)
        return 1.0 - jnp.sum(final.dust.m) / jnp.sum(su.state.dust.m)

    return su, jax.jit(burnt), jax.jit(jax.value_and_grad(burnt))


def _with(p, **kw):
    return p._replace(**{k: jnp.asarray(v, p.K.dtype) for k, v in kw.items()})


def _check_fd(su, f, vg, names):
    p = su.params
    val, g = vg(p)
    assert 0.1 < float(val) < 0.9  # partly burnt: neither saturated nor idle
    for name in names:
        x = float(getattr(p, name))
        h = FD_STEP_T if name == "T_ign" else FD_STEP[name] * abs(x)
        fd = (float(f(_with(p, **{name: x + h}))) - float(f(_with(p, **{name: x - h})))) / (2 * h)
        ad = float(getattr(g, name))
        assert ad != 0.0, name
        assert abs(ad - fd) <= 1e-3 * abs(fd), (name, ad, fd)
    return g


def _finite_grads(vg, p):
    val, g = vg(p)
    assert np.isfinite(float(val))
    for name, v in zip(g._fields, g):
        assert np.isfinite(float(v)), name
    return float(val), g


def test_kv_gradients_match_finite_differences_and_survive_burnout():
    su, f, vg = heating_box("kv", K=2.0e7)  # tau_b1 = K d0^2 = 2 ms at 10 um
    _check_fd(su, f, vg, ["K", "T_ign"])
    # burnt out within a few steps (tau_b1 = 1e-7 s) once ignited: every gradient finite
    val, _ = _finite_grads(vg, _with(su.params, K=1.0e3))
    assert val == 1.0
    # a T_ign never reached, and a cloud hotter than T_ign from the start that burns out
    val, g = _finite_grads(vg, _with(su.params, T_ign=5000.0))
    assert val < 1e-12
    val, _ = _finite_grads(vg, _with(su.params, T_ign=300.0, K=1.0e3))
    assert val == 1.0


def test_oh_gradients_match_finite_differences_and_survive_burnout():
    su, f, vg = heating_box("oh")  # Table 3 (ms, kJ/mol) reading: tau_b2(900 K) ~ 1 ms
    _check_fd(su, f, vg, ["c2", "Ea2", "T_ign"])
    # O&H decays exponentially: the mass underflows through tiny diameters, gradients stay finite
    val, _ = _finite_grads(vg, _with(su.params, c2=1e-10))
    assert val > 1.0 - 1e-12
