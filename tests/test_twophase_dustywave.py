"""DUSTYWAVE: gas and dust velocity of the linear dusty sound wave against the exact solution
(exact.dustywave with the adiabatic sound speed), weak (K = 1) and strong (K = 100) drag, and the
errors falling with resolution (scenes dustywave, dustywave_strong; docs/two_phase.md)."""
import math

import numpy as np
import pytest

from diffsph.host.api import run
from diffsph.scenes.load import load_scene

RUNS = {}


def _run(scene, N):
    key = (scene, N)
    if key not in RUNS:
        r = run(load_scene(scene, [f"numerics.particles={N}"]))
        RUNS[key] = r.summary
    return RUNS[key]


@pytest.mark.parametrize("scene", ["dustywave", pytest.param("dustywave_strong", marks=pytest.mark.slow)])
def test_dustywave_amplitude_and_phase_of_gas_and_dust_velocity_match_exact(scene):
    s = _run(scene, 64)
    e = s["dustywave"]
    assert s["finite"] and s["energy_rel_error"] < 1e-12 and s["mass_rel_error"] < 1e-14
    for phase in ("gas", "dust"):
        # 64 particles per wavelength, two periods (measured: |amplitude| <= 0.6 %, phase <= 0.023 rad)
        assert abs(e[f"{phase}_amplitude_error"]) < 0.01, e
        assert abs(e[f"{phase}_phase_error_rad"]) < 0.03, e
        assert e[f"{phase}_velocity_l1"] < 0.015, e


@pytest.mark.slow  # thorough tier: benchmarks/thorough_tests.py (the README's command leaves it out for time)
@pytest.mark.parametrize("scene", ["dustywave", "dustywave_strong"])
def test_dustywave_velocity_errors_fall_with_resolution(scene):
    coarse, fine = _run(scene, 32)["dustywave"], _run(scene, 64)["dustywave"]
    for phase in ("gas", "dust"):
        order = math.log2(coarse[f"{phase}_velocity_l1"] / fine[f"{phase}_velocity_l1"])
        assert order > 1.5, (phase, coarse, fine)
        assert abs(fine[f"{phase}_phase_error_rad"]) < abs(coarse[f"{phase}_phase_error_rad"])


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["dustywave", "dustywave_strong"])
def test_dustywave_second_order_up_to_256_particles(scene):
    l1 = {N: _run(scene, N)["dustywave"] for N in (32, 64, 128, 256)}
    for phase in ("gas", "dust"):
        err = np.array([l1[N][f"{phase}_velocity_l1"] for N in (32, 64, 128, 256)])
        orders = np.log2(err[:-1] / err[1:])
        print(scene, phase, "velocity L1", err, "orders", orders)
        assert np.all(orders[:2] > 1.5), orders
        assert err[-1] < 2e-3
