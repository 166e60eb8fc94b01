"""The rows of issue 17's table, each checked where it broke: a full disk, stdout that cannot be written,
``--out`` that cannot be created (refused before the run), a scene file without its kind,
``numerics.particles`` that cannot be met, fit ``--set`` errors, the one time-reference vocabulary,
``show``'s comments, the estimate before long work, and run files that xarray opens as labelled data."""
from __future__ import annotations

import contextlib
import errno
import io
import json
import os
import stat
import subprocess
import sys
import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest

from diffsph import cli
from diffsph.cli import run as cli_run
from diffsph.fit import config as fitconfig
from inprocess import invoke

ROOT = Path(__file__).resolve().parents[1]
TINY = ["--set", "numerics.particles=60", "--set", "run.t_end=0.02", "--set", "run.n_snapshots=2",
        "--set", "run.records_per_snapshot=3"]


def one_error(rc, err, code=2):
    lines = err.strip().splitlines()
    assert rc == code and len(lines) == 1 and lines[0].startswith("diffsph: error: "), (rc, err)
    return lines[0]


class Stop(Exception):
    pass


def _no_run(*a, **k):
    raise Stop()


def test_full_disk_gives_one_line_and_no_file(tmp_path):
    """A file-size limit (RLIMIT_FSIZE, SIGXFSZ ignored: writes past it fail with EFBIG, as on a full disk)
    under a run with --out and under a bare atomic_h5: one error line, exit 2, no file, no crash (writing
    the HDF5 file directly crashed the interpreter with a segfault, exit 139)."""
    code = f"""
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (16384, 16384))
import numpy as np
from diffsph.base.atomic import atomic_h5
try:
    atomic_h5({str(tmp_path / 'big.h5')!r}, lambda f: f.create_dataset('a', data=np.zeros(100000)))
    print('atomic_h5: no error')
except OSError as e:
    print('atomic_h5: OSError', e.errno)
from diffsph.cli import main
sys.exit(main({["run", "sod", *TINY, "--out", str(tmp_path / "run.h5"), "--no-progress"]!r}))
"""
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600,
                       env=dict(os.environ, JAX_PLATFORMS="cpu"))
    assert p.returncode == 2, (p.returncode, p.stderr[-2000:])
    assert f"atomic_h5: OSError {errno.EFBIG}" in p.stdout
    one_error(2, p.stderr)
    assert "cannot write" in p.stderr and "File too large" in p.stderr
    assert list(tmp_path.iterdir()) == []


class _FullStdout(io.StringIO):
    def write(self, s):
        raise OSError(errno.ENOSPC, "No space left on device")


class _GoneStdout(io.StringIO):
    def write(self, s):
        raise BrokenPipeError(errno.EPIPE, "Broken pipe")


@pytest.mark.parametrize("argv", [["show", "sod"], ["scenes"], ["--version"], ["run", "sod", *TINY, "--json"]])
def test_stdout_that_cannot_be_written_is_one_line_exit_2(argv, monkeypatch):
    err = io.StringIO()
    monkeypatch.setattr(sys, "stdout", _FullStdout())
    with contextlib.redirect_stderr(err):
        rc = cli.main(argv)
    line = one_error(rc, err.getvalue())
    assert "cannot write to standard output: No space left on device" in line


def test_a_reader_that_went_away_is_not_an_error(monkeypatch):
    err = io.StringIO()
    monkeypatch.setattr(sys, "stdout", _GoneStdout())
    with contextlib.redirect_stderr(err):
        rc = cli.main(["show", "sod"])
    assert rc == 0 and err.getvalue() == ""


@pytest.mark.parametrize("target, needle", [("/proc/x.h5", "cannot create a file in /proc"),
                                            ("/dev/full", "not a regular file"),
                                            ("{tmp}/no/x.h5", "does not exist"), ("{tmp}", "is a directory"),
                                            ("", "empty file name")])
def test_out_is_refused_before_the_run(target, needle, tmp_path, monkeypatch):
    if target == "/dev/full" and not (os.path.exists("/dev/full") and stat.S_ISCHR(os.stat("/dev/full").st_mode)):
        pytest.skip("no /dev/full character device here")
    monkeypatch.setattr(cli_run, "run", _no_run)  # reaching the run would be the bug
    rc, out, err = invoke("run", "sod", *TINY, "--out", target.replace("{tmp}", str(tmp_path)))
    assert needle in one_error(rc, err)
    assert list(tmp_path.iterdir()) == []
    if target == "/dev/full":
        assert stat.S_ISCHR(os.stat("/dev/full").st_mode)  # the device is still a device


def test_probe_leaves_the_directory_as_it_was(tmp_path, monkeypatch):
    monkeypatch.setattr(cli_run, "run", _no_run)
    with pytest.raises(Stop):
        invoke("run", "sod", *TINY, "--out", tmp_path / "x.h5")
    assert list(tmp_path.iterdir()) == []


def test_scene_file_without_its_kind_is_refused(tmp_path):
    p = tmp_path / "only.toml"
    p.write_text("[numerics]\ndx = 0.01\n")
    line = one_error(*invoke("run", p)[::2])
    assert "must name its kind in a [scene] table" in line


def test_particles_that_cannot_be_met_say_what_was_placed(monkeypatch):
    monkeypatch.setattr(cli_run, "run", _no_run)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), pytest.raises(Stop):
        cli.main(["run", "sod", "--set", "numerics.particles=3"])
    assert "numerics.particles = 3: placed 4 gas particles" in err.getvalue()


@pytest.mark.parametrize("argv, needle", [
    (["--set", "run.t_end=1e300"], "int32 step counter"),
    (["--set", "numerics.dx=1e-300"], "more than 1e+08 gas particles"),
    (["--set", "numerics.stencil=1e300"], "must be an integer, got 1e+300"),
    (["--set", "cloud.T0=inf"], "must be a finite number"),
])
def test_huge_values_are_refused_at_load(argv, needle, monkeypatch):
    monkeypatch.setattr(cli_run, "run", _no_run)
    rc, out, err = invoke("run", "sod", *argv)
    assert needle in one_error(rc, err)


def test_fit_set_errors_name_the_set_not_the_file():
    for s, needle in (("params.T_ign.init=900", "--set params.T_ign.init=900: params.T_ign: init 900 lies outside"),
                      ("optimizer.max_iter=-3", "--set optimizer.max_iter=-3: optimizer.max_iter = -3 must be > 0"),
                      ("burn.width=nan", "--set burn.width=nan: "),
                      ("fit.history_dt=1", "--set fit.history_dt=1: fit.history_dt = 1 s is longer")):
        with pytest.raises(fitconfig.ConfigError) as e:
            fitconfig.load_fit_config(ROOT / "fitting" / "exp6.toml", [s])
        assert str(e.value).startswith(needle), (s, str(e.value))
    with pytest.raises(fitconfig.ConfigError) as e:  # the file's own error still names the file
        fitconfig.parse_fit_config("[fit]\nmode = 3\n", "my.toml")
    assert str(e.value).startswith("my.toml: fit.mode")


def test_time_reference_is_one_vocabulary_with_the_old_spelling_read():
    fc = fitconfig.load_fit_config(ROOT / "fitting" / "exp6.toml", ['fit.time_reference="membrane"'])
    assert fc.fit["time_reference"] == "rupture" and fc.experiments[0].time_reference == "rupture"
    from diffsph.scenes.schema import SCHEMA

    assert fitconfig.TIME_REFERENCES == SCHEMA["burn"]["time_reference"].choices
    with pytest.raises(fitconfig.ConfigError):
        fitconfig.load_fit_config(ROOT / "fitting" / "exp6.toml", ['fit.time_reference="wall"'])


def test_show_writes_each_key_with_its_meaning_and_unit_and_reads_back(tmp_path):
    rc, out, err = invoke("show", "exp6")
    assert rc == 0, err
    assert "t_end = 0.025  # end time [s]" in out or "# end time [s]" in out
    lines = [ln for ln in out.splitlines() if "=" in ln and not ln.startswith("#")]
    assert lines and all("  # " in ln for ln in lines), [ln for ln in lines if "  # " not in ln][:3]
    assert 'time_reference = "reflection"  # t = 0 of the burn observables' in out
    p = tmp_path / "e.toml"
    p.write_text(out)
    from diffsph.scenes import load_scene

    assert load_scene(str(p)) == load_scene("exp6")  # the comments do not change what is read
    assert tomllib.loads(out)["run"]["t_end"] == load_scene("exp6")["run"]["t_end"]


def test_field_note_is_rendered_when_present(monkeypatch):
    from dataclasses import replace

    from diffsph.scenes import schema

    f = schema.SCHEMA["gas"]["gamma"]
    monkeypatch.setitem(schema.SCHEMA["gas"], "gamma", replace(f, note="air, Table 2"))
    c = cli_run.key_comments({"gas": {"gamma": 1.4}})
    assert c[("gas", "gamma")] == "ratio of specific heats; air, Table 2"


def test_long_run_is_announced_before_it_starts_and_short_one_is_not(monkeypatch):
    monkeypatch.setattr(cli_run, "run", _no_run)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), pytest.raises(Stop):
        cli.main(["run", "exp6", "--set", "run.t_end=10"])
    line = err.getvalue().strip()
    assert line.startswith("diffsph: exp6: 1445 gas particles, ") and " steps; estimated " in line and " h " in line
    assert "cost model" in line
    err = io.StringIO()
    with contextlib.redirect_stderr(err), pytest.raises(Stop):
        cli.main(["run", "sod", *TINY])
    assert err.getvalue() == ""


def test_late_estimate_uses_the_rate_after_the_first_interval(capsys):
    from diffsph.cli.common import Watch

    from diffsph.cli import common

    common.start_clock()
    w = Watch("x", dict(wall_s=1.0, particles=10, cloud_particles=0, steps=100))
    w(10, 100, 9.0)  # the first interval: compile + 10 steps
    w(20, 100, 11.0)  # 10 steps in 2 s after it: 80 left take 16 s
    e = capsys.readouterr().err
    assert "20 done in 11 s: estimated 16 s more" in e
    quick = Watch("y", dict(wall_s=1.0, particles=10, cloud_particles=0, steps=100))
    quick(10, 100, 1.0)
    quick(20, 100, 1.1)  # 80 steps at 10 ms: the command ends well before 10 s
    assert capsys.readouterr().err == ""


@pytest.mark.slow  # thorough tier: benchmarks/thorough_tests.py (the README's command leaves it out for time)
def test_run_file_is_labelled_data_for_xarray(tmp_path):
    xr = pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")
    path = tmp_path / "e.h5"
    rc, out, err = invoke("run", "exp6_inert", "--set", "numerics.dx=32e-3", "--set", "run.t_end=1e-3",
                          "--set", "run.n_snapshots=2", "--set", "run.records_per_snapshot=4", "--out", path, "--json")
    assert rc == 0, err
    rec = xr.open_dataset(path, group="records", engine="h5netcdf")
    snap = xr.open_dataset(path, group="snapshots", engine="h5netcdf")
    sens = xr.open_dataset(path, group="sensors", engine="h5netcdf")
    s = json.loads(out)
    assert rec.sizes["t"] == 9 and rec.sizes["sensor"] == 8
    assert snap.sizes == {"t": 3, "particle": s["particles"], "parcel": s["cloud_particles"]}
    assert rec["p_sensors"].dims == ("t", "sensor") and snap["rho"].dims == ("t", "particle")
    assert snap["dust_T"].dims == ("t", "parcel")
    for ds in (rec, snap, sens):
        for name, v in ds.variables.items():
            assert "units" in v.attrs and "long_name" in v.attrs, name
    assert rec["p_sensors"].attrs["units"] == "Pa" and snap["rho"].attrs["units"] == "kg/m^3"
    from diffsph.io.runfile import read_result
    from diffsph.scenes import load_scene

    # label-based selection: the pressure at the end wall at t = 0 is the driven gas's
    assert float(rec["p_sensors"].isel(t=0, sensor=-1)) == load_scene("exp6_inert")["right"]["p"]

    new = read_result(path)
    assert new["format_version"] == 2 and "particle" not in new["snapshots"] and "sensor" not in new["records"]
    # an old (version 1) file: the same datasets without scales
    old = tmp_path / "old.h5"
    with h5py.File(path) as f, h5py.File(old, "w") as g:
        for k, v in f.attrs.items():
            g.attrs[k] = v
        g.attrs["format_version"] = 1

        def copy(name, obj):
            if isinstance(obj, h5py.Group):
                g.require_group(name).attrs.update(dict(obj.attrs))
            elif name.rsplit("/", 1)[-1] not in ("particle", "parcel", "sensor"):
                d = g.create_dataset(name, data=obj[()])
                d.attrs["units"] = obj.attrs.get("units", "")
        f.visititems(copy)
    back = read_result(old)
    assert back["format_version"] == 1
    for grp in ("records", "snapshots"):
        assert sorted(back[grp]) == sorted(new[grp])
        for k in new[grp]:
            np.testing.assert_array_equal(back[grp][k], new[grp][k])
