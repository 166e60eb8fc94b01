"""The command line's contract under generated bad input (issue 17): every case exits 0, 2 or 3; a 2 or
3 prints exactly one stderr line, ``diffsph: error: ...``; and no case leaves a file behind.

Over 200 cases are generated (seeded, so a failure reproduces) for ``run``, ``show``, ``export``,
``plot``, ``fit``, ``grid`` and ``ignition``: non-finite numbers, wrong types, out-of-range and huge
values, empty values and names, bad files (missing, a directory, empty, text, the wrong kind of diffsph
file) and bad option combinations. Everything runs in-process (``diffsph.cli.main(argv)`` with stdout
and stderr captured). A case that passes every check reaches the point where the real work would start
-- the run (``host.api.run``), the inert histories of a fit or grid (``fit.driver.prepare_problem``) --
which is replaced by a stub raising :class:`WouldRun`: such a case counts as accepted (exit 0) and is
checked for files up to there. Only ``export`` and ``plot`` do their (cheap) work on a real run file
made once.
"""
from __future__ import annotations

import contextlib
import io
import os
import random
import socket
from pathlib import Path

import pytest

from diffsph import cli
from diffsph.cli import fit as cli_fit
from diffsph.cli import ignition as cli_ignition
from diffsph.cli import run as cli_run
from diffsph.fit import driver

ROOT = Path(__file__).resolve().parents[1]
FIT_CFG = ROOT / "fitting" / "exp6.toml"
DX16 = "--set", 'fit.overrides=["numerics.dx=16e-3"]'


class WouldRun(Exception):
    """Raised where an accepted case would start its expensive work."""


def _stub(*a, **k):
    raise WouldRun()


#: values a user (or a script) can put after ``=``: non-finite, huge, tiny, negative, zero, wrong types, empty
BAD_VALUES = ["inf", "-inf", "nan", "+nan", "1e300", "-1e300", "1e-300", "0", "-1", "-0.0", "3", '""', '"abc"',
              "abc", "[]", "[1, 2]", '["a"]', "true", "false", "{a = 1}", "", "1e9", "2147483648", "0.5"]

#: scene keys of a riemann scene, the fuzzed ``--set`` targets of ``run``/``show``
SCENE_KEYS = ["run.t_end", "run.n_snapshots", "run.records_per_snapshot", "left.p", "left.rho", "left.u", "right.p",
              "right.rho", "domain.x_max", "domain.x_min", "domain.x_membrane", "gas.gamma", "gas.R", "numerics.dx",
              "numerics.particles", "numerics.cfl", "numerics.eta", "numerics.kernel", "numerics.scheme",
              "numerics.dtype", "numerics.stencil", "numerics.refine", "sensors.positions", "scene.kind",
              "cloud.T0", "cloud.enabled", "burn.model", "burn.time_reference", "nosuch.key", "run.nosuch", "run",
              ".t_end", "run.t_end.extra"]

#: fit-config keys fuzzed with ``--set``
FIT_KEYS = ["fit.mode", "fit.window", "fit.exposure", "fit.history_dt", "fit.time_reference", "fit.burn_model",
            "fit.overrides", "optimizer.max_iter", "optimizer.tol", "optimizer.method", "optimizer.lambda0",
            "polish.max_iter", "params.c2.init", "params.c2.bounds", "params.T_ign.init", "params.c2.scale",
            "burn.width", "burn.preset", "burn.c2", "uncertainty.kind", "nosuch.key", "experiment.name"]

GRID_PARAMS = ["T_ign=700:760:5", "T_ign=nan:760:5", "T_ign=700:inf:5", "T_ign=760:700:5", "T_ign=700:760:0",
               "T_ign=700:760:-3", "T_ign=700:760:abc", "c2=0:1e-4:5:log", "c2=-1:1e-4:5", "c2=1e-6:1e-4:5:cubic",
               "nosuch=1:2:3", "=1:2:3", "", "T_ign", "T_ign=1:2", "T_ign[7]=700:760:3", "c2=1e-300:1e300:4:log"]


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _launches():
    """Bad multi-process launches of ``grid`` (and one good one-process launch): refused before JAX's runtime
    starts -- a coordinator nobody runs (process 1) or nobody joins (process 0) after a short timeout."""
    nobody = f"127.0.0.1:{_free_port()}"
    two = ["--num-processes", "2"]
    at = [*two, "--coordinator", nobody]
    bad = [["--num-processes", "0"], ["--num-processes", "-3"], ["--num-processes", "abc"], two,
           [*at, "--process-id", "2"], [*at, "--process-id", "-1"], [*at, "--process-id", "1.5"], ["--process-id", "0"],
           ["--coordinator", nobody], ["--distributed"], ["--distributed", "--process-id", "1"],
           [*at, "--process-id", "1", "--connect-timeout", "0.3"], [*at, "--process-id", "0", "--connect-timeout", "0.3"]]
    bad += [[*two, "--process-id", "1", "--coordinator", c] for c in ("nohost", "h:0", "h:99999", ":61234", "", "h:p")]
    bad += [[*at, "--process-id", "1", "--connect-timeout", t] for t in ("nan", "inf", "0", "-1", "abc")]
    return bad + [["--num-processes", "1"]]


def _cases(run_file: Path, fit_like: Path, text: Path, empty: Path, d: Path):
    rng = random.Random(17)
    cases = []
    for _ in range(60):
        k, v = rng.choice(SCENE_KEYS), rng.choice(BAD_VALUES)
        cases.append(["run", "sod", "--set", f"{k}={v}", "--out", str(d / "o.h5")])
    for _ in range(30):
        k, v = rng.choice(SCENE_KEYS), rng.choice(BAD_VALUES)
        cases.append(["show", rng.choice(["sod", "exp6", "nosuch", str(text), str(empty), ""]), "--set", f"{k}={v}"])
    for bad in ["", "   ", str(d), "/proc/x.h5", "/dev/full", str(d / "missing" / "x.h5"), "/", str(text)]:
        cases.append(["run", "sod", "--out", bad])
    for t in ["nan", "inf", "-inf", "1e300", "-1", "abc", "", "0.02"]:
        cases.append(["export", str(run_file), "--time", t])
        cases.append(["export", str(run_file), "--sensors", "--time", t])
        cases.append(["plot", str(run_file), "--outdir", str(d / "p"), "--time", t])
    for f in [str(d / "nosuch.h5"), str(d), str(text), str(empty), str(fit_like), ""]:
        cases.append(["export", f])
        cases.append(["plot", f, "--outdir", str(d / "p")])
    for a in [["--phase", "plasma"], ["--curve", "nosuch"], ["--phase", "dust"], ["--curve", "intensity"],
              ["--sensors", "--curve", "temperatures"], ["--phase"], ["--bogus"]]:
        cases.append(["export", str(run_file), *a])
    for a in [["--format", "gif"], ["--format", ""], ["--outdir", str(text)], ["--outdir", str(d / "a" / "b")],
              ["--fit", str(run_file)], ["--format"], ["--format", "svg"]]:
        cases.append(["plot", str(run_file), *a] + (["--outdir", str(d / "p")] if "--outdir" not in a else []))
    for _ in range(45):
        k, v = rng.choice(FIT_KEYS), rng.choice(BAD_VALUES)
        cases.append(["fit", str(FIT_CFG), *DX16, "--set", f"{k}={v}", "--out", str(d / "f.h5")])
    for c in [str(d / "nosuch.toml"), str(d), str(text), str(empty), str(run_file), ""]:
        cases.append(["fit", c, "--out", str(d / "f.h5")])
    for bad in ["/proc/f.h5", "/dev/full", str(d / "missing" / "f.h5"), ""]:
        cases.append(["fit", str(FIT_CFG), *DX16, "--out", bad])
    cases.append(["fit", str(FIT_CFG), *DX16, "--resume", str(run_file)])
    cases.append(["fit", str(FIT_CFG), *DX16, "--resume", str(d / "nosuch.h5")])
    for _ in range(18):
        ps = [a for p in rng.sample(GRID_PARAMS, rng.choice([1, 2])) for a in ("--param", p)]
        cases.append(["grid", str(FIT_CFG), *DX16, *ps, "--out", str(d / "g.h5")])
    for b in ["0", "-1", "nan", "abc", "1e300"]:
        cases.append(["grid", str(FIT_CFG), *DX16, "--param", "T_ign=700:760:5", "--batch-size", b])
    for a in [["--png", str(d / "g.gif")], ["--png", "/proc/g.png"], ["--mode", "hot"], [], ["--restart"]]:
        cases.append(["grid", str(FIT_CFG), *DX16, "--param", "T_ign=700:760:5", *a])
    for a in _launches():
        cases.append(["grid", str(FIT_CFG), *DX16, "--param", "T_ign=700:760:5", "--out", str(d / "g.h5"), *a])
    for a in [["--observed-time", "nan"], ["--observed-time", "inf"], ["--observed-time", "-1"],
              ["--observed-time", "1e300"], ["--step", "0"], ["--step", "-2"], ["--step", "1.5"], ["--step", "abc"],
              ["--set", "cloud.T0=inf"], ["--set", "cloud.theta_d=2"], ["--set", "burn.model=oh"],
              ["--set", "run.t_end=1e300"]]:
        cases.append(["ignition", "exp6_inert", "--set", "numerics.dx=16e-3", *a])
    cases.append(["ignition", "sod"])
    cases.append(["ignition", "nosuch"])
    for a in [[], ["frobnicate"], ["run"], ["run", "sod", "--set"], ["grid", str(FIT_CFG)], ["--version"]]:
        cases.append(a)
    return cases


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzzfiles")
    run_file = d / "sod.h5"
    rc = cli.main(["run", "sod", "--set", "numerics.particles=60", "--set", "run.t_end=0.02", "--set",
                   "run.n_snapshots=2", "--set", "run.records_per_snapshot=3", "--set", 'sensors.names=["A"]',
                   "--set", "sensors.positions=[0.7]", "--out", str(run_file), "--json"])
    assert rc == 0
    text = d / "notes.txt"
    text.write_text("not a diffsph file\n")
    empty = d / "empty.h5"
    empty.write_bytes(b"")
    import h5py

    fit_like = d / "fitlike.h5"  # a fit file with nothing in it: malformed
    with h5py.File(fit_like, "w") as f:
        f.attrs["format"] = "diffsph-fit"
    return dict(dir=d, run=run_file, text=text, empty=empty, fit_like=fit_like)


def test_generated_bad_inputs_keep_the_contract(files, tmp_path, monkeypatch):
    monkeypatch.setattr(cli_run, "run", _stub)
    monkeypatch.setattr(cli_ignition, "run_scene", _stub)
    monkeypatch.setattr(driver, "prepare_problem", _stub)
    monkeypatch.setenv("DIFFSPH_CACHE", "off")
    for v in ("SLURM_JOB_ID", "OMPI_MCA_orte_hnp_uri", "KUBERNETES_SERVICE_HOST"):  # --distributed finds no cluster
        monkeypatch.delenv(v, raising=False)
    monkeypatch.chdir(tmp_path)
    before = {p for p in files["dir"].rglob("*")}
    cases = _cases(files["run"], files["fit_like"], files["text"], files["empty"], tmp_path)
    assert len(cases) >= 200
    broken, counts = [], {0: 0, 2: 0, 3: 0, "accepted": 0}
    for argv in cases:
        out, err = io.StringIO(), io.StringIO()
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                rc = cli.main(argv)
        except WouldRun:
            rc = "accepted"
        except BaseException as e:  # noqa: BLE001  (any escape is a broken contract)
            broken.append((argv, f"raised {type(e).__name__}: {e}"))
            continue
        counts[rc] = counts.get(rc, 0) + 1
        lines = err.getvalue().strip().splitlines()
        if rc not in (0, 2, 3, "accepted"):
            broken.append((argv, f"exit {rc}"))
        elif rc in (2, 3) and (len(lines) != 1 or not lines[0].startswith("diffsph: error: ")):
            broken.append((argv, f"exit {rc}, stderr {lines!r}"))
        left = [p for p in tmp_path.rglob("*") if not (p.name == "p" or p.parent.name == "p")]
        if rc in (2, 3, "accepted") and left:
            broken.append((argv, f"left {[str(p) for p in left]}"))
        for p in left:
            p.unlink() if p.is_file() else None
        if rc in (2, 3) and (tmp_path / "p").exists() and any((tmp_path / "p").iterdir()):
            broken.append((argv, "left plots"))
        if (tmp_path / "p").exists():
            for q in (tmp_path / "p").iterdir():
                q.unlink()
    assert {p for p in files["dir"].rglob("*")} == before, "a case changed the input files"
    assert not broken, f"{len(broken)} of {len(cases)} cases broke the contract: " + "; ".join(
        f"{' '.join(a)} -> {why}" for a, why in broken[:12])
    # the generator hit every outcome: refused inputs, accepted ones and a few cheap real successes
    assert counts[2] > 150 and counts["accepted"] > 5 and counts[0] > 3, counts
