"""The adaptive time step (``numerics.dt_mode = "adaptive"``, :mod:`diffsph.core.integrator`).

Invariants: every accepted step's measured Courant number lies in [0.8, 1] x cfl (the step aims at
dt_aim x cfl from the last step's signal rate and is redone above cfl), the run lands on t_end exactly,
energy still holds to round-off whatever the step sequence, a replay of the recorded step schedule is the
adaptive run it recorded (to round-off), and reverse mode through a replay equals central differences.
Coarse (225 particles) so that each case compiles in seconds.
"""
from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffsph.core import integrator
from diffsph.core.diagnostics import gas_fields
from diffsph.host import api
from diffsph.scenes import build
from diffsph.scenes import load as config

# the adaptive settings (not the default: schema note of numerics.dt_mode)
ADAPTIVE = ('numerics.dt_mode="adaptive"', "numerics.cfl=0.5", "numerics.cfl_limit=0.75")
SOD = ("numerics.particles=225", "run.t_end=0.2") + ADAPTIVE


@pytest.fixture(scope="module")
def logged(x64):
    cfg = config.load_scene("sod", list(SOD))
    assert cfg["numerics"]["dt_mode"] == "adaptive"
    return cfg, api.run(cfg, check=False, log_steps=True)


def test_adaptive_courant_number_stays_in_band_and_run_lands_on_t_end(logged):
    cfg, res = logged
    s, cfl = res.summary, cfg["numerics"]["cfl"]
    assert s["finite"], s["error"]
    assert s["t_end_s"] == cfg["run"]["t_end"]  # landed exactly, not one step past
    assert s["cfl_max"] <= cfl * (1 + 1e-12), s["cfl_max"]
    assert s["cfl_min"] >= 0.8 * cfl, s["cfl_min"]
    # the step log is the run's steps: they sum to t_end
    assert res.steps.size == s["steps"]
    assert [g for g, _ in res.step_log] == sorted(g for g, _ in res.step_log)
    assert abs(float(np.sum(res.steps)) - cfg["run"]["t_end"]) <= 1e-14


def test_adaptive_run_conserves_energy_to_round_off(logged):
    _, res = logged
    e = res.records["energy"]
    assert np.max(np.abs(e / e[0] - 1.0)) <= 1e-13


def test_replayed_schedule_is_the_adaptive_run(logged):
    """The same steps again (``api.run(steps=step_log)``, bounded scans): every record and snapshot equals
    the adaptive run's to round-off, and the step count and final time agree."""
    cfg, res = logged
    rep = api.run(cfg, check=False, steps=res.step_log)
    assert int(rep.final.step) == int(res.final.step)
    assert float(rep.final.t) == float(res.final.t)
    # round-off: the same arithmetic compiled in a different program (a bounded scan with a checkpoint
    # instead of a while_loop with a redo cond) may differ in the last bits; not shock_x, an argmax whose
    # near-ties such a difference can flip
    for k in ("mass", "energy", "contact_x"):
        a, b = np.asarray(res.records[k]), np.asarray(rep.records[k])
        np.testing.assert_allclose(b, a, rtol=1e-11, atol=0, err_msg=k)
    for k in ("x", "rho", "v", "p"):
        a, b = np.asarray(res.snapshots[k]), np.asarray(rep.snapshots[k])
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-11 * np.max(np.abs(a)), err_msg=k)


def test_reverse_mode_through_a_replay_equals_central_differences(logged):
    """d/da of a pressure functional (sum of p^2 over particles and records) of the run whose left-state internal energy is scaled by
    ``a``, the step schedule held (:func:`diffsph.core.integrator.replay`): jax.grad = central FD."""
    cfg, res = logged
    setup = build(cfg)
    model = setup.model
    s0 = integrator.start(setup.state, None, model)[0]
    left = np.asarray(setup.state.gas.x) < cfg["domain"]["x_membrane"]
    n_rec = model.n_rec * model.n_snap
    t = np.concatenate([[0.0], np.cumsum(res.steps)])
    k = np.searchsorted(t, np.arange(1, n_rec + 1) * model.t_rec, side="left")
    bound = int(np.max(np.diff(np.concatenate([[0], k]))))
    dts = jnp.asarray(res.steps)
    rec_fn = partial(lambda s, model: dict(p=gas_fields(s, model)[0]["p"]), model=model)

    def f(a):
        g = s0.gas._replace(u=jnp.where(left, a * s0.gas.u, s0.gas.u))
        _, recs = integrator.replay(s0._replace(gas=g), None, model, rec_fn, 0, n_rec, dts, bound)
        return jnp.sum(recs["p"] ** 2)

    a0 = 1.0
    g = float(jax.jit(jax.grad(f))(a0))
    g_fwd = float(jax.jit(jax.jacfwd(f))(a0))
    fj = jax.jit(f)
    # the run is piecewise smooth (slope limiters, the Riemann solver's branches): central differences over
    # a step that straddles a kink miss the local slope, so the best of several steps counts
    # (as in tests/test_fit_modes.py); measured 2e-3, 2e-4, 8e-5, 1.6e-5 at h = 1e-4, 1e-6, 1e-7, 1e-8
    rel = []
    for h in (1e-4, 1e-6, 1e-7, 1e-8):
        fd = (float(fj(a0 + h)) - float(fj(a0 - h))) / (2 * h)
        rel.append(abs(g - fd) / abs(fd))
    print(f"grad {g:.12e}  jacfwd {g_fwd:.12e}  rel to FD at h = 1e-4 .. 1e-8: {rel}")
    assert abs(g) > 0
    assert abs(g - g_fwd) <= 1e-10 * abs(g)  # reverse = forward mode through the replay
    assert min(rel) <= 1e-4


def test_adaptive_step_estimate_is_from_above_and_within_a_few_times(logged):
    """``Setup.meta["steps_estimate"]`` (the progress bar's and the cost model's steps, from the a-priori
    signal-speed bound) bounds the steps the adaptive run takes, and not by orders of magnitude."""
    cfg, res = logged
    est = build(cfg).meta["steps_estimate"]
    steps = res.summary["steps"]
    print(f"estimated {est}, taken {steps}")
    assert steps <= est <= 4 * steps


def test_cfl_low_at_or_above_dt_aim_is_refused_with_one_line(x64):
    from diffsph.base.errors import ConfigError
    cfg = config.load_scene("sod", list(SOD) + ["numerics.cfl_low=0.95"])
    with pytest.raises(ConfigError, match="cfl_low"):
        build(cfg)


def test_redo_from_below_keeps_the_band_where_cfl_low_0_does_not(x64):
    """Hancock at cfl 0.9 on Sod: the signal rate falls by more than 1 - 0.8 / dt_aim within some steps
    (the shock-strength term of the impedance); without the redo from below (``cfl_low = 0``) those steps
    end below 0.8 x cfl (measured 0.784 x cfl at 900 particles), with it none does (0.801 x cfl, the same
    653 steps, density L1 0.03 % apart)."""
    base = ["numerics.particles=900", "run.t_end=0.2", 'numerics.predictor="hancock"', 'numerics.dt_mode="adaptive"',
            "numerics.cfl=0.9", "numerics.cfl_limit=1.2"]
    off = api.run(config.load_scene("sod", base + ["numerics.cfl_low=0"]), check=False).summary
    on = api.run(config.load_scene("sod", base), check=False).summary
    assert off["cfl_min"] < 0.8 * 0.9 <= on["cfl_min"], (off["cfl_min"], on["cfl_min"])
    assert on["cfl_max"] <= 0.9 * (1 + 1e-12)
    assert abs(on["l1_density"] / off["l1_density"] - 1.0) < 0.01, (on["l1_density"], off["l1_density"])
