"""The section 4.2 ignition-temperature estimate (diffsph.host.ignition, `diffsph ignition`) and the
opt-in cost of the particle phase (host.cost.cost_of_particle_phase, `diffsph run --cost`)."""
import json

import numpy as np
import pytest

from diffsph import cli
from diffsph.host import cost as coupling
from diffsph.scenes.load import load_scene
from diffsph.host.ignition import (estimate, gas_temperature_steps, particle_above_gas_time, relative_velocity_peaks,
                                   temperature_at_slip_peak, temperature_at_step, temperature_at_time)


def _staircase(times, rises, t_end=10e-3, dt=2.5e-6, T0=300.0, width=20e-6, noise=0.0, seed=0):
    t = np.arange(0.0, t_end, dt)
    T = np.full_like(t, T0)
    for t0, dT in zip(times, rises):
        T += dT * 0.5 * (1 + np.tanh((t - t0) / width))
    T += noise * np.random.default_rng(seed).standard_normal(t.size)
    return t, T


def test_steps_of_a_synthetic_staircase_are_found_in_order():
    times, rises = [0.05e-3, 5.5e-3, 7.1e-3, 7.96e-3, 8.43e-3], [300, 300, 190, 57, 140]
    t, T = _staircase(times, rises, noise=1.0)
    steps = gas_temperature_steps(t, T)
    assert len(steps) == 5
    for st, t0, dT in zip(steps, times, rises):
        assert abs(st["t_mid"] - t0) < 10e-6
        assert st["rise_K"] == pytest.approx(dT, rel=0.1)


def test_close_rises_are_one_step_and_small_wiggles_are_none():
    t, T = _staircase([2e-3, 2.15e-3, 6e-3, 8e-3], [200, 25, 5, 100])
    steps = gas_temperature_steps(t, T)
    assert [round(s["t_mid"] * 1e3, 1) for s in steps] == [2.0, 8.0]  # 2.15 merges; 5 K is below 10 K


def test_particle_temperature_within_the_fourth_step_and_at_an_observed_time():
    t, Tg = _staircase([0.05e-3, 5.5e-3, 7.1e-3, 7.96e-3], [300, 300, 190, 57])
    Td = 300.0 + 60e3 * np.clip(t - 5.4e-3, 0, None)  # a particle temperature ramp, 60 K/ms
    rec = {"t": t, "max_Tg": Tg, "max_Td": Td}
    steps = gas_temperature_steps(t, Tg)
    # default: read at the step's onset (the paper's "as the fourth temperature rise is observed")
    st = temperature_at_step(rec, steps, 4)
    assert st["point"] == "onset" and st["t_read"] == st["t_start"] < 7.96e-3
    assert st["T_ign_K"] == pytest.approx(300.0 + 60e3 * (st["t_start"] - 5.4e-3), abs=1e-6)
    assert st["T_ign_K"] == pytest.approx(st["T_range_K"][0], abs=0.2)  # the ramp's lowest point in the step
    # at the steepest rise: the tanh step's centre
    sp = temperature_at_step(rec, steps, 4, point="steepest")
    assert sp["T_ign_K"] == pytest.approx(300.0 + 60e3 * (7.96e-3 - 5.4e-3), abs=1.0)
    assert sp["T_range_K"][0] < sp["T_ign_K"] < sp["T_range_K"][1]
    with pytest.raises(ValueError, match="step_point"):
        temperature_at_step(rec, steps, 4, point="middle")
    assert temperature_at_time(rec, 6.4e-3) == pytest.approx(360.0)
    with pytest.raises(ValueError):
        temperature_at_time(rec, 11e-3)


def test_estimate_places_the_observation_after_the_reflection_at_the_end_wall():
    cfg = load_scene("exp6_inert")
    t, Tg = _staircase([0.05e-3, 5.5e-3, 7.1e-3, 7.96e-3], [300, 300, 190, 57])
    p8 = np.where(t > 5.5e-3, 2.4e6, 1.03e5)  # the S8 trace: reflection at 5.5 ms
    p = np.tile(np.full_like(t, 1.03e5)[:, None], (1, 8))
    p[:, 7] = p8
    rec = {"t": t, "max_Tg": Tg, "max_Td": 300.0 + 1e5 * t, "p_sensors": p, "shock_x": np.zeros_like(t)}
    e = estimate(rec, cfg, observed_time_s=1.0e-3)
    assert e["t_reflection_s"] == pytest.approx(5.5e-3, abs=5e-6)
    assert e["from_observation"]["T_ign_K"] == pytest.approx(300.0 + 1e5 * 6.5e-3, abs=1.0)
    assert e["from_steps"]["step"] == 4
    assert e["steps"][3]["t_mid_after_reflection"] == pytest.approx(2.46e-3, abs=20e-6)


def _slip_curve(noise=2.0, seed=1, dt=2.5e-6):
    """A max-relative-velocity history shaped like exp 6's: a 540 m/s shock-arrival plateau (5.40-5.70 ms),
    the 200 m/s block of the reflected shock's interaction with the contact (7.85-7.96 ms, its maximum 215 m/s
    at its front), a 75 m/s third peak, a 25 m/s decay between them, a 8 m/s bump (below the prominence
    threshold) and noise."""
    t = np.arange(0.0, 12e-3, dt)
    box = lambda a, b, w=3e-6: 0.5 * (np.tanh((t - a) / w) - np.tanh((t - b) / w))  # noqa: E731
    dv = 540.0 * box(5.40e-3, 5.70e-3) + 25.0 * np.exp(-np.clip(t - 5.70e-3, 0, None) / 1e-3) * (t > 5.70e-3)
    dv += (215.0 - 15.0 * np.clip((t - 7.85e-3) / 0.11e-3, 0, 1)) * box(7.85e-3, 7.96e-3)
    dv += 75.0 * box(8.85e-3, 8.95e-3) + 8.0 * np.exp(-0.5 * ((t - 6.8e-3) / 30e-6) ** 2)
    dv += noise * np.abs(np.random.default_rng(seed).standard_normal(t.size))
    return t, dv


def test_relative_velocity_peaks_of_a_synthetic_history_are_found_by_prominence():
    t, dv = _slip_curve()
    peaks = relative_velocity_peaks(t, dv)
    assert len(peaks) == 3  # the 8 m/s bump and the noise are not peaks
    first, second, third = peaks
    assert 5.40e-3 <= first["t"] <= 5.70e-3 and first["dv_m_s"] == pytest.approx(540.0, abs=8.0)
    # the second: its maximum at the block's front, its extent the block
    assert second["t"] == pytest.approx(7.85e-3, abs=20e-6)  # the noise moves the raw maximum along the front
    assert second["dv_m_s"] == pytest.approx(215.0, abs=10.0)
    assert second["t_start"] == pytest.approx(7.85e-3, abs=10e-6) and second["t_end"] == pytest.approx(7.96e-3, abs=10e-6)
    assert third["t"] == pytest.approx(8.9e-3, abs=60e-6)
    # robust: the same peaks with three times the noise (up to ~20 m/s) and a coarser record; the
    # unsmoothed maximum then lies somewhere in the block
    t2, dv2 = _slip_curve(noise=6.0, seed=7, dt=10e-6)
    p2 = relative_velocity_peaks(t2, dv2)
    assert len(p2) == 3 and 7.84e-3 <= p2[1]["t"] <= 7.97e-3
    assert p2[1]["t_start"] == pytest.approx(7.85e-3, abs=15e-6) and p2[1]["t_end"] == pytest.approx(7.96e-3, abs=15e-6)
    # the particle temperature at the second peak is read at its onset (default) or its maximum, with
    # its range over the peak
    Td = 300.0 + 60e3 * np.clip(t - 5.4e-3, 0, None)
    e = temperature_at_slip_peak({"t": t, "max_Td": Td}, peaks)
    assert e["point"] == "onset" and e["t_read"] == second["t_start"]
    assert e["T_ign_K"] == pytest.approx(300.0 + 60e3 * (second["t_start"] - 5.4e-3), abs=0.1)
    em = temperature_at_slip_peak({"t": t, "max_Td": Td}, peaks, point="peak")
    assert em["T_ign_K"] == pytest.approx(300.0 + 60e3 * (second["t"] - 5.4e-3), abs=0.1)
    assert e["T_range_K"][0] - 1e-6 <= e["T_ign_K"] <= em["T_ign_K"] <= e["T_range_K"][1]
    assert temperature_at_slip_peak({"t": t, "max_Td": Td}, peaks[:1]) is None


def test_particle_rises_above_gas_for_good_at_the_last_crossing():
    t = np.linspace(0.0, 40e-3, 4001)
    Tg = 1400.0 - 1e4 * np.clip(t - 15e-3, 0, None)  # the gas cools after 15 ms
    Td = 300.0 + 900.0 * (1 - np.exp(-t / 5e-3))
    Td[(t > 3e-3) & (t < 3.1e-3)] = 1500.0  # an early excursion above the gas does not count
    ta = particle_above_gas_time({"t": t, "max_Tg": Tg, "max_Td": Td})
    # analytic crossing: 300 + 900 (1 - e^{-t/5ms}) = 1400 - 1e4 (t - 15 ms)
    from scipy.optimize import brentq
    exact = brentq(lambda s: 300.0 + 900.0 * (1 - np.exp(-s / 5e-3)) - 1400.0 + 1e4 * (s - 15e-3), 15e-3, 40e-3)
    assert ta == pytest.approx(exact, abs=1e-6)
    assert particle_above_gas_time({"t": t, "max_Tg": Tg + 1e4, "max_Td": Td}) is None


def test_ignition_verb_prints_both_estimates_as_json(capsys):
    rc = cli.main(["ignition", "exp6_inert", "--set", "numerics.dx=16e-3", "--set", "run.t_end=8.6e-3",
                   "--set", "run.n_snapshots=2", "--set", "run.records_per_snapshot=860",
                   "--observed-time", "1.4e-3", "--json"])
    assert rc == 0
    e = json.loads(capsys.readouterr().out)
    assert e["from_observation"]["observed_time_s"] == 1.4e-3
    assert 600.0 < e["from_observation"]["T_ign_K"] < 800.0
    assert len(e["steps"]) >= 4 and e["from_steps"]["step"] == 4
    assert 5.4e-3 < e["t_reflection_s"] < 5.6e-3
    # the second relative-velocity peak: the reflected shock meeting the contact, ~2.3 ms after the reflection
    fp = e["from_slip_peak"]
    assert fp["peak"] == 2 and 1.8e-3 < fp["t_after_reflection"] < 2.8e-3
    assert 100.0 < fp["dv_m_s"] < 300.0 and 600.0 < fp["T_ign_K"] < 900.0


def test_ignition_verb_draws_the_figure(tmp_path, capsys):
    png = tmp_path / "ign.png"
    rc = cli.main(["ignition", "exp6_inert", "--set", "numerics.dx=16e-3", "--set", "run.t_end=8.6e-3",
                   "--set", "run.n_snapshots=2", "--set", "run.records_per_snapshot=860", "--plot", str(png),
                   "--observed-time", "1.4e-3"])
    assert rc == 0 and png.stat().st_size > 10000
    text = capsys.readouterr().out
    assert "relative-velocity peak 2" in text and "from step 4" in text and str(png) in text


def test_ignition_verb_rejects_a_scene_without_cloud(capsys):
    assert cli.main(["ignition", "exp6", "--json"]) == 2
    assert "no particle cloud" in capsys.readouterr().err


@pytest.mark.slow  # thorough tier: benchmarks/thorough_tests.py (the README's command leaves it out for time)
def test_cost_of_the_particle_phase_runs_the_gas_alone_at_equal_resolution():
    cfg = load_scene("dustywave", ["numerics.particles=32", "run.t_end=0.5"])
    c = coupling.cost_of_particle_phase(cfg)
    a, b = c["two_phase"], c["gas_only"]
    assert a["steps"] == b["steps"] and a["dt_s"] == b["dt_s"]
    assert a["finite"] and b["finite"]
    assert c["cloud_particles"] == 32 and c["particles"] == 32
    assert c["step_cost_ratio"] is not None and c["step_cost_ratio"] > 0
    with pytest.raises(ValueError):
        coupling.cost_of_particle_phase(load_scene("exp6"))


def test_run_cost_flag_reports_the_particle_phase_cost_in_json(capsys):
    """`diffsph run SCENE --cost --json` carries particle_phase_cost: both runs at equal steps and dt."""
    rc = cli.main(["run", "dustywave", "--set", "numerics.particles=32", "--set", "run.t_end=0.5", "--cost",
                   "--json"])
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    c = s["particle_phase_cost"]
    assert c["two_phase"]["steps"] == c["gas_only"]["steps"] == s["steps"]
    assert c["two_phase"]["dt_s"] == c["gas_only"]["dt_s"]
    assert c["two_phase"]["us_per_step"] > 0 and c["gas_only"]["us_per_step"] > 0
    # without the flag the summary has no cost entry (the second run is opt-in)
    assert cli.main(["run", "dustywave", "--set", "numerics.particles=32", "--set", "run.t_end=0.5", "--json"]) == 0
    assert "particle_phase_cost" not in json.loads(capsys.readouterr().out)
