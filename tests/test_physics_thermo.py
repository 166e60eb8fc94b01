"""Particle thermophysics (physics/thermo.py): aluminium's c_p(T) and enthalpy against tabulated
values, the inversion T(e), the melting plateau, and derivatives through it."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffsph  # noqa: F401  (float64)
from diffsph.physics import thermo as th
from diffsph.physics.laws import ParcelLaws

M = th.M_AL


# Incropera & DeWitt, Fundamentals of Heat and Mass Transfer, Table A.1 (pure aluminium) [J/(kg K)]
INCROPERA_CP = {300.0: 903.0, 400.0: 949.0, 600.0: 1033.0, 800.0: 1146.0}
# NIST-JANAF (Chase 1998), Al(cr): H(T) - H(298.15 K) [kJ/mol]
JANAF_DH = {400.0: 2.553, 500.0: 5.186, 600.0: 7.921}


def test_solid_heat_capacity_matches_tabulated_aluminium():
    for T, cp in INCROPERA_CP.items():
        got = float(th.aluminium_heat_capacity(T))
        assert abs(got / cp - 1) < 0.012, (T, got, cp)  # measured: 0.5 %, 0.7 %, 0.07 %, 1.2 %
    # the liquid: JANAF c_p = 31.751 J/(mol K), constant
    for T in (1000.0, 1500.0, 2500.0):
        assert abs(float(th.aluminium_heat_capacity(T)) * M - 31.751) < 1e-3


def test_enthalpy_matches_janaf_and_the_latent_heat_of_fusion():
    e298 = float(th.aluminium_energy(th.T_REF))
    assert abs(e298 * M - th.H298_MINUS_H0) < 1e-9 * th.H298_MINUS_H0  # energy zero: the crystal at 0 K
    for T, dh in JANAF_DH.items():
        assert abs((float(th.aluminium_energy(T)) - e298) * M / 1e3 - dh) < 2e-3, T
    # JANAF: Delta_fus H = 10.711 kJ/mol at 933.473 K
    assert abs(float(th.latent_heat()) * M - 10.711e3) < 5.0
    assert float(th.aluminium_energy(0.0)) == 0.0


def test_inversion_recovers_temperature_and_energy_to_round_off():
    T = jnp.concatenate([jnp.linspace(5.0, 3000.0, 60001), jnp.array([th.T_REF, th.T_MELT - 1, th.T_MELT, th.T_MELT + 1])])
    e = th.aluminium_energy(T)
    T_back = th.aluminium_temperature(e)
    assert float(jnp.max(jnp.abs(T_back - T))) < 1e-9
    e_back = th.aluminium_energy(T_back)
    off = jnp.abs(T - th.T_MELT) > 1.0  # on the plateau T's float64 resolution limits e to c ulp(T)
    rel = jnp.abs(e_back - e) / e
    assert float(jnp.max(jnp.where(off, rel, 0.0))) < 4e-16 * 4
    assert float(jnp.max(rel)) < 1e-13


def test_melting_plateau_absorbs_exactly_the_latent_heat():
    w = 2.0
    T1, T2 = th.T_MELT - w / 2, th.T_MELT + w / 2
    e1, e2 = float(th.aluminium_energy(T1, w)), float(th.aluminium_energy(T2, w))
    # a parcel held in the plateau takes L plus the sensible heat of its width
    sensible = 0.5 * w * (float(th.aluminium_heat_capacity(T1 - 1e-6, w)) + float(th.aluminium_heat_capacity(T2 + 1e-6, w)))
    assert abs((e2 - e1) - (float(th.latent_heat()) + sensible)) < 1e-3 * sensible
    # heat added in the plateau moves T linearly between its ends: half the jump lands at T_m
    assert abs(float(th.aluminium_temperature(0.5 * (e1 + e2), w)) - th.T_MELT) < 1e-9
    # and c = (e2 - e1)/w there: L/w within the sensible share
    assert abs(float(th.aluminium_heat_capacity(th.T_MELT, w)) - (e2 - e1) / w) < 1e-6
    # adding the latent heat to a parcel at T1 through ParcelLaws.add_heat ends at T2
    laws = ParcelLaws("ingebo", 0.0, "knudsen_katz", "chapman_enskog", 0.72, True, 0.9, False, "harris_crighton",
                      10.0, 10.0, False, 0.55, thermo="aluminium", melt_width=w)
    assert abs(float(laws.add_heat(jnp.asarray(T1), e2 - e1)) - T2) < 1e-9


@pytest.mark.parametrize("T", [700.0, th.T_MELT - 0.6, th.T_MELT, th.T_MELT + 0.3, 1500.0])
def test_gradients_through_melting_are_finite_and_match_finite_differences(T):
    e0 = float(th.aluminium_energy(T))
    for f, x0, h in ((th.aluminium_temperature, e0, 50.0), (th.aluminium_energy, T, 1e-5)):
        g = float(jax.grad(f)(x0))
        jf = float(jax.jacfwd(f)(x0))
        fd = (float(f(x0 + h)) - float(f(x0 - h))) / (2 * h)
        assert np.isfinite(g) and g > 0
        assert abs(g - fd) < 1e-6 * abs(fd) and abs(jf - g) < 1e-14 * abs(g)


def test_constant_law_is_c_d_times_T():
    laws = ParcelLaws("ingebo", 0.0, "knudsen_katz", "chapman_enskog", 0.72, True, 0.9, False, "harris_crighton",
                      10.0, 10.0, False, 0.55, thermo="constant", c_d=900.0)
    T = jnp.asarray([300.0, 1200.0])
    assert np.allclose(laws.enthalpy(T), 900.0 * T, rtol=0, atol=0)
    assert np.allclose(laws.temperature(900.0 * T), T, rtol=1e-15)
    assert float(laws.add_heat(jnp.asarray(300.0), 9000.0)) == 310.0


@pytest.mark.slow  # thorough tier: benchmarks/thorough_tests.py (the README's command leaves it out for time)
def test_gradient_through_a_run_that_melts_the_particles_matches_finite_differences():
    """d(final mean T_d)/d(initial T_d) through a whole run (integrator.simulate, forward and reverse mode)
    in which 5 um parcels at 925 K heat in 1100 K gas into the melting plateau, where they end half molten:
    finite, and equal to central differences."""
    from diffsph.core import integrator
    from diffsph.scenes import build
    from diffsph.scenes.load import load_scene

    su = build(load_scene("burn_box", ['burn.model="none"', "cloud.diameter=5e-6", "cloud.T0=925.0", "cloud.u0=0.0",
                                       "run.t_end=1.5e-4", "run.n_snapshots=1", "run.records_per_snapshot=2"]))
    d0 = su.state.dust

    def final_T(shift):
        s = su.state._replace(dust=d0._replace(T=d0.T + shift))
        return jnp.mean(integrator.simulate(s, su.params, su.model)[0].dust.T)

    f = jax.jit(final_T)
    T_end = float(f(0.0))
    final = integrator.simulate(su.state, su.params, su.model)[0]
    Td = np.asarray(final.dust.T)
    assert np.all(np.abs(Td - th.T_MELT) < 1.0) and int(final.err.code) == 0  # every parcel is melting
    h = 0.005  # central-difference truncation ~ h^2 f'''/6: 0.05 K gives 9e-4 on the 2 K plateau
    fd = (float(f(h)) - float(f(-h))) / (2 * h)
    jvp = float(jax.jvp(final_T, (0.0,), (1.0,))[1])
    g = float(jax.grad(final_T)(0.0))
    assert np.isfinite(jvp) and np.isfinite(g) and 0.0 < fd < 1.0
    assert abs(jvp - fd) < 1e-4 * abs(fd) and abs(g - jvp) < 1e-10 * abs(jvp)
    assert abs(T_end - float(np.mean(Td))) < 1e-12 * T_end
