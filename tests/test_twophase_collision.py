"""Eq. (8), the collision term: the largest collision and drag accelerations the run summary reports
(max_collision_acceleration_m_s2, max_drag_acceleration_m_s2, their ratio), on a scene where both are
known by hand, and the exact energy balance of every collision law."""
import math

import numpy as np
import pytest

import diffsph  # noqa: F401  (float64)
from diffsph.host.api import run
from diffsph.scenes.load import load_scene


def _box(*over):
    # burn_box without burning: still air at 2.4 MPa, 1100 K; 10 parcels of 40 um Al (theta_d = 1e-3, 1 mm
    # apart) moving at 50 m/s; two steps, so the records are the initial state's
    return load_scene("burn_box", ['burn.model="none"', "run.t_end=5e-7", "run.n_snapshots=1",
                                   "run.records_per_snapshot=2", *over])


def _hand_drag(T=1100.0, p=2.4e6, slip=50.0, d=40e-6, rho_m=2700.0, theta_g=1.0 - 1e-3):
    """Ingebo drag (eq. 10 Re, C_D Re = max(24, 27 Re^0.16)) with the rigid-sphere viscosity, by hand."""
    mu = 2.6693e-6 * math.sqrt(28.9647 * T) / 3.617**2
    rho = p / (287.05 * T)
    Re = rho * theta_g * d * slip / mu
    cdre = max(24.0, 27.0 * Re**0.16)
    return 3.0 * mu * cdre / (4.0 * rho_m * d * d) * slip


def _hand_ideal_collision(a_c, theta_d=1e-3, spacing=1e-3, eta=1.2):
    """Eq. (8) at the end parcel of a uniform cloud with the 'ideal' law P = theta rho_m a_c^2: A = theta P V^2 =
    a_c^2 m^2 / rho_m is the same for every parcel, so F_0 = -2 A sum_k dW(x_0 - x_k, h) over the two
    neighbours inside the cubic kernel's support (h = 1.2 spacing), a_0 = F_0 / m."""
    h = eta * spacing

    def dw(x):  # cubic M4 spline, dW/dx
        q = abs(x) / h
        dq = -3.0 * q + 2.25 * q * q if q < 1 else (-0.75 * (2.0 - q) ** 2 if q < 2 else 0.0)
        return 2.0 / (3.0 * h * h) * dq * math.copysign(1.0, x)

    m_over_rho = theta_d * spacing  # m / rho_m per unit area
    return abs(-2.0 * a_c**2 * m_over_rho * sum(dw(-k * spacing) for k in (1, 2, 3)))


@pytest.mark.slow  # thorough tier: benchmarks/thorough_tests.py (the README's command leaves it out for time)
@pytest.mark.parametrize("a_c", [30.0, 150.0])
def test_reported_collision_to_drag_ratio_matches_the_hand_calculation(a_c):
    r = run(_box("coupling.collision=true", 'coupling.collision_law="ideal"', f"coupling.collision_a={a_c}"))
    s = r.summary
    a_drag, a_coll = _hand_drag(), _hand_ideal_collision(a_c)
    assert s["max_drag_acceleration_m_s2"] == pytest.approx(a_drag, rel=2e-3)  # the edge parcels see theta_g ~ 1
    assert s["max_collision_acceleration_m_s2"] == pytest.approx(a_coll, rel=2e-3)
    assert s["collision_to_drag_acceleration"] == pytest.approx(a_coll / a_drag, rel=4e-3)
    # the first record is the initial state itself
    assert float(r.records["max_a_coll"][0]) == pytest.approx(a_coll, rel=1e-9)


def test_without_the_collision_term_only_the_drag_is_reported():
    s = run(_box()).summary
    assert s["max_drag_acceleration_m_s2"] == pytest.approx(_hand_drag(), rel=2e-3)
    assert s["max_collision_acceleration_m_s2"] is None and s["collision_to_drag_acceleration"] is None


@pytest.mark.parametrize("law", ["ideal", pytest.param("slip", marks=pytest.mark.slow)])  # slip: thorough tier  # harris_crighton: tests/test_twophase_conservation.py
def test_every_collision_law_conserves_energy_in_a_closed_tube(law):
    r = run(load_scene("closed_cloud", [f'coupling.collision_law="{law}"', "coupling.collision_a=30.0",
                                        "run.t_end=1e-3"]))
    E = np.asarray(r.records["energy"])
    assert np.max(np.abs(E - E[0])) / E[0] < 1e-12
    assert r.summary["max_collision_acceleration_m_s2"] > 0
