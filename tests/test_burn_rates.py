"""Burn models (eqs. 9, 11-14), ignition switches/latch and Table 3 presets.

Expected values are hand calculations written as arithmetic on numbers.
"""

import math
import os
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

jax.config.update("jax_enable_x64", True)

try:  # allow running from a plain checkout without `pip install -e .`
    import diffsph  # noqa: F401
except ImportError:  # pragma: no cover
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "src"))

from diffsph import burn  # noqa: E402
from diffsph.burn import BurnSettings  # noqa: E402

R = 8.314462618
RK = 8314.462618
D0 = 40e-6
TH = 1e-3
RHO_M = 2700.0
P4 = burn.from_table3(4)


def rel(a, b):
    return abs(float(a) - b) / abs(b)


def finite(x):
    return bool(np.all(np.isfinite(np.asarray(x))))


# ---------------------------------------------------------------- presets
def test_table3_reading():
    p3 = burn.from_table3(3)
    assert rel(p3.K, 400.0e4) < 1e-15 and rel(p3.Ea1, 1.45e8) < 1e-15
    assert rel(P4.K, 22.0e4) < 1e-15 and rel(P4.Ea1, 1.28e8) < 1e-15
    assert rel(P4.c2, 0.0139e-3) < 1e-15 and rel(P4.Ea2, 30.85e3) < 1e-15
    assert burn.from_table3(6).T_ign == 800.0 and burn.from_table3(5).T_ign == 792.0
    s = burn.from_table3(4, oh_units="s_J")
    assert s.c2 == 0.0139 and s.Ea2 == 30.85
    assert burn.preset("test4") == P4 and burn.preset(4) == P4
    assert set(burn.PRESETS) == {"test3", "test4", "test5", "test6", "test7"}


# ---------------------------------------------------------------- burn times
def test_tau_kv_eq13():
    assert rel(burn.tau_kv(D0, burn.from_table3(3)), 400.0e4 * 40e-6**2) < 1e-12  # 6.4 ms
    assert rel(burn.tau_kv(D0, P4), 22.0e4 * 40e-6**2) < 1e-12  # 0.352 ms
    assert rel(burn.tau_kv(D0, burn.from_table3(6)), 2.35e4 * 40e-6**2) < 1e-12
    assert rel(burn.tau_kv(D0, P4, phi=0.21), 22.0e4 * 40e-6**2 * 0.21**-0.9) < 1e-12
    assert rel(burn.tau_kv(D0, burn.from_table3(3)), 6.4e-3) < 1e-12


def test_tau_oh_eq14_three_states():
    for T in (700.0, 937.1, 1200.0):
        hand = 0.0139e-3 * math.exp(30.85e3 / (8.314462618 * T))
        assert rel(burn.tau_oh(T, P4), hand) < 1e-12
    assert 0.72e-3 < float(burn.tau_oh(937.1, P4)) < 0.74e-3
    assert 2.7e-3 < float(burn.tau_oh(700.0, P4)) < 2.9e-3
    # literal (s, J/mol) reading: flat ~13.9 ms
    s = burn.from_table3(4, oh_units="s_J")
    assert rel(burn.tau_oh(937.1, s), 0.0139 * math.exp(30.85 / (8.314462618 * 937.1))) < 1e-12


# ---------------------------------------------------------------- J_diff, J_kin, J_tot
def test_j_diff_eq9_three_states():
    rho_hat = TH * RHO_M  # 2.7
    tau = 22.0e4 * 40e-6**2
    for Re in (0.0, 100.0, 3600.0):
        hand = 3 * 2.7 / tau * (1 + 0.276 * math.sqrt(Re))
        assert rel(burn.j_diff(rho_hat, TH, tau, Re), hand) < 1e-12
        lit = 3 * 1e-3 * 2.7 / tau * (1 + 0.276 * math.sqrt(Re))
        assert rel(burn.j_diff(rho_hat, TH, tau, Re, theta_factor="volume_fraction"), lit) < 1e-12


def test_j_kin_eq11_three_states():
    n_p = 6 * 1e-3 / (math.pi * 40e-6**3)
    assert rel(burn.number_density(TH, D0), n_p) < 1e-12
    for T in (718.0, 1000.0, 2000.0):
        hand = math.pi * 40e-6**2 * n_p * 3500.0 * math.exp(-1.28e8 / (8314.462618 * T))
        assert rel(burn.j_kin(D0, n_p, T, P4), hand) < 1e-12
    # = (6 theta / d) Z exp(): 150 * 3500 * exp(-15395/718)
    assert rel(burn.j_kin(D0, n_p, 718.0, P4), 150.0 * 3500.0 * math.exp(-1.28e8 / (8314.462618 * 718.0))) < 1e-10
    # kinetic burn time rho_hat/J is far longer than the diffusive one at 1000 K
    t_kin = 2.7 / float(burn.j_kin(D0, n_p, 1000.0, P4))
    t_diff = 2.7 / float(burn.j_diff(2.7, TH, burn.tau_oh(1000.0, P4), 0.0))
    assert t_kin > 1e4 * t_diff


def test_j_tot_limits_and_zeros():
    assert rel(burn.j_tot(1.0, 1e9), 1.0 * 1e9 / (1.0 + 1e9)) < 1e-15
    assert rel(burn.j_tot(1.0, 1e9), 1.0) < 1e-8  # J_kin << J_diff -> J_kin
    assert rel(burn.j_tot(1e9, 1.0), 1.0) < 1e-8  # J_diff << J_kin -> J_diff
    assert rel(burn.j_tot(3.0, 6.0), 1.0 / (1 / 3.0 + 1 / 6.0)) < 1e-15
    assert float(burn.j_tot(0.0, 5.0)) == 0.0 and float(burn.j_tot(5.0, 0.0)) == 0.0
    assert float(burn.j_tot(0.0, 0.0)) == 0.0
    for a, b in ((0.0, 0.0), (0.0, 5.0), (5.0, 0.0)):
        g = jax.grad(lambda x, y: burn.j_tot(x, y), argnums=(0, 1))(a, b)
        assert finite(g)
    gk, gd = jax.grad(burn.j_tot, argnums=(0, 1))(0.0, 5.0)
    assert rel(gk, 1.0) < 1e-15  # d/dJk [Jk Jd/(Jk+Jd)] at Jk = 0 = 1


# ---------------------------------------------------------------- per-particle rate
def test_particle_mass_rate_diffusive_hand():
    m0 = 1.0e-6
    Re = 100.0
    enh = 1 + 0.276 * 10.0
    # O&H at the local gas temperature
    s = BurnSettings(model="diff_oh")
    hand = -3 * 1.0e-6 * enh / (0.0139e-3 * math.exp(30.85e3 / (8.314462618 * 1000.0)))
    r = burn.particle_mass_rate(m0, m0, D0, RHO_M, 900.0, 1000.0, Re, TH, 1.0, P4, s)
    assert rel(r, hand) < 1e-12
    # O&H at a fixed T5
    sf = BurnSettings(model="diff_oh", oh_temperature="fixed", T_fixed=937.1)
    hand = -3 * 1.0e-6 * enh / (0.0139e-3 * math.exp(30.85e3 / (8.314462618 * 937.1)))
    assert rel(burn.particle_mass_rate(m0, m0, D0, RHO_M, 900.0, 1500.0, Re, TH, 1.0, P4, sf), hand) < 1e-12
    # K&V, d^2-law: at m = m0/8, d = d0/2, tau = K d0^2/4
    skv = BurnSettings(model="diff_kv")
    hand = -3 * (1.0e-6 / 8) * enh / (22.0e4 * 40e-6**2 / 4)
    r = burn.particle_mass_rate(m0 / 8, m0, D0, RHO_M, 900.0, 1000.0, Re, TH, 1.0, P4, skv)
    assert rel(r, hand) < 1e-12
    # K&V, fixed diameter
    skv0 = BurnSettings(model="diff_kv", shrink=False)
    hand = -3 * (1.0e-6 / 8) * enh / (22.0e4 * 40e-6**2)
    r = burn.particle_mass_rate(m0 / 8, m0, D0, RHO_M, 900.0, 1000.0, Re, TH, 1.0, P4, skv0)
    assert rel(r, hand) < 1e-12
    # not ignited -> 0
    assert float(burn.particle_mass_rate(m0, m0, D0, RHO_M, 700.0, 1000.0, Re, TH, 0.0, P4, s)) == 0.0
    # consistency with J_diff: dm/dt = -m J / rho_hat
    J = burn.j_diff(2.7, TH, burn.tau_oh(1000.0, P4), Re)
    assert rel(burn.particle_mass_rate(m0, m0, D0, RHO_M, 900.0, 1000.0, Re, TH, 1.0, P4, s), -1e-6 * float(J) / 2.7) < 1e-12


def test_particle_mass_rate_kinetic_and_total_hand():
    m0 = 1.0e-6
    T = 2000.0
    flux = 3500.0 * math.exp(-1.28e8 / (8314.462618 * 2000.0))
    sk = BurnSettings(model="kin")
    # at m = m0/8 -> d = 20 um: -m 6 Z e / (rho_m d)
    hand_k = -(1.0e-6 / 8) * 6 * flux / (2700.0 * 20e-6)
    assert rel(burn.particle_mass_rate(m0 / 8, m0, D0, RHO_M, T, T, 0.0, TH, 0.0, P4, sk), hand_k) < 1e-12
    # equals -m J_kin / rho_hat at full mass
    Jk = burn.j_kin(D0, burn.number_density(TH, D0), T, P4)
    assert rel(burn.particle_mass_rate(m0, m0, D0, RHO_M, T, T, 0.0, TH, 0.0, P4, sk), -1e-6 * float(Jk) / 2.7) < 1e-12
    # total = harmonic combination of kinetic and K&V diffusive magnitudes
    st = BurnSettings(model="tot", tot_tau="kv")
    rk = 1.0e-6 * 6 * flux / (2700.0 * 40e-6)
    rd = 3 * 1.0e-6 * (1 + 0.276 * 10.0) / (22.0e4 * 40e-6**2)
    r = burn.particle_mass_rate(m0, m0, D0, RHO_M, T, T, 100.0, TH, 1.0, P4, st)
    assert rel(r, -rk * rd / (rk + rd)) < 1e-12
    # below ignition the total model does not burn (J_diff = 0)
    assert float(burn.particle_mass_rate(m0, m0, D0, RHO_M, T, T, 100.0, TH, 0.0, P4, st)) == 0.0


@pytest.mark.parametrize("model", burn.BURN_MODELS)
def test_particle_mass_rate_grads_finite(model):
    settings = BurnSettings(model=model, smooth=True, width=5.0)
    m0 = 1e-6

    def f(m, T_d, Re, K, Ea1, T_ign):
        p = P4._replace(K=K, Ea1=Ea1, T_ign=T_ign)
        g = burn.update_latch(0.0, T_d, p.T_ign, settings.width, settings.latch, settings.smooth)
        return burn.particle_mass_rate(m, m0, D0, RHO_M, T_d, 1000.0, Re, TH, g, p, settings)

    args_list = [
        (m0, 800.0, 0.0, 22e4, 1.28e8, 718.0),  # Re = 0, above ignition
        (0.0, 800.0, 50.0, 22e4, 1.28e8, 718.0),  # zero mass
        (m0, 600.0, 50.0, 22e4, 1.28e8, 718.0),  # below ignition
        (m0, 718.0, 0.0, 22e4, 1.28e8, 718.0),  # at ignition
    ]
    grad = jax.jit(jax.grad(f, argnums=(0, 1, 2, 3, 4, 5)))
    for args in args_list:
        v = f(*args)
        g = grad(*args)
        assert finite(v) and finite(g), (model, args, g)
    # the smooth switch gives a nonzero T_ign sensitivity for diffusive models
    if model != "kin":
        assert float(grad(*args_list[3])[5]) != 0.0


def test_particle_mass_rate_jit_static_settings():
    f = jax.jit(burn.particle_mass_rate, static_argnames=("settings",))
    m = jnp.array([1e-6, 5e-7, 0.0])
    r = f(m, 1e-6, D0, RHO_M, 900.0, 1000.0, 10.0, TH, 1.0, P4, settings=BurnSettings(model="diff_kv"))
    assert r.shape == (3,) and finite(r) and float(r[2]) == 0.0 and bool(jnp.all(r <= 0))


def test_specific_rate_and_zero_mass():
    s = BurnSettings(model="diff_oh")
    lam = burn.specific_burn_rate(1e-6, 1e-6, D0, RHO_M, 900.0, 1000.0, 0.0, TH, 1.0, P4, s)
    assert rel(lam, 3.0 / (0.0139e-3 * math.exp(30.85e3 / (8.314462618 * 1000.0)))) < 1e-12
    assert float(burn.specific_burn_rate(0.0, 1e-6, D0, RHO_M, 900.0, 1000.0, 0.0, TH, 1.0, P4, s)) == 0.0
    assert float(burn.particle_diameter(1e-6 / 27, 1e-6, D0)) == pytest.approx(40e-6 / 3, rel=1e-12)
    assert finite(jax.grad(burn.particle_diameter)(0.0, 1e-6, D0))


# ---------------------------------------------------------------- ignition
def test_sharp_and_smooth_switch():
    assert float(burn.sharp_switch(719.0, 718.0)) == 1.0
    assert float(burn.sharp_switch(718.0, 718.0)) == 0.0  # strict T > T_ign as eq. (9)
    assert float(burn.smooth_switch(718.0, 718.0, 10.0)) == 0.5
    assert rel(burn.smooth_switch(728.0, 718.0, 10.0), 1 / (1 + math.exp(-1.0))) < 1e-12
    # w -> 0 tends to the sharp switch away from T_ign
    T = jnp.array([600.0, 717.0, 717.9, 718.1, 719.0, 900.0])
    sharp = burn.sharp_switch(T, 718.0)
    errs = [float(jnp.max(jnp.abs(burn.smooth_switch(T, 718.0, w) - sharp))) for w in (1.0, 0.1, 0.01)]
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-4
    # w = 0 is exactly sharp, with finite gradients
    assert bool(jnp.all(burn.smooth_switch(T, 718.0, 0.0) == sharp))
    g = jax.grad(lambda w: burn.smooth_switch(718.5, 718.0, w))(0.0)
    assert finite(g)
    gT = jax.grad(lambda Ti: burn.smooth_switch(720.0, Ti, 5.0))(718.0)
    assert finite(gT) and float(gT) < 0


def test_latch():
    temps = [600.0, 750.0, 650.0, 600.0]  # heats past 718 K, then cools
    g_l, g_u = 0.0, 0.0
    hist_l, hist_u = [], []
    for T in temps:
        g_l = burn.update_latch(g_l, T, 718.0, latch=True)
        g_u = burn.update_latch(g_u, T, 718.0, latch=False)
        hist_l.append(float(g_l))
        hist_u.append(float(g_u))
    assert hist_l == [0.0, 1.0, 1.0, 1.0]
    assert hist_u == [0.0, 1.0, 0.0, 0.0]
    # smooth + latch is monotone and differentiable
    g = 0.0
    prev = -1.0
    for T in (700.0, 720.0, 710.0, 730.0, 690.0):
        g = burn.update_latch(g, T, 718.0, 5.0, latch=True, smooth=True)
        assert float(g) >= prev
        prev = float(g)
    assert rel(prev, 1 / (1 + math.exp(-(730.0 - 718.0) / 5.0))) < 1e-12
    gr = jax.grad(lambda Ti: burn.update_latch(0.2, 720.0, Ti, 5.0, True, True))(718.0)
    assert finite(gr)


# ---------------------------------------------------------------- Fig. 1
def test_burn_rate_profiles():
    T = jnp.array([600.0, 718.0, 937.1, 2000.0])
    prof = burn.burn_rate_profiles(T, P4)
    for k in ("J_diff_kv", "J_diff_oh", "J_kin", "J_tot", "Re"):
        assert prof[k].shape == (4,) and finite(prof[k])
    # gas state: rho = p5/(R T) with p5 = 2.4566 MPa
    assert rel(prof["rho_g"][2], 2.4566e6 / (287.0550227690948 * 937.1)) < 1e-12
    # J_tot below both, and ~ J_kin because J_kin << J_diff here
    assert bool(jnp.all(prof["J_tot"] <= jnp.minimum(prof["J_kin"], prof["J_diff_kv"])))
    assert bool(jnp.all(jnp.abs(prof["J_tot"] / prof["J_kin"] - 1) < 1e-2))
    # K&V at 718 K: 3*2.7/0.352e-3 * (1 + 0.276 sqrt(Re))
    Re = float(prof["Re"][1])
    assert rel(prof["J_diff_kv"][1], 3 * 2.7 / 0.352e-3 * (1 + 0.276 * math.sqrt(Re))) < 1e-12
    gated = burn.burn_rate_profiles(T, P4, gate=True)
    assert float(gated["J_diff_kv"][0]) == 0.0 and float(gated["J_tot"][0]) == 0.0


def test_eq14_at_T5_uses_the_ideal_reflected_shock_temperature_of_the_scene():
    """burn.oh_temperature = "T5" (the default): tau_b2 = c2 exp(E_a2/(R T_5)) with T_5 of the ideal shock
    tube of the scene's Table 2 states, whatever the gas temperature at the parcel; checked against a hand
    calculation of the shock-tube relations (Anderson, Modern Compressible Flow, eqs. 7.94 and 7.23)."""
    import math

    from scipy.optimize import brentq

    from diffsph.scenes.cloud import burn_params, burn_settings
    from diffsph.scenes.load import load_scene

    cfg = load_scene("exp6_burn")
    bs, params = burn_settings(cfg), burn_params(cfg, jnp.float64)
    assert bs.oh_temperature == "T5"
    g, R = 1.4, 287.05
    p4, rho4, p1, rho1 = 9.898e6, 127.7, 103000.0, 1.19
    a1, a4 = math.sqrt(g * p1 / rho1), math.sqrt(g * p4 / rho4)
    # p4/p1 = p2/p1 [1 - (g-1)(a1/a4)(p2/p1 - 1)/sqrt(2g(2g + (g+1)(p2/p1 - 1)))]^(-2g/(g-1))
    f = lambda y: y * (1 - (g - 1) * (a1 / a4) * (y - 1) / math.sqrt(2 * g * (2 * g + (g + 1) * (y - 1)))) ** (
        -2 * g / (g - 1)) - p4 / p1  # noqa: E731
    y = brentq(f, 1.0001, 10.0)
    Ms = math.sqrt((g + 1) / (2 * g) * (y - 1) + 1)
    T1 = p1 / (rho1 * R)
    T5 = T1 * (2 * (g - 1) * Ms**2 + (3 - g)) * ((3 * g - 1) * Ms**2 - 2 * (g - 1)) / ((g + 1) ** 2 * Ms**2)
    assert bs.T_fixed == pytest.approx(T5, rel=1e-9)  # 927.7 K (Ms = 2.295; the paper's M_exp = 2.31 gives 937.1 K)
    tau = 0.0139e-3 * math.exp(30.85e3 / (8.314462618 * T5))  # Table 3 test 4, c2 [ms], E_a2 [kJ/mol]
    k = bs.specific_rate(1.0, 1.0, 40e-6, 2700.0, 800.0, jnp.asarray([600.0, 1400.0]), 0.0, 1e-3, 1.0, params)
    assert np.allclose(np.asarray(k), 3.0 / tau, rtol=1e-12, atol=0)
    # the local form stays available: it follows the gas at the parcel
    bl = burn_settings(load_scene("exp6_burn", ['burn.oh_temperature="gas_local"']))
    kl = np.asarray(bl.specific_rate(1.0, 1.0, 40e-6, 2700.0, 800.0, jnp.asarray([600.0, 1400.0]), 0.0, 1e-3, 1.0,
                                     params))
    assert kl[1] > 3.0 / tau > kl[0]
