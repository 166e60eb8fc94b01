"""The diffsph command line, run in-process through ``cli.main(argv)``: run/scenes/show/plot/export,
exit codes, one-line error messages, and that a failed command leaves no output file behind."""
from __future__ import annotations

import io
import json
import tomllib

import h5py
import numpy as np
import pytest

from diffsph import cli
from diffsph.cli import run as cli_run
from diffsph.scenes import load as config
from inprocess import invoke

SMALL = ["--set", "numerics.particles=100", "--set", "run.t_end=0.05",
         "--set", 'sensors.names=["A", "B"]', "--set", "sensors.positions=[0.3, 0.7]"]


def assert_one_line_error(rc, out, err, code=2):
    assert rc == code, (rc, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("diffsph: error: "), err
    assert out == ""


@pytest.fixture(scope="module")
def sod_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    path = d / "sod.h5"
    rc, out, err = invoke("run", "sod", *SMALL, "--out", path, "--json")
    assert rc == 0, err
    return dict(path=path, dir=d, out=out, err=err)


def test_run_json(sod_run):
    s = json.loads(sod_run["out"])
    for k in cli_run.JSON_KEYS:
        assert k in s
    assert s["scene"] == "sod" and s["particles"] == 100 and s["finite"] is True
    assert s["t_end_s"] == pytest.approx(0.05)
    assert s["mass_rel_error"] < 1e-12 and s["energy_rel_error"] < 1e-10
    assert "l1_density" in s
    assert sod_run["path"].is_file()
    assert sorted(p.name for p in sod_run["dir"].iterdir()) == ["sod.h5"]  # no temp file left


def test_run_human(tmp_path):
    rc, out, err = invoke("run", "sod", *SMALL, "--no-progress", "--out", tmp_path / "h.h5")
    assert rc == 0, err
    assert "100 particles" in out and "L1 density" in out and "wrote" in out


def test_run_tube_json():
    rc, out, err = invoke("run", "exp6", "--json", "--set", "numerics.dx=0.02", "--set", "run.t_end=8e-3",
                          "--set", "run.n_snapshots=4", "--set", "run.records_per_snapshot=100")
    assert rc == 0, err
    s = json.loads(out)
    for k in cli_run.JSON_KEYS + cli_run.JSON_KEYS_TUBE:
        assert k in s
    assert s["shock_mach"] == pytest.approx(s["ideal"]["shock_mach"], rel=0.03)
    assert s["p2_Pa"] == pytest.approx(s["ideal"]["p2_Pa"], rel=0.05)
    assert s["p5_Pa"] == pytest.approx(s["ideal"]["p5_Pa"], rel=0.05)


def test_plot(sod_run, tmp_path):
    outdir = tmp_path / "plots"
    rc, out, err = invoke("plot", sod_run["path"], "--outdir", outdir)
    assert rc == 0, err
    paths = out.split()
    assert {p.rsplit("/", 1)[-1] for p in paths} == {"sensors.png", "xt.png", "profiles.png"}
    for p in paths:
        with open(p, "rb") as f:
            assert f.read(8) == b"\x89PNG\r\n\x1a\n"


def test_export_gas(sod_run):
    rc, out, err = invoke("export", sod_run["path"], "--phase", "gas")
    assert rc == 0, err
    lines = out.strip().splitlines()
    assert lines[0] == "x_m,rho_kg_m3,v_m_s,p_Pa,T_K"
    assert len(lines) == 1 + 100
    a = np.loadtxt(io.StringIO(out), delimiter=",", skiprows=1)
    assert a.shape == (100, 5) and np.all(np.diff(a[:, 0]) > 0)
    # --time picks the nearest snapshot: t = 0 is the initial Sod state
    rc, out, err = invoke("export", sod_run["path"], "--time", "0")
    a0 = np.loadtxt(io.StringIO(out), delimiter=",", skiprows=1)
    assert rc == 0 and set(np.round(a0[:, 1], 12)) == {1.0, 0.125}


def test_export_sensors_and_curves(sod_run):
    rc, out, err = invoke("export", sod_run["path"], "--sensors")
    assert rc == 0, err
    lines = out.strip().splitlines()
    assert lines[0] == "time_s,A_Pa,B_Pa"
    with h5py.File(sod_run["path"]) as f:
        n_rec = len(f["records/t"])
    assert len(lines) == 1 + n_rec
    rc, out, err = invoke("export", sod_run["path"], "--curve", "trajectories")
    assert rc == 0 and out.splitlines()[0] == "time_s,shock_x_m,contact_x_m"


def test_export_dust_without_cloud(sod_run):
    assert_one_line_error(*invoke("export", sod_run["path"], "--phase", "dust"))


BAD_RUNS = {
    "negative pressure": ["sod", "--set", "left.p=-1"],
    "unknown key": ["sod", "--set", "numerics.foo=1"],
    "unknown scene": ["no_such_scene"],
    "zero-length tube": ["sod", "--set", "domain.x_min=0.0", "--set", "domain.x_max=0.0"],
    "sensor outside": ["sod", "--set", 'sensors.names=["S"]', "--set", "sensors.positions=[1.5]"],
    "malformed --set": ["sod", "--set", "numerics.particles"],
    "missing TOML file": ["does/not/exist.toml"],
    "bad option": ["sod", "--frobnicate"],
}


@pytest.mark.parametrize("argv", BAD_RUNS.values(), ids=BAD_RUNS.keys())
def test_bad_run_input(argv, tmp_path):
    out = tmp_path / "x.h5"
    assert_one_line_error(*invoke("run", *argv, "--out", out))
    assert list(tmp_path.iterdir()) == []


def test_simulation_failure_exit_3(tmp_path):
    out = tmp_path / "x.h5"
    rc, so, err = invoke("run", "sod", *SMALL, "--set", "numerics.cfl_limit=0.01", "--out", out, "--json")
    assert_one_line_error(rc, so, err, code=3)
    assert "Courant" in err
    assert list(tmp_path.iterdir()) == []


def test_out_directory_missing(tmp_path):
    assert_one_line_error(*invoke("run", "sod", "--out", tmp_path / "nodir" / "x.h5"))


def _malformed(sod_run, tmp_path):
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"\x00not an hdf5 file" * 20)
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["data"] = np.zeros(3)
    cut = tmp_path / "cut.h5"
    with h5py.File(sod_run["path"], "r") as a, h5py.File(cut, "w") as b:
        for k, v in a.attrs.items():
            b.attrs[k] = v
        for k in ("config", "summary", "sensors"):
            a.copy(k, b)
    return [junk, foreign, cut, tmp_path / "missing.h5"]


def test_plot_malformed(sod_run, tmp_path):
    for f in _malformed(sod_run, tmp_path):
        outdir = tmp_path / f"plots_{f.stem}"
        assert_one_line_error(*invoke("plot", f, "--outdir", outdir))
        assert not outdir.exists()


def test_export_malformed(sod_run, tmp_path):
    for f in _malformed(sod_run, tmp_path):
        assert_one_line_error(*invoke("export", f, "--phase", "gas"))
        assert_one_line_error(*invoke("export", f, "--sensors"))


def test_scenes():
    rc, out, err = invoke("scenes")
    assert rc == 0
    names = [line.split()[0] for line in out.strip().splitlines()]
    assert names == config.builtin_scenes()
    assert "Sod shock tube" in out


def test_show_roundtrip(tmp_path):
    rc, out, err = invoke("show", "exp6", "--set", "numerics.dx=0.01")
    assert rc == 0, err
    cfg = config.load_scene("exp6", ["numerics.dx=0.01"])
    assert tomllib.loads(out) == cfg
    p = tmp_path / "shown.toml"
    p.write_text(out)
    assert config.load_scene(str(p)) == cfg
    assert_one_line_error(*invoke("show", "exp6", "--set", "left.rho=0"))


def test_usage():
    assert invoke("--version")[0] == 0
    assert invoke("run", "--help")[0] == 0
    assert_one_line_error(*invoke())
    assert_one_line_error(*invoke("nonsense"))
    assert_one_line_error(*invoke("export", "x.h5", "--time", "soon"))


def test_plot_defects_fixed_sod_panel_and_tube_figures(sod_run, tmp_path):
    """The dimensionless Sod profile's fourth panel is p/rho (no R = 287 J/(kg K)); a tube's sensor figure
    draws the ideal p2 and p5; the x-t diagram labels its lines outside the axes, spread apart."""
    import xml.etree.ElementTree as ET

    def texts(path):
        return ["".join(t.itertext()).strip() for t in ET.parse(path).getroot().iter("{http://www.w3.org/2000/svg}text")]

    rc, out, err = invoke("plot", sod_run["path"], "--outdir", tmp_path / "s", "--format", "svg")
    assert rc == 0, err
    prof = texts(tmp_path / "s" / "profiles.svg")
    assert "p / rho  (= R T)" in prof and not any("p/(rho R)" in t for t in prof)
    tube = tmp_path / "t.h5"
    rc, out, err = invoke("run", "exp6", "--set", "numerics.dx=0.02", "--set", "run.t_end=8e-3", "--set",
                          "run.n_snapshots=4", "--set", "run.records_per_snapshot=50", "--out", tube, "--no-progress")
    assert rc == 0, err
    rc, out, err = invoke("plot", tube, "--outdir", tmp_path / "t", "--format", "svg", "--time", "4e-3")
    assert rc == 0, err
    sens = texts(tmp_path / "t" / "sensors.svg")
    assert "ideal p2" in sens and "ideal p5" in sens
    xt = texts(tmp_path / "t" / "xt.svg")
    assert {"S6", "S7", "S8", "membrane"} <= set(xt)
    assert any("t = 4 ms" in t for t in texts(tmp_path / "t" / "profiles.svg"))


def test_side_labels_keep_their_order_and_a_gap():
    from diffsph.plots.run import _spread

    ys = [0.0, 0.86, 0.955, 0.96, 1.0]  # the tube: ..., S5, S6, S7, S8 (and the wall) crowd the top
    out = _spread(ys, 0.045)
    assert all(b - a >= 0.045 - 1e-12 for a, b in zip(out, out[1:]))
    assert out == sorted(out) and out[-1] <= 1.0 + 1e-12 and out[0] == 0.0
