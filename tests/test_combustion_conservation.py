"""Reactive cloud runs: exact mass and energy bookkeeping through complete burnout, heat release,
and the edge cases (burning from the start, never igniting, burning out within a step).

Scene: a closed 50 mm box of still air at 1100 K and 2.4 MPa (about region 5 of the shock tube
after the reflected shock has heated it) holding a 10 mm cloud of 40 um aluminium (theta_d = 0.001)
at the gas temperature, above T_ign. One compiled ``simulate`` serves every parameter set, because
the burn parameters are a pytree argument rather than static structure.
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffsph  # noqa: F401  (enables float64)
from diffsph.host import api
from diffsph.scenes import load as config
from diffsph.core import integrator
from diffsph.host import burn_summary as ob
from diffsph.scenes import build

def box_cfg(**over):
    """Scene ``burn_box`` (its TOML: the box, the cloud and K&V at K = 2.2e4 s/m^2) with overrides
    given as ``section__key=value``."""
    return config.load_scene("burn_box", [f"{k.replace('__', '.')}={v!r}" if not isinstance(v, str)
                                          else f'{k.replace("__", ".")}="{v}"' for k, v in over.items()])


@pytest.fixture(scope="module")
def kv_box():
    su = build(box_cfg())

    def run(**params):
        # same dtype and weak type as the built params, so that one compiled simulate serves all
        p = su.params._replace(**{k: jnp.asarray(v, su.params.K.dtype) for k, v in params.items()})
        final, recs, snaps, rec0 = integrator.simulate(su.state, p, su.model)
        return final, ob.flatten_records(jax.tree.map(np.asarray, recs), jax.tree.map(np.asarray, rec0))

    return su, run


def _healthy(final, rec):
    assert int(final.err.code) == 0, int(final.err.code)
    for leaf in jax.tree.leaves((final.gas, final.dust)):
        assert np.all(np.isfinite(np.asarray(leaf)))
    assert np.all(np.asarray(final.dust.m) >= 0) and np.all(np.asarray(final.gas.m) > 0)
    assert np.all(np.asarray(final.gas.u) > 0) and np.all(np.asarray(final.dust.T) > 0)
    for k in ("mass", "energy", "dust_mass", "burn_rate", "burn_rate_rad", "max_Td", "burning_fraction"):
        assert np.all(np.isfinite(rec[k])), k


def test_complete_burnout_conserves_mass_and_energy(kv_box):
    su, run = kv_box
    final, rec = run()  # K&V, tau_b1 = 35 us at 40 um: the cloud burns out within the run
    _healthy(final, rec)
    m_d = rec["dust_mass"]
    assert m_d[-1] == 0.0 and np.all(np.asarray(final.dust.m) == 0.0)  # d^2-law: exact burnout
    assert np.all(np.diff(m_d) <= 0)
    mass, energy = rec["mass"], rec["energy"]
    assert np.max(np.abs(mass - mass[0])) / mass[0] < 1e-14
    assert np.max(np.abs(energy - energy[0])) / energy[0] < 1e-8  # measured ~1e-15
    # the burnt mass is now gas: the gas gained exactly the cloud's mass
    assert abs(float(jnp.sum(final.gas.m)) - (float(jnp.sum(su.state.gas.m)) + m_d[0])) / mass[0] < 1e-14
    assert rec["burn_rate"][0] > 0  # hotter than T_ign from the start: burning at t = 0
    assert rec["burn_rate"][-1] == 0.0


def test_edge_cases_run_finite(kv_box):
    su, run = kv_box
    m0 = float(jnp.sum(su.state.dust.m))
    # burnt out within a step: tau_b1 = 1.6e-8 s << dt
    final, rec = run(K=10.0)
    _healthy(final, rec)
    assert rec["dust_mass"][1] == 0.0
    assert np.max(np.abs(rec["mass"] - rec["mass"][0])) / rec["mass"][0] < 1e-14
    assert np.max(np.abs(rec["energy"] - rec["energy"][0])) / rec["energy"][0] < 1e-8
    # a T_ign no particle ever reaches: nothing burns
    final, rec = run(T_ign=5000.0)
    _healthy(final, rec)
    assert 1.0 - float(jnp.sum(final.dust.m)) / m0 < 1e-12
    assert np.max(rec["burn_rate"]) < 1e-12
    # a very slow burn (test 3's K) from the start: partial, finite
    final, rec = run(K=4.0e6)
    _healthy(final, rec)
    assert 0.0 < 1.0 - rec["dust_mass"][-1] / m0 < 1.0


def test_heat_release_energy_gain_and_summary():
    """O&H with heat release Q: E(t) - E(0) = Q x burnt mass(t) at every record, to round-off."""
    # a bookkeeping test: Q is well below aluminium's ~3.1e7 J/kg, which would heat this dense cloud's
    # gas fifty-fold, far beyond the fixed time step's Courant limit
    Q = 1.0e5
    cfg = box_cfg(burn__model="oh", burn__heat_release=Q, cloud__u0=0.0, run__t_end=2e-4)
    res = api.run(cfg)
    rec = res.records
    burnt = rec["dust_mass"][0] - rec["dust_mass"]
    gain = rec["energy"] - rec["energy"][0]
    assert burnt[-1] > 0.5 * rec["dust_mass"][0]
    np.testing.assert_allclose(gain, Q * burnt, rtol=0, atol=1e-12 * rec["energy"][0])
    assert res.summary["mass_rel_error"] < 1e-14
    # burn observables in the summary (a box: no reflection, times count from the start)
    s = res.summary
    assert s["time_reference"] == "rupture" and s["time_reference_s"] == 0.0
    for k in ("ignition_time_s", "first_ignition_time_s", "burn_duration_s", "burn_t10_s", "burn_t90_s",
              "peak_intensity_time_s", "peak_burn_rate_kg_m2_s", "burnt_mass_fraction"):
        assert s[k] is not None and np.isfinite(s[k]), k
    assert s["ignition_time_s"] == 0.0  # burning from the first record
    assert s["burnt_mass_fraction"] == pytest.approx(burnt[-1] / rec["dust_mass"][0], rel=1e-12)
    # O&H burnt out within a few steps: the mass underflows through tiny diameters, where an explicit
    # radiation update used to blow up; now finite, and the full heat of the cloud is released
    cfg = box_cfg(burn__model="oh", burn__heat_release=Q, burn__c2=1e-10, cloud__u0=0.0, run__t_end=2e-4)
    res = api.run(cfg)
    rec = res.records
    assert res.summary["finite"] and rec["dust_mass"][1] < 1e-30 * rec["dust_mass"][0]
    np.testing.assert_allclose(rec["energy"][-1] - rec["energy"][0], Q * rec["dust_mass"][0], rtol=1e-12)
    assert np.all(np.isfinite(res.snapshots["dust_T"])) and np.all(res.snapshots["dust_T"] > 0)


@pytest.mark.slow  # thorough tier: benchmarks/thorough_tests.py (the README's command leaves it out for time)
def test_eqs_5_and_7_as_printed_report_their_energy_error():
    """burn.mass_exchange = "printed" adds the particle-side terms of eqs. (5) and (7), which nothing balances
    on the gas side: the run's energy is not conserved, and the summary says by how much; the default merge
    conserves it to round-off."""
    merge = api.run(box_cfg(), check=True).summary
    printed = api.run(box_cfg(burn__mass_exchange="printed"), check=True).summary
    assert merge["energy_rel_error"] < 1e-12 and printed["burnt_mass_fraction"] == merge["burnt_mass_fraction"] == 1.0
    # liquid Al at 1100 K holds e = 1.22 MJ/kg against the gas's c_v T = 0.79 MJ/kg: the printed terms take
    # about half that difference from the burning cloud (0.027 kg/m^2) out of a box of 3.0e5 J/m^2
    assert 1e-3 < printed["energy_rel_error"] < 5e-2
