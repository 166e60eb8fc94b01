"""`diffsph render` -> `diffsph curve` on a short reactive exp6 run (dx = 8 mm, to 8 ms: the ignition and the
rise of the burn): the extracted curve is the run's own intensity curve (exactly for a noiseless camera,
within sigma for a noisy one). Needs the optional extra ``camera``."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

from inprocess import invoke
from diffsph.fit.data import load_curve

pytestmark = pytest.mark.extra  # needs the optional extra diffsph[camera]; .ci/run's second environment
tifffile = pytest.importorskip("tifffile", reason="the camera extra is not installed (pip install '.[camera]')")

#: the twin truth of fitting/make_synthetic.py (O&H, c2 = 1.1e-5 s, T_ign = 730 K, Table 3 test 4 otherwise)
RUN = ["numerics.dx=8e-3", 'burn.model="oh"', 'burn.preset=""', 'burn.ignition="smooth"', "burn.width=5.0",
       "burn.K=220000.0", "burn.c2=1.1e-05", "burn.Ea2=30850.0", "burn.T_ign=730.0", "burn.Ea1=128000000.0",
       "burn.Z_hyb=3500.0", "run.t_end=8.0e-3", "run.n_snapshots=800", "run.records_per_snapshot=10"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    path = tmp_path_factory.mktemp("camera_run") / "run.h5"
    args = ["run", "exp6_inert"]
    for s in RUN:
        args += ["--set", s]
    rc, out, err = invoke(*args, "--out", path, "--no-progress")
    assert rc == 0, err
    return path


def render(run, out, *extra):
    rc, o, err = invoke("render", run, "--out", out, "--no-progress", *extra)
    assert rc == 0, err
    return json.loads((out / "truth.json").read_text())


def curve(rdir, truth, out, *extra):
    frames = rdir / "frames.tif" if (rdir / "frames.tif").exists() else rdir
    rc, o, err = invoke("curve", frames, "--out", out, "--fps", truth["camera"]["fps"], "--exposure",
                        truth["camera"]["exposure"], "--frame0-time", repr(truth["camera"]["t_first_s"]),
                        "--reflection-from", rdir / "sensors.csv", "--bit-depth", truth["camera"]["sensor"]["bit_depth"],
                        "--no-progress", *extra)
    assert rc == 0, err
    return load_curve(out), json.loads(out.with_suffix(".json").read_text())


def test_noiseless_render_gives_the_runs_intensity_curve_to_1e3(run, tmp_path):
    truth = render(run, tmp_path / "r", "--noiseless", "--bit-depth", "16")
    c, prov = curve(tmp_path / "r", truth, tmp_path / "c.csv", "--no-sigma")
    fr = truth["frames"]
    np.testing.assert_allclose(c.t, fr["exposure_centre_from_reflection_s"], atol=1e-9)
    y = c.y / c.y.max()
    for ref in (np.asarray(fr["intensity_true"]), np.asarray(fr["intensity_records"])):
        assert np.max(np.abs(y - ref / ref.max())) <= 1e-3
    assert min(fr["captured_fraction"]) > 0.999
    assert prov["synthetic_input"] is True


def test_noisy_render_residuals_have_the_spread_sigma_says(run, tmp_path):
    truth = render(run, tmp_path / "r", "--seed", "3")
    c, prov = curve(tmp_path / "r", truth, tmp_path / "c.csv")
    fr = truth["frames"]
    r = c.y - np.asarray(fr["noiseless_sum_DN"])
    bg = c.t < 0
    z = (r - np.mean(r[bg])) / c.sigma  # minus the background estimate's constant offset
    assert 0.7 < np.std(z) < 1.3
    assert np.max(np.abs(z)) < 5.0
    assert prov["noise_model"]["gain"]["value"] == pytest.approx(0.25, rel=0.15)  # the rendered gain
    assert prov["bad_pixels"]["total"] >= truth["hot_pixels"] * 0.5


def test_png_sequence_and_tiff_stack_of_one_render_give_one_curve(run, tmp_path):
    # 36 frames at 10 kHz: from 1.5 ms before the reflection to 7.6 ms, past the ignition (~6-7 ms at 8 mm)
    few = ("--seed", "5", "--fps", "10000", "--frames", "36")
    t1 = render(run, tmp_path / "t", *few)
    t2 = render(run, tmp_path / "p", *few, "--format", "png")
    assert len(t2["files"]) == 36
    a, _ = curve(tmp_path / "t", t1, tmp_path / "a.csv")
    b, _ = curve(tmp_path / "p", t2, tmp_path / "b.csv")
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.sigma, b.sigma)


def test_render_says_synthetic_everywhere(run, tmp_path):
    truth = render(run, tmp_path / "r", "--frames", "70")
    assert truth["synthetic"] is True and "SYNTHETIC" in truth["SYNTHETIC"]
    with tifffile.TiffFile(tmp_path / "r" / "frames.tif") as t:
        assert "SYNTHETIC" in t.pages[0].description
    curve(tmp_path / "r", truth, tmp_path / "c.csv")
    first = (tmp_path / "c.csv").read_text().splitlines()[0]
    assert first.startswith("# SYNTHETIC")


def test_reflection_time_from_the_rendered_sensors_is_the_runs(run, tmp_path):
    from diffsph.io import runfile as dio

    truth = render(run, tmp_path / "r", "--frames", "70")
    _, prov = curve(tmp_path / "r", truth, tmp_path / "c.csv")
    t_ref = dio.read_result(run)["summary"]["t_reflection_s"]
    assert prov["time"]["zero"]["t_zero_record_clock_s"] == pytest.approx(t_ref, abs=1e-9)


def test_fallback_histories_sum_to_the_burn_rate_record(run):
    from diffsph.io import runfile as dio
    from diffsph.camera.render import parcel_histories

    data = dio.read_result(run)
    t, x, rate, T = parcel_histories(data)
    rec = data["records"]
    ref = np.interp(t, rec["t"], rec["burn_rate"])
    assert rate.shape == x.shape == T.shape and rate.shape[0] == t.shape[0]
    burning = ref > 1e-6 * ref.max()
    np.testing.assert_allclose(rate.sum(axis=1)[burning], ref[burning], rtol=1e-12)


def test_parcel_records_are_used_when_the_run_has_them():
    from diffsph.camera.render import parcel_histories

    rng = np.random.default_rng(0)
    t = np.linspace(0, 1e-3, 11)
    rec = dict(t=t, parcel_x=rng.random((11, 4)), parcel_rate=rng.random((11, 4)), parcel_T=rng.random((11, 4)))
    out = parcel_histories(dict(records=rec, snapshots={}))
    for a, b in zip(out, (t, rec["parcel_x"], rec["parcel_rate"], rec["parcel_T"])):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("case", ["not_empty", "too_few_snapshots", "inert", "outside"])
def test_render_errors_leave_nothing(run, tmp_path, case):
    target = tmp_path / "r"
    extra = []
    src = run
    if case == "not_empty":
        target.mkdir()
        (target / "x").write_text("x")
    elif case == "outside":
        extra = ["--t-first", "0.0105", "--frames", "100"]
    else:
        args = ["run", "sod" if case == "inert" else "exp6_burn", "--set", "numerics.dx=8e-3", "--set",
                "run.t_end=2e-4", "--set", "run.n_snapshots=3", "--out", tmp_path / "other.h5"]
        rc, _, err = invoke(*args)
        assert rc == 0, err
        src = tmp_path / "other.h5"
    before = sorted(os.listdir(tmp_path))
    rc, out, err = invoke("render", src, "--out", target, "--no-progress", *extra)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("diffsph: error: "), err
    assert sorted(os.listdir(tmp_path)) == before
