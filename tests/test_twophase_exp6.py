"""Experiment 6 with the inert cloud (test 2 of Omang et al. 2023) beside the gas alone at the same
resolution: the sensors outside the cloud, S8 at the end wall, the relative-velocity peaks, the
particle heating before the reflection, and the section 4.2 ignition estimate in the summary.

Default runs use dx = 8 mm to 8.6 ms (every figure below is within a few per cent of the scene's
dx = 4 mm; the slow test repeats the checks there). Measured and explained in docs/two_phase.md.
"""
import numpy as np
import pytest

from diffsph.host import measure
from diffsph.host.api import run
from diffsph.scenes.load import load_scene
from diffsph.exact.shocktube import ideal_shock_tube
from diffsph.host.ignition import estimate, temperature_at_time

T_END = "run.t_end=8.6e-3"
VARIANTS = {"gas": ("exp6", []), "inert": ("exp6_inert", []),
            "drag_only": ("exp6_inert", ['coupling.heat="off"', "coupling.radiation=false"])}
RUNS = {}


def _run(tag, dx):
    if (tag, dx) not in RUNS:
        scene, over = VARIANTS[tag]
        r = run(load_scene(scene, [T_END, "run.n_snapshots=4", "run.records_per_snapshot=430",
                                   f"numerics.dx={dx}"] + over))
        RUNS[(tag, dx)] = (r.cfg, r.records, r.summary)
    return RUNS[(tag, dx)]


def sensor_changes(ref, other, t_max, window=0.25e-3):
    """:func:`diffsph.host.measure.sensor_changes` between two runs of :func:`_run`."""
    cfg, r0, _ = ref
    return measure.sensor_changes(r0["t"], r0["p_sensors"], other[1]["p_sensors"], cfg["sensors"]["names"], t_max,
                                  window)


def reflected_arrivals(cfg, t_ref):
    return measure.reflected_arrivals(cfg, t_ref)


def _check_cloud_sensors(dx):
    gas, inert = _run("gas", dx), _run("inert", dx)
    names = gas[0]["sensors"]["names"]
    whole = {n: float(gas[1]["t"][-1]) for n in names}
    # S1-S4 see nothing of the cloud before 8.6 ms (the wave reflected through it reaches S4 later)
    ch = sensor_changes(gas, inert, whole)
    for n in ("S1", "S2", "S3", "S4"):
        assert ch[n][0] < 0.01, (n, ch[n])
    # S5-S7 are unchanged until the shock reflected through the cloud passes them
    arr = reflected_arrivals(gas[0], gas[2]["t_reflection_s"])
    before = sensor_changes(gas, inert, {n: arr[n] for n in names})
    for n in ("S5", "S6", "S7"):
        assert before[n][0] < 0.01, (n, before[n])
    # with heat transfer the cold particles take heat from region 5: p5 at S8 is LOWER (measured
    # -1.3 % at dx = 4 and 8 mm), and S6/S7 behind the reflected shock by ~2-4 %
    p5_gas, p5_inert = gas[2]["p5_Pa"], inert[2]["p5_Pa"]
    assert -0.02 < p5_inert / p5_gas - 1.0 < -0.005, (p5_gas, p5_inert)
    return ch


def _check_drag_only(dx):
    gas, drag = _run("gas", dx), _run("drag_only", dx)
    names = gas[0]["sensors"]["names"]
    whole = {n: float(gas[1]["t"][-1]) for n in names}
    # the cloud's drag alone changes S1-S7 by < 1 % over the whole run and raises p5 at S8 slightly
    # (the paper's "slightly higher pressure level" at S8; measured +0.2 %)
    chd = sensor_changes(gas, drag, whole)
    for n in names[:7]:
        assert chd[n][0] < 0.01, (n, chd[n])
    assert 0.0 < drag[2]["p5_Pa"] / gas[2]["p5_Pa"] - 1.0 < 0.01, (gas[2]["p5_Pa"], drag[2]["p5_Pa"])
    return chd


@pytest.mark.slow  # thorough tier: benchmarks/thorough_tests.py (the README's command leaves it out for time)
def test_cloud_changes_sensors_outside_it_by_under_1pct_and_lowers_S8():
    _check_cloud_sensors(8e-3)


def test_cloud_drag_alone_changes_S1_S7_by_under_1pct_and_raises_S8():
    _check_drag_only(8e-3)


def test_particles_start_heating_before_the_reflection():
    cfg, rec, s = _run("inert", 8e-3)
    t_ref = s["t_reflection_s"]
    T0 = float(rec["max_Td"][0])
    assert temperature_at_time(rec, t_ref) > T0 + 30.0  # measured 361.5 K from 301.5 K
    # and not before the incident shock reaches the cloud's far edge (x0 = 5.69 m)
    W = s["shock_speed_m_s"]
    t_cloud = t_ref - (cfg["domain"]["x_max"] - cfg["cloud"]["x0"]) / W
    assert temperature_at_time(rec, t_cloud - 20e-6) < T0 + 1.0


def test_relative_velocity_peaks_incident_and_contact_reflected():
    cfg, rec, s = _run("inert", 8e-3)
    t, dv = rec["t"], rec["max_dv"]
    first = float(np.max(dv[t < 6e-3]))
    ideal = ideal_shock_tube(cfg["left"]["p"], cfg["left"]["rho"], cfg["right"]["p"], cfg["right"]["rho"],
                             cfg["gas"]["gamma"], cfg["gas"]["R"])
    assert abs(first / ideal.u2 - 1.0) < 0.03  # particles at rest in the post-shock flow
    late = (t > 7e-3) & (t < 8.6e-3)
    second = float(np.max(dv[late]))
    # the wave reflected from the contact surface crossing the cloud (paper: "as high as 200 m/s")
    assert 150.0 < second < 300.0, second  # measured 215 m/s (dx 8 mm), 217 m/s (4 mm) at 7.85-7.90 ms


def test_summary_carries_the_ignition_estimate_of_section_4_2():
    cfg, rec, s = _run("inert", 8e-3)
    e = s["ignition_estimate"]
    t_ref = s["t_reflection_s"]
    assert e["t_reflection_s"] == pytest.approx(t_ref)
    steps = e["step_times_after_reflection_s"]
    assert len(steps) >= 4
    assert steps[0] < -5e-3 and abs(steps[1]) < 0.1e-3  # shock formation, reflection at the wall
    assert 1.2e-3 < steps[2] < 1.9e-3  # reflected shock meets the contact surface
    assert 2.2e-3 < steps[3] < 2.7e-3  # its reflection reaches the wall region (dv peak just before)
    assert 750.0 < e["T_ign_from_steps_K"] < 900.0  # measured 820 K (paper: 718 K)
    obs = estimate(rec, cfg, observed_time_s=1.4e-3)["from_observation"]
    # max_Td 1.4 ms after the reflection: 689.9 K with the issue-15 physics (721 K before it; the band keeps its
    # +-30 K about the measured value)
    assert 660.0 < obs["T_ign_K"] < 720.0


@pytest.mark.slow
def test_exp6_checks_at_the_scene_resolution():
    ch, chd = _check_cloud_sensors(4e-3), _check_drag_only(4e-3)
    print("S1-S8 largest windowed change, cloud vs gas:", ch)
    print("drag only:", chd)
    cfg, rec, s = _run("inert", 4e-3)
    late = (rec["t"] > 7e-3)
    assert 150.0 < float(np.max(rec["max_dv"][late])) < 300.0
    assert 750.0 < s["ignition_estimate"]["T_ign_from_steps_K"] < 900.0
