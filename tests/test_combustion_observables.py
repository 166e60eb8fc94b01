"""Burn observables, the intensity CSV export and the burn figures, on synthetic records (no runs).

The records are built so that every expected number is exact under linear interpolation
(piecewise-linear intensity and mass histories sampled at their breakpoints).
"""
import io as _io

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffsph  # noqa: F401  (enables float64)
from diffsph.scenes import load as config
from diffsph.host import burn_summary as ob
from diffsph.io.export import export_intensity, intensity_columns
from diffsph.base.errors import DiffsphError
from diffsph.fit.data import load_curve

T_REF = 5.5e-3  # "reflection" time of the synthetic run [s]
DT = 1e-5


def triangle_run(t_end=12e-3, tc=7.0e-3, a=0.5e-3, peak=600.0, t1=6.6e-3, t2=8.6e-3, m0=0.108):
    """Records of a fake burn run: a triangular intensity pulse centred at tc with half-width a,
    a cloud mass falling linearly from m0 to 0 between t1 and t2, ignition share stepping at t1."""
    t = np.round(np.arange(0.0, t_end + DT / 2, DT), 12)
    I = peak * np.clip(1.0 - np.abs(t - tc) / a, 0.0, None)
    m = m0 * np.clip((t2 - t) / (t2 - t1), 0.0, 1.0)
    bf = np.where(t >= t1, 1.0, 0.0)
    rec = dict(t=t, burn_rate=I, burn_rate_rad=2.0 * I, dust_mass=m, burning_fraction=bf)
    return dict(records=rec, summary={"t_reflection_s": T_REF}, config={"burn": {"time_reference": "reflection"}},
                path="fake.h5")


def test_observables_definitions_exact():
    d = triangle_run()
    o = ob.burn_observables(d["records"], d["summary"])
    assert o["time_reference"] == "reflection" and o["time_reference_s"] == T_REF
    # scaled intensity 1 - |t - tc|/a reaches 5 % at tc - 0.95 a
    assert o["ignition_time_s"] == pytest.approx(7.0e-3 - 0.95 * 0.5e-3 - T_REF, abs=1e-15)
    assert o["peak_intensity_time_s"] == pytest.approx(7.0e-3 - T_REF, abs=1e-15)
    assert o["intensity_fwhm_s"] == pytest.approx(0.5e-3, abs=1e-15)  # a triangle's FWHM is its half-width
    assert o["peak_burn_rate_kg_m2_s"] == 600.0
    # burnt mass linear from t1 to t2: t10 = t1 + 0.1 (t2 - t1), t90 = t1 + 0.9 (t2 - t1)
    assert o["burn_t10_s"] == pytest.approx(6.6e-3 + 0.2e-3 - T_REF, abs=1e-15)
    assert o["burn_t90_s"] == pytest.approx(6.6e-3 + 1.8e-3 - T_REF, abs=1e-15)
    assert o["burn_duration_s"] == pytest.approx(1.6e-3, abs=1e-15)
    # the ignited share steps from 0 to 1 over the record before t1: reaches 1e-3 after 1e-3 of it
    assert o["first_ignition_time_s"] == pytest.approx(6.6e-3 - DT + 1e-3 * DT - T_REF, abs=1e-15)
    assert o["burnt_mass_fraction"] == 1.0
    # 10 ms after rupture the mass is gone (t2 = 8.6 ms)
    assert o["burnt_mass_fraction_by_10ms"] == 1.0
    # rupture reference: the same times, shifted back
    r = ob.burn_observables(d["records"], d["summary"], reference="rupture")
    assert r["time_reference"] == "rupture" and r["ignition_time_s"] == pytest.approx(7.0e-3 - 0.95 * 0.5e-3)
    c = ob.burn_observables(d["records"], d["summary"], reference=1e-3)
    assert c["time_reference"] == "custom" and c["burn_t10_s"] == pytest.approx(6.8e-3 - 1e-3)
    # no reflection measured (not a tube): falls back to rupture and says so
    f = ob.burn_observables(d["records"], {})
    assert f["time_reference"] == "rupture" and f["time_reference_s"] == 0.0


def test_observables_without_burning_or_end():
    d = triangle_run()
    rec = dict(d["records"])
    rec["burn_rate"] = np.zeros_like(rec["t"])
    rec["dust_mass"] = np.full_like(rec["t"], 0.108)
    o = ob.burn_observables(rec, d["summary"])
    assert o["ignition_time_s"] is None and o["burn_duration_s"] is None and o["intensity_fwhm_s"] is None
    assert o["burnt_mass_fraction"] == 0.0
    # round-off-level rates (the smooth switch's tail far below T_ign) are no ignition either
    rec["burn_rate"] = np.full_like(rec["t"], 1e-37)
    o = ob.burn_observables(rec, d["summary"])
    assert o["ignition_time_s"] is None and o["peak_intensity_time_s"] is None
    # a pulse still rising at the end of the run has no FWHM; a 5 ms run has no 10 ms value
    d = triangle_run(t_end=5e-3, tc=4.9e-3, t1=4e-3, t2=6e-3)
    o = ob.burn_observables(d["records"], d["summary"])
    assert o["intensity_fwhm_s"] is None and o["burnt_mass_fraction_by_10ms"] is None
    assert o["burn_duration_s"] == pytest.approx(0.8 * 1e-3, abs=1e-15)  # of the mass burnt so far
    with pytest.raises(ValueError):
        ob.time_reference({}, "ignition")
    with pytest.raises(KeyError):
        ob.intensity({"t": np.zeros(3)})


def test_intensity_curve_interpolation_and_grad():
    d = triangle_run()
    rec, summ = d["records"], d["summary"]
    grid = np.array([-1e-3, 1.0e-3, 1.25e-3, 1.5e-3, 1.75e-3, 2.0e-3, 30e-3])  # after the reflection
    y = np.asarray(ob.intensity_curve(rec, summ, grid))
    expect = np.clip(1.0 - np.abs(grid + T_REF - 7.0e-3) / 0.5e-3, 0.0, None)
    np.testing.assert_allclose(y, expect, atol=1e-12)
    yr = np.asarray(ob.intensity_curve(rec, summ, grid, kind="radiation"))
    np.testing.assert_allclose(yr, expect, atol=1e-12)  # scaled: the factor 2 drops out
    yu = np.asarray(ob.intensity_curve(rec, T_REF, grid, scale=False))
    np.testing.assert_allclose(yu, 600.0 * expect, atol=1e-9)
    tm, fm = ob.mass_curve(rec, summ)
    assert float(fm[0]) == 1.0 and float(fm[-1]) == 0.0 and float(tm[0]) == -T_REF

    # differentiable inside jit: records that depend on a parameter, as simulate's do
    shape = jnp.asarray(rec["burn_rate"]) / 600.0
    base = jnp.asarray(rec["dust_mass"])

    def loss(p):
        r = dict(t=jnp.asarray(rec["t"]), burn_rate=p[0] * shape + p[1] * shape**2, dust_mass=base)
        target = jnp.asarray(expect)
        return jnp.sum((ob.intensity_curve(r, T_REF, grid, scale=False) - target) ** 2)

    p = jnp.array([2.0, 0.5])
    g = jax.jit(jax.grad(loss))(p)
    eps = 1e-6
    fd = [(loss(p + eps * e) - loss(p - eps * e)) / (2 * eps) for e in jnp.eye(2)]
    np.testing.assert_allclose(np.asarray(g), np.asarray(fd), rtol=1e-7)
    # the scaled curve is differentiable too (subgradient at the maximum)
    gs = jax.grad(lambda p: jnp.sum(ob.intensity_curve(dict(t=jnp.asarray(rec["t"]), burn_rate=p * shape + shape**2),
                                                        T_REF, grid)))(1.0)
    assert np.isfinite(float(gs))


def test_flatten_records_layout():
    n_snap, n_rec = 3, 4
    t = jnp.arange(1, n_snap * n_rec + 1, dtype=jnp.float64).reshape(n_snap, n_rec)
    recs = dict(t=t, p_sensors=jnp.stack([t, 2 * t], axis=-1))
    rec0 = dict(t=jnp.asarray(0.0), p_sensors=jnp.zeros(2))
    flat = ob.flatten_records(recs, rec0)
    np.testing.assert_array_equal(np.asarray(flat["t"]), np.arange(n_snap * n_rec + 1))
    assert flat["p_sensors"].shape == (n_snap * n_rec + 1, 2)
    assert ob.flatten_records(flat) == flat  # already flat: unchanged
    f = jax.jit(lambda r, r0: ob.flatten_records(r, r0)["t"])(recs, rec0)
    assert f.shape == (13,)


def test_export_round_trip_through_load_curve(tmp_path):
    d = triangle_run()
    buf = _io.StringIO()
    n = export_intensity(d, buf)
    text = buf.getvalue()
    assert text.splitlines()[0] == "time_s,intensity" and n == len(d["records"]["t"])
    path = tmp_path / "sim.csv"
    path.write_text(text)
    c = load_curve(path)
    t = d["records"]["t"] - T_REF
    I = d["records"]["burn_rate"] / 600.0
    np.testing.assert_array_equal(c.t, t)  # repr floats: exact round trip
    np.testing.assert_array_equal(c.y, I)
    assert c.sigma is None and c.y.max() == 1.0
    # the fitter's shift moves the curve back onto the simulation clock
    c2 = load_curve(path, time_reference_shift=T_REF)
    np.testing.assert_allclose(c2.t, d["records"]["t"], atol=1e-18)
    # rupture reference and the other kinds
    d["config"]["burn"]["time_reference"] = "rupture"
    t_r, _ = intensity_columns(d)
    np.testing.assert_array_equal(t_r, d["records"]["t"])
    t_m, m = intensity_columns(d, "mass", reference="reflection")
    np.testing.assert_array_equal(m, d["records"]["dust_mass"] / 0.108)
    buf = _io.StringIO()
    export_intensity(d, buf, kind="intensity_rad")
    (tmp_path / "rad.csv").write_text(buf.getvalue())
    assert load_curve(tmp_path / "rad.csv").y.max() == 1.0
    # a run that stopped early may repeat its last time stamp: dropped, the file stays loadable
    rec = d["records"]
    d["records"] = {k: np.concatenate([v, v[-1:]]) for k, v in rec.items()}
    assert np.all(np.diff(intensity_columns(d)[0]) > 0)


def test_export_refuses_inert_runs_and_unknown_kinds():
    d = triangle_run()
    with pytest.raises(DiffsphError, match="no burn model"):
        export_intensity(dict(records={"t": d["records"]["t"]}, summary={}, path="inert.h5"), _io.StringIO())
    with pytest.raises(DiffsphError, match="kind"):
        export_intensity(d, _io.StringIO(), kind="pixels")


def test_burn_figures_written(tmp_path):
    from diffsph.plots import burn as plot_burn
    from diffsph.burn import preset

    p = plot_burn.plot_burn_rate_profiles(tmp_path / "fig1.png", ["test3", "test4"])
    assert p.stat().st_size > 10_000
    p = plot_burn.plot_burn_rate_profiles(tmp_path / "fig1b.png", preset("test5")._replace(K=1e5), log=False, gate=True)
    assert p.stat().st_size > 10_000
    d = triangle_run()
    d["config"]["burn"]["model"] = "oh"
    p = plot_burn.plot_runs([d, d], tmp_path / "runs.png", labels=["a", "b"], xlim=(-1, 5))
    assert p.stat().st_size > 10_000


@pytest.mark.parametrize("exp,test,T_ign", [(6, 4, 718.0), (28, 5, 792.0), (29, 6, 800.0), (30, 7, 792.0)])
def test_burn_scenes(exp, test, T_ign):
    from diffsph.burn import from_table3

    cfg = config.load_scene(f"exp{exp}_burn")
    inert = config.load_scene(f"exp{exp}_inert")
    b = cfg["burn"]
    assert b["model"] == "oh" and b["preset"] == f"test{test}" and b["T_ign"] == T_ign
    assert from_table3(test).T_ign == T_ign and from_table3(test) == from_table3(test)
    assert from_table3(test).T_ign == b["T_ign"]
    assert b["time_reference"] == "reflection"
    # the same tube, gas, cloud, coupling and numerics as the inert scene
    for sec in ("domain", "left", "right", "sensors", "cloud", "coupling", "run", "numerics"):
        assert cfg[sec] == inert[sec], sec


def test_burn_scene_builds_preset_params():
    from diffsph.burn import BurnSettings, from_table3
    from diffsph.scenes import build

    su = build(config.load_scene("exp29_burn"))
    want = from_table3(6)
    for name in want._fields:
        assert float(getattr(su.params, name)) == getattr(want, name), name
    bs = su.model.burn
    assert isinstance(bs, BurnSettings) and bs.model == "diff_oh" and bs.smooth and bs.width == 5.0 and bs.latch


@pytest.mark.slow  # thorough tier: benchmarks/thorough_tests.py (the README's command leaves it out for time)
def test_parcel_records_sum_to_the_cloud_intensity_and_follow_parcel_identity():
    """``run.parcel_records``: the per-parcel burn rates k_j m_j sum to the ``burn_rate`` record at every
    record time (one observable), and ``parcel_x`` is ordered by identity (the cloud is re-sorted along x)."""
    from diffsph.host.api import run
    from diffsph.scenes.load import load_scene

    res = run(load_scene("burn_box", ['burn.model="oh"', "run.parcel_records=true", "run.t_end=2e-4"]))
    rec = res.records
    M = res.summary["cloud_particles"]
    assert rec["parcel_rate"].shape == (len(rec["t"]), M) and rec["parcel_x"].shape == rec["parcel_T"].shape
    total = rec["parcel_rate"].sum(axis=1)
    assert np.max(np.abs(total - rec["burn_rate"])) <= 1e-12 * np.max(np.abs(rec["burn_rate"]))
    assert np.max(rec["burn_rate"]) > 0
    np.testing.assert_allclose(rec["parcel_T"].max(axis=1), rec["max_Td"], rtol=0, atol=0)
    last = res.snapshots
    order = np.asarray(last["dust_pid"][-1])
    np.testing.assert_array_equal(rec["parcel_x"][-1][order], np.asarray(last["dust_x"][-1]))
