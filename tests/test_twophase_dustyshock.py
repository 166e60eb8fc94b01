"""DUSTYSHOCK: the steady two-fluid shock (constant drag, isothermal limit) against exact.dustyshock,
its velocity L1 errors falling with resolution; and far behind a dusty shock in air with 2 um
aluminium, the relaxed state against the mixture jump of exact.mixture (docs/two_phase.md)."""
import math

import pytest

from diffsph.host.api import run
from diffsph.scenes.load import load_scene
from diffsph.exact.riemann import star_state

RUNS = {}


def _shock(dx):
    if dx not in RUNS:
        RUNS[dx] = run(load_scene("dustyshock", [f"numerics.dx={dx}"])).summary
    return RUNS[dx]


@pytest.mark.slow  # thorough tier: benchmarks/thorough_tests.py (the README's command leaves it out for time)
def test_dustyshock_velocity_profile_l1_falls_with_resolution():
    coarse, fine = _shock(0.4), _shock(0.2)
    for s in (coarse, fine):
        assert s["finite"] and s["mass_rel_error"] < 1e-14 and s["energy_rel_error"] < 1e-12
    c, f = coarse["dustyshock"], fine["dustyshock"]
    # measured (time-averaged over 4 snapshots to t = 8): gas 3.85e-3 -> 2.56e-3, dust 1.24e-3 -> 0.96e-3
    assert f["gas_velocity_l1"] < 0.75 * c["gas_velocity_l1"], (c, f)
    assert f["dust_velocity_l1"] < 0.85 * c["dust_velocity_l1"], (c, f)
    assert f["gas_velocity_l1"] < 4e-3 and f["dust_velocity_l1"] < 1.5e-3, f
    # the shock runs upstream at v_f = 0.25 (wall frame): the half-jump crossing sits ~0.2 dx upstream
    assert abs(f["shock_x"] - f["shock_x_exact"]) < 0.5 * 0.2, f


@pytest.mark.slow
def test_dustyshock_l1_order_to_dx_0p1():
    l1 = {dx: _shock(dx)["dustyshock"] for dx in (0.4, 0.2, 0.1)}
    for phase in ("gas", "dust"):
        e = [l1[dx][f"{phase}_velocity_l1"] for dx in (0.4, 0.2, 0.1)]
        orders = [math.log2(e[0] / e[1]), math.log2(e[1] / e[2])]
        print("dustyshock", phase, "velocity L1", e, "orders", orders)
        assert e[2] < e[1] < e[0]
        assert orders[1] > 0.4


def test_relaxed_state_far_behind_a_dusty_shock_matches_the_mixture_jump():
    s = run(load_scene("dustyshock_relaxed")).summary
    assert s["finite"] and s["mass_rel_error"] < 1e-14 and s["energy_rel_error"] < 1e-12
    r = s["dustyshock_relaxed"]
    for k in ("p", "T_gas", "T_dust", "rho_g"):
        assert abs(r["rel_error"][k]) < 0.01, r
    assert abs(r["numerical"]["v_gas"]) < 0.5 and abs(r["numerical"]["v_dust"]) < 0.5, r
    # the relaxed state is not the gas-only reflection (p 3.07e5 Pa, T 428 K): the check discriminates
    frozen = star_state((1.19, 300.0, 1.03e5), (1.19, -300.0, 1.03e5), 1.4)
    assert r["numerical"]["p"] > 1.15 * frozen.p_star
