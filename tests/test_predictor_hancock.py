"""The MUSCL-Hancock predictor of the Riemann-solver gas (``numerics.predictor = "hancock"``).

Invariants: the scheme is stable at a measured Courant number near 1 where the lagged-rate predictor
blows up (the reason it exists), its density error at that step is no larger than the lagged scheme's at
its own stable step, it converges on Sod, it keeps total energy to round-off (the pair-force structure
is untouched: only the pair states move) with and without a particle phase, the two-phase coupling
still meets the dusty-wave solution at second order, forward mode through it equals central
differences, and it refuses the artificial-viscosity scheme (which has no pair states) with one line.
Coarse (225-450 particles) so that each case compiles in seconds.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffsph.base.errors import ConfigError
from diffsph.core import integrator
from diffsph.core.diagnostics import gas_fields
from diffsph.host import api
from diffsph.scenes import build
from diffsph.scenes import load as config

HANCOCK = ('numerics.predictor="hancock"',)
# the a-priori fixed step at cfl 2.0 measures a Courant number of 0.91 on Sod (0.82-0.93 on the strong tube)
FIXED_LARGE = ('numerics.dt_mode="fixed"', "numerics.cfl=2.0", "numerics.cfl_limit=1.2")
ADAPTIVE_09 = ('numerics.dt_mode="adaptive"', "numerics.cfl=0.9", "numerics.cfl_limit=1.2")


def _run(*ov, scene="sod"):
    return api.run(config.load_scene(scene, list(ov)), check=False)


def test_hancock_is_stable_at_courant_09_where_the_lagged_predictor_blows_up(x64):
    lagged = _run("numerics.particles=450", 'numerics.predictor="lagged"', *FIXED_LARGE)
    assert not lagged.summary["finite"]  # measured: non-finite within 30 steps
    han = _run("numerics.particles=450", *HANCOCK, *FIXED_LARGE)
    s = han.summary
    assert s["finite"], s["error"]
    assert 0.8 <= s["cfl_max"] <= 1.0, s["cfl_max"]  # measured 0.908
    # the lagged scheme at its own default step (cfl 0.3: a measured Courant number of 0.12, 2120 steps)
    ref = _run("numerics.particles=450", 'numerics.predictor="lagged"', 'numerics.dt_mode="fixed"', "numerics.cfl=0.3")
    assert ref.summary["finite"]
    assert s["steps"] * 5 < ref.summary["steps"]  # 320 against 2120
    # density L1 no worse with 6.6x fewer steps: measured 1.116e-3 against 1.321e-3
    assert s["l1_density"] <= ref.summary["l1_density"], (s["l1_density"], ref.summary["l1_density"])


def test_hancock_adaptive_holds_courant_band_and_converges_on_sod(x64):
    errs = []
    for n in (225, 450, 900):
        s = _run(f"numerics.particles={n}", *HANCOCK, *ADAPTIVE_09).summary
        assert s["finite"], s["error"]
        # the band [cfl_low, 1] x cfl (cfl_min was 0.78-0.81 x cfl before a step measured below cfl_low x cfl
        # was redone with the step from its own rate)
        assert 0.8 * 0.9 <= s["cfl_min"] and s["cfl_max"] <= 0.9 * (1 + 1e-12), (s["cfl_min"], s["cfl_max"])
        errs.append(s["l1_density"])
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] <= 5.5e-4, errs  # measured 5.1e-4 at 900 (PyClaw Roe/MC at 900 cells: 5.55e-4)
    assert min(orders) >= 0.9, orders  # first order at the discontinuities


@pytest.mark.parametrize("limiter", ["vanleer", "mc"])
def test_hancock_conserves_energy_to_round_off(x64, limiter):
    res = _run("numerics.particles=225", *HANCOCK, *ADAPTIVE_09, f'numerics.limiter="{limiter}"', scene="strong")
    assert res.summary["finite"], res.summary["error"]
    e = np.asarray(res.records["energy"])
    assert np.max(np.abs(e / e[0] - 1.0)) <= 1e-13
    m = np.asarray(res.records["mass"])
    assert np.max(np.abs(m / m[0] - 1.0)) <= 1e-14


def test_forward_mode_through_hancock_equals_central_differences(x64):
    """d/da of sum p^2 (particles, records) of a fixed-step Hancock Sod run whose left internal energy is
    scaled by ``a``: jax.jacfwd against central differences (best of several steps: the limiter's kinks)."""
    cfg = config.load_scene("sod", ["numerics.particles=225", "run.t_end=0.1", *HANCOCK, *FIXED_LARGE])
    setup = build(cfg)
    model = setup.model
    s0 = integrator.start(setup.state, None, model)[0]
    left = np.asarray(setup.state.gas.x) < cfg["domain"]["x_membrane"]

    def f(a):
        g = s0.gas._replace(u=jnp.where(left, a * s0.gas.u, s0.gas.u))
        recs, _ = integrator.window(s0._replace(gas=g), None, model, lambda s: gas_fields(s, model)[0]["p"],
                                    model.n_sub, model.n_rec * model.n_snap, remat="none")
        return jnp.sum(recs ** 2)

    fj = jax.jit(f)
    d = float(jax.jit(jax.jacfwd(f))(1.0))
    rel = [abs(d - (float(fj(1 + h)) - float(fj(1 - h))) / (2 * h)) / abs(d) for h in (1e-4, 1e-6, 1e-7)]
    assert abs(d) > 0
    assert min(rel) <= 1e-4, rel


def test_hancock_refuses_the_av_scheme(x64):
    with pytest.raises(ConfigError, match="needs numerics.scheme = 'gsph'"):
        build(config.load_scene("sod", [*HANCOCK, 'numerics.scheme="av"']))


def test_hancock_two_phase_closed_tube_conserves_mass_and_energy(x64):
    """closed_cloud (every coupling term on) at a measured Courant number up to 0.9: the phases still
    couple at the lagged mid-point state, the gas pair states come from Hancock."""
    r = api.run(config.load_scene("closed_cloud", [*HANCOCK, *ADAPTIVE_09, 'cloud.thermo="constant"']), check=False)
    s = r.summary
    assert s["finite"], s["error"]
    assert s["cfl_max"] <= 0.9 * (1 + 1e-12)
    M, E = np.asarray(r.records["mass"]), np.asarray(r.records["energy"])
    assert np.max(np.abs(M - M[0])) / M[0] < 1e-14
    assert np.max(np.abs(E - E[0])) / E[0] < 1e-12
    assert s["max_particle_temperature_K"] > 350.0  # the coupling did work


def test_hancock_dustywave_matches_exact_at_second_order(x64):
    """The face states move with the exchange's own rates too (``Memory.sa``/``su``): without them the
    coupling was first order (dust velocity L1 2.6e-3 / 1.0e-3 / 5.4e-4 at 32 / 64 / 128 particles);
    with them measured 2.1e-3 / 5.1e-4 / 1.3e-4, below the lagged predictor's 2.7e-3 / 6.6e-4 / 1.9e-4."""
    l1 = {}
    for n in (32, 64):
        s = api.run(config.load_scene("dustywave", [f"numerics.particles={n}", *HANCOCK])).summary
        assert s["finite"] and s["energy_rel_error"] < 1e-12 and s["mass_rel_error"] < 1e-14
        l1[n] = s["dustywave"]
    e = l1[64]
    for phase in ("gas", "dust"):
        # the lagged predictor's thresholds (tests/test_twophase_dustywave.py)
        assert abs(e[f"{phase}_amplitude_error"]) < 0.01, e
        assert abs(e[f"{phase}_phase_error_rad"]) < 0.03, e
        assert e[f"{phase}_velocity_l1"] < 0.015, e
        order = np.log2(l1[32][f"{phase}_velocity_l1"] / e[f"{phase}_velocity_l1"])
        assert order > 1.8, (phase, order)  # measured 2.1 (gas), 2.05 (dust)
    assert e["dust_velocity_l1"] < 6.0e-4 and e["gas_velocity_l1"] < 4.5e-3, e  # lagged: 6.6e-4, 5.6e-3
