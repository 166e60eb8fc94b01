"""The fit driver: fit configs, bad inputs (exit 2, no output file), the frozen burn ODE, curve
sampling, grid axes, and ``diffsph fit`` / ``diffsph grid`` end to end (JSON, HDF5, resume, Ctrl-C).

The end-to-end tests run experiment 6 at the coarse *test resolution* (dx = 16 mm, about 1/4 of the
steps of the shipped configs) in frozen mode; the inert history is cached on disk for the session
(``DIFFSPH_CACHE``) and shared with tests/test_fit_modes.py and tests/test_notebooks.py.
The curves in fitting/data are synthetic (fitting/README.md): the measured ones are not public.
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from diffsph import cli
from diffsph.cli import fit as cli_fit
from diffsph.base.errors import ConfigError
from diffsph.fit import driver, grid
from diffsph.fit import config as fitconfig
from diffsph.fit.data import load_curve

ROOT = Path(__file__).resolve().parents[1]
FITTING = ROOT / "fitting"
TEST_DX = "numerics.dx=16e-3"
#: a fit config at the test resolution; {curve} and {extra} are filled in
CONFIG = """
[fit]
mode = "frozen"
burn_model = "oh"
window = [-0.5e-3, 3.5e-3]
exposure = 40e-6
fit_baseline = true
overrides = ["{dx}"]
{fit_extra}

[burn]
preset = "test3"
ignition = "smooth"
width = 5.0

[params.c2]
init = 0.0139e-3
bounds = [1e-7, 1e-3]
scale = "log"

[params.T_ign]
init = 718.0
bounds = [650.0, 820.0]

[optimizer]
max_iter = 30
{extra}

[[experiment]]
name = "exp6"
scene = "exp6_inert"
curve = "{curve}"
"""


@pytest.fixture(scope="session", autouse=True)
def fit_cache(tmp_path_factory):
    """One on-disk cache of inert histories for every fit test module of the session."""
    d = tmp_path_factory.getbasetemp() / "diffsph-fit-cache"
    d.mkdir(exist_ok=True)
    old = os.environ.get("DIFFSPH_CACHE")
    os.environ["DIFFSPH_CACHE"] = str(d)
    yield d
    if old is None:
        os.environ.pop("DIFFSPH_CACHE", None)
    else:
        os.environ["DIFFSPH_CACHE"] = old


def write_config(tmp_path, curve=None, extra="", fit_extra="", name="fit.toml", dx=TEST_DX):
    curve = curve or str(FITTING / "data" / "exp6_synthetic.csv")
    p = tmp_path / name
    p.write_text(CONFIG.format(curve=curve, extra=extra, fit_extra=fit_extra, dx=dx))
    return p


@contextlib.contextmanager
def wired():
    """``diffsph fit`` / ``diffsph grid`` registered the way cli.py will register them."""
    saved = dict(cli.COMMANDS)
    cli.COMMANDS["fit"] = (cli_fit.FIT_HELP, cli_fit.add_fit_arguments, cli_fit.run_fit)
    cli.COMMANDS["grid"] = (cli_fit.GRID_HELP, cli_fit.add_grid_arguments, cli_fit.run_grid)
    try:
        yield
    finally:
        cli.COMMANDS.clear()
        cli.COMMANDS.update(saved)


def invoke(*argv):
    out, err = io.StringIO(), io.StringIO()
    with wired(), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli.main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


# --------------------------------------------------------------------------------------------- configs

@pytest.mark.parametrize("name", ["exp6", "exp6_kv", "exp28", "exp29", "exp30", "joint"])
def test_shipped_configs_and_data_validate(name):
    fc = fitconfig.load_fit_config(FITTING / f"{name}.toml")
    if name == "exp28":
        # its frozen optimum leads the polish into the second basin: coupled only, from a coupled grid's
        # basins (docs/fitting.md, exp28)
        assert fc.mode == "coupled" and fc.start["method"] == "grid" and fc.start["starts"] >= 2
    else:
        assert fc.mode == "frozen+coupled"
    space = fc.param_space()
    assert np.all((space.theta0 > space.lo) & (space.theta0 < space.hi))
    for e in fc.experiments:
        c = load_curve(e.curve)
        assert c.sigma is not None and c.n >= 100
        assert c.t[0] <= fc.fit["window"][0] and c.t[-1] >= fc.fit["window"][1]
        text = Path(e.curve).read_text()
        assert text.startswith("# SYNTHETIC")  # provenance travels with the file
        meta = json.loads(Path(e.curve).with_suffix(".json").read_text())
        assert meta["synthetic"] is True and meta["true_parameters"]
    if name == "joint":
        assert space.names == ("c2", "Ea2", "T_ign[0]", "T_ign[1]", "T_ign[2]", "T_ign[3]")
        # per-experiment T_ign starts at each experiment's Table 3 value
        np.testing.assert_array_equal(space.theta0[2:], [718.0, 792.0, 800.0, 792.0])


def test_config_defaults_aliases_and_overrides(tmp_path):
    p = write_config(tmp_path)
    fc = fitconfig.load_fit_config(p, ["optimizer.max_iter=7", "fit.mode=coupled", "params.T_ign.init=720"])
    assert fc.optimizer["max_iter"] == 7 and fc.mode == "coupled"
    assert fc.params[1].init == 720.0 and fc.params[1].shared  # one experiment: T_ign shared
    assert fc.params[0].scale == "log" and fc.params[1].scale == "linear"
    # the preset is expanded into fixed values; the free ones start from the config
    assert fc.burn["Ea2"] == pytest.approx(30.85e3) and fc.burn["K"] == pytest.approx(400e4)
    assert fc.T_low() == 650.0
    # the LM options reach minimize: broyden off by default, on by override
    fc0 = fitconfig.load_fit_config(p)  # mode "frozen": a frozen first stage
    assert driver._options("lm", fc0.optimizer) == {"lambda0": 0.3, "speculate": True, "broyden": False}
    assert driver._options("lm", fc0.polish)["lambda0"] == 1.0
    # a coupled first stage takes the polish's damping unless the config sets it
    assert fitconfig.load_fit_config(p, ['fit.mode="coupled"']).optimizer["lambda0"] == 1.0
    assert fitconfig.load_fit_config(p, ['fit.mode="coupled"', "optimizer.lambda0=0.2"]).optimizer["lambda0"] == 0.2
    fc_b = fitconfig.load_fit_config(p, ["optimizer.broyden=true"])
    assert driver._options("lm", fc_b.optimizer)["broyden"] is True
    text = p.read_text().replace("[params.c2]", "[params.E_a2]\ninit = 3.0e4\nbounds = [1e4, 5e4]\n\n[params.c2]")
    p.write_text(text)
    fc = fitconfig.load_fit_config(p)
    assert fc.names == ("Ea2", "c2", "T_ign")


def _bad_curve(tmp_path, body):
    c = tmp_path / "bad.csv"
    c.write_text("time_s,intensity\n" + body)
    return c


GOOD_ROWS = "".join(f"{-1e-3 + k * 5e-5},{1.0 + k % 3}\n" for k in range(120))


@pytest.mark.parametrize("case, needle", [
    ("unknown_param", "unknown parameter 'Tign'"),
    ("init_outside", "init 900 lies outside bounds [650, 820]"),
    ("bounds_reversed", "params.T_ign.bounds"),
    ("unknown_key", "unknown key optimizer.maxiter"),
    ("bad_mode", "fit.mode = 'fast' is not one of"),
    ("bad_scene", "unknown scene"),
    ("no_experiment", "no [[experiment]]"),
    ("missing_curve", "file not found"),
    ("non_numeric", "bad.csv:3:"),
    ("nan", "bad.csv:4:"),
    ("non_increasing", "bad.csv:5:"),
    ("too_few", "at least 5"),
    ("window_outside", "lies outside the data"),
    ("log_nonpositive", "needs bounds > 0"),
    ("per_exp_count", "one value or 1"),
])
def test_bad_inputs_exit_2_without_output(tmp_path, case, needle):
    curve, extra, text = None, "", None
    if case in ("non_numeric", "nan", "non_increasing", "too_few", "window_outside"):
        body = {
            "non_numeric": "0.0,1\n1e-4,abc\n" + GOOD_ROWS,
            "nan": "0.0,1\n1e-4,2\nnan,3\n" + GOOD_ROWS,
            "non_increasing": "0.0,1\n1e-4,2\n2e-4,3\n1e-4,4\n",
            "too_few": "0.0,1\n1e-4,2\n",
            "window_outside": "".join(f"{1.0 + k * 1e-3},{k}\n" for k in range(20)),
        }[case]
        curve = str(_bad_curve(tmp_path, body))
    if case == "missing_curve":
        curve = str(tmp_path / "nope.csv")
    p = write_config(tmp_path, curve=curve)
    text = p.read_text()
    edits = {
        "unknown_param": ("[params.T_ign]", "[params.Tign]"),
        "init_outside": ("init = 718.0", "init = 900.0"),
        "bounds_reversed": ("bounds = [650.0, 820.0]", "bounds = [820.0, 650.0]"),
        "unknown_key": ("max_iter = 30", "maxiter = 30"),
        "bad_mode": ('mode = "frozen"', 'mode = "fast"'),
        "bad_scene": ('scene = "exp6_inert"', 'scene = "exp66_inert"'),
        "no_experiment": ("[[experiment]]", "[experimentx]"),
        "log_nonpositive": ("bounds = [1e-7, 1e-3]", "bounds = [0.0, 1e-3]"),
        "per_exp_count": ("init = 718.0", "init = [718.0, 720.0]\nshared = false"),
    }
    if case in edits:
        a, b = edits[case]
        assert a in text
        text = text.replace(a, b)
        if case == "no_experiment":
            text = text.split("[experimentx]")[0]
        p.write_text(text)
    out = tmp_path / "fit.h5"
    rc, o, e = invoke("fit", p, "--out", out, "--json")
    assert rc == 2, (rc, o, e)
    lines = e.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("diffsph: error: "), e
    assert needle in lines[0], lines[0]
    assert o == ""
    assert not out.exists() and not [q for q in tmp_path.iterdir() if q.name.startswith(".")]  # no temp file left


def test_bad_grid_arguments_exit_2(tmp_path):
    p = write_config(tmp_path)
    for arg, needle in [("T_ign=700:800", "NAME=LO:HI:N"), ("Tx=1:2:3", "unknown parameter"),
                        ("c2=0:1e-3:5:log", "LO > 0"), ("T_ign=800:700:5", "LO < HI")]:
        rc, o, e = invoke("grid", p, "--param", arg, "--out", tmp_path / "g.h5")
        assert rc == 2 and needle in e, (arg, e)
        assert not (tmp_path / "g.h5").exists()
    rc, o, e = invoke("grid", p, "--out", tmp_path / "g.h5")
    assert rc == 2 and "--param" in e


def test_grid_axis_values():
    a = grid.parse_axis("E_a2=2e4:4e4:3")
    assert a.name == "Ea2" and not a.log
    np.testing.assert_allclose(a.values, [2e4, 3e4, 4e4])
    b = grid.parse_axis("c2=1e-6:1e-4:3:log")
    np.testing.assert_allclose(b.values, [1e-6, 1e-5, 1e-4])
    c = grid.parse_axis("T_ign[2]=700:760:4")
    assert c.field == "T_ign" and c.experiment == 2
    with pytest.raises(ConfigError):
        grid.parse_axis("c2=1:2:0")


# --------------------------------------------------------------------------------------------- numerics

def test_sample_curve_exposure_average():
    import jax.numpy as jnp

    from diffsph.fit.experiment import sample_curve

    dt, t0 = 1e-6, 1e-3
    g = t0 + dt * np.arange(2001)
    I = jnp.asarray(np.sin(2e3 * g) + 2.0)
    t = np.array([1.2e-3, 1.5e-3, 2.5e-3])
    e = 40e-6
    exact = 2.0 + (np.cos(2e3 * (t - e / 2)) - np.cos(2e3 * (t + e / 2))) / (2e3 * e)
    np.testing.assert_allclose(np.asarray(sample_curve(I, t0, dt, t, e)), exact, rtol=1e-6)
    np.testing.assert_allclose(np.asarray(sample_curve(I, t0, dt, t, 0.0)), np.sin(2e3 * t) + 2, rtol=1e-6)
    # nothing burns before the grid starts: a frame straddling the start averages in zeros
    Iz = jnp.ones(11)
    v = float(sample_curve(Iz, 0.0, 1.0, np.array([0.0]), 2.0)[0])
    assert v == pytest.approx(0.5)


def _const_hist(n, M, Td, Tg, Re):
    import jax.numpy as jnp

    f = lambda v: jnp.full((n, M), v)  # noqa: E731
    return (f(Td), f(Tg), f(Re), f(1e-3)), jnp.full((M,), 2.0)


def test_frozen_ode_exact_for_constant_oh_rate():
    """O&H at constant inputs and Re = 0 (Re follows the shrinking diameter otherwise): dm/dt = -k m, which
    the exponential step integrates exactly."""
    from diffsph.burn.rates import BurnParams, BurnSettings
    from diffsph.fit.frozen import frozen_parcels

    p = BurnParams(c2=1e-5, Ea2=30.85e3, T_ign=700.0)
    bs = BurnSettings(model="diff_oh", smooth=True, width=5.0)
    dt, n = 5e-6, 400
    hist = _const_hist(n, 3, 900.0, 950.0, 0.0)
    R, m = frozen_parcels(hist, p, bs, 40e-6, 2700.0, dt)
    g = 1.0 / (1.0 + math.exp(-(900.0 - 700.0) / 5.0))
    tau = 1e-5 * math.exp(30.85e3 / (8.314462618 * 950.0))
    k = g * 3.0 / tau
    t = dt * np.arange(n)
    np.testing.assert_allclose(np.asarray(m[:, 0]), 2.0 * np.exp(-k * t), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(R[:, 0]), k * 2.0 * np.exp(-k * t), rtol=1e-12)


def test_frozen_ode_second_order_for_kv_d2_law():
    """K&V with the shrinking diameter and Re ~ d: a closed form exists; the Heun step converges at order 2."""
    from diffsph.burn.rates import BurnParams, BurnSettings
    from diffsph.fit.frozen import frozen_parcels

    p = BurnParams(K=22e4, T_ign=300.0)
    bs = BurnSettings(model="diff_kv", smooth=False, width=0.0)
    d0, Re0, T_end = 40e-6, 0.0, 0.1e-3
    tau = 22e4 * d0**2
    # Re = 0: dm/dt = -3 m0 x^(1/3) / tau  ->  x(t) = (1 - 2 t / tau)^(3/2)
    errs = []
    for n in (50, 100, 200):
        dt = T_end / (n - 1)
        _, m = frozen_parcels(_const_hist(n, 1, 900.0, 900.0, Re0), p, bs, d0, 2700.0, dt)
        x_exact = (1 - 2 * T_end / tau) ** 1.5
        errs.append(abs(float(m[-1, 0]) / 2.0 - x_exact))
    order = math.log2(errs[0] / errs[1]), math.log2(errs[1] / errs[2])
    assert min(order) > 1.8, (errs, order)


# --------------------------------------------------------------------------------------------- end to end

@pytest.fixture(scope="module")
def fit_run(tmp_path_factory):
    """One frozen-mode fit through the CLI at the test resolution (--json --out)."""
    d = tmp_path_factory.mktemp("fit")
    p = write_config(d)
    out = d / "fit.h5"
    rc, o, e = invoke("fit", p, "--json", "--out", out)
    assert rc == 0, e
    return dict(dir=d, config=p, out=out, report=json.loads(o), err=e)


def test_fit_json_report(fit_run):
    r = fit_run["report"]
    for k in ("params", "stderr", "correlation", "loss", "iterations", "forward_evals", "wall_s", "converged", "mode"):
        assert k in r, k
    assert r["mode"] == "frozen" and r["converged"] is True
    assert set(r["params"]) == {"c2", "T_ign"} and set(r["stderr"]) == {"c2", "T_ign"}
    assert all(v > 0 for v in r["stderr"].values())
    C = np.asarray(r["correlation"])
    assert C.shape == (2, 2) and np.allclose(np.diag(C), 1.0) and abs(C[0, 1]) < 1
    assert r["forward_evals"] >= r["iterations"] > 0
    e6 = r["experiments"]["exp6"]
    assert 5.3e-3 < e6["t_reflection_s"] < 5.7e-3 and e6["tau_b2_cloud_s"] > 0
    assert 650 < r["params"]["T_ign"] < 820


def test_fit_converges_by_a_statistical_test_and_reports_the_number(fit_run):
    r = fit_run["report"]
    c = r["convergence"]
    assert c["converged"] is True and c["reason"] in ("gn_step", "chi2_decrease") and c["reason"] == r["reason"]
    assert c["value"] <= c["threshold"] and c["jacobian"].startswith("central differences")
    assert r["stages"]["frozen"]["convergence"]["reason"] == c["reason"]


@pytest.mark.slow  # thorough tier: benchmarks/thorough_tests.py (the README's command leaves it out for time)
def test_fit_cut_off_by_max_iter_reports_converged_false(fit_run):
    """A fit stopped by its iteration budget is a failure: converged false, in the JSON and printed."""
    rc, o, e = invoke("fit", fit_run["config"], "--json", "--set", "optimizer.max_iter=1")
    assert rc == 0, e
    r = json.loads(o)
    assert r["converged"] is False and r["reason"] == "max_iter"
    c = r["convergence"]
    assert c["converged"] is False and c["reason"] == "max_iter"
    assert c["gn_step_stderr"] > 0.1 and c["dchi2_pred"] > 0.01  # the numbers that missed the test
    rc, o, e = invoke("fit", fit_run["config"], "--set", "optimizer.max_iter=1", "--no-progress")
    assert rc == 0 and "NOT converged" in o and "convergence: FAILED: stopped at the iteration budget" in o


def test_fit_with_a_grid_start_reports_it_and_reaches_the_same_optimum(fit_run):
    rc, o, e = invoke("fit", fit_run["config"], "--json", "--set", 'start.method="grid"', "--set", "start.points=5")
    assert rc == 0, e
    r = json.loads(o)
    st = r["start"]
    assert st["mode"] == "frozen" and st["n_points"] == 25 and st["basins"] and r["converged"]
    assert st["basins"][0]["loss"] >= r["loss"]
    for n, v in fit_run["report"]["params"].items():
        assert abs(r["params"][n] - v) < 0.1 * fit_run["report"]["stderr"][n], n


def test_fit_output_file_and_resume(fit_run):
    from diffsph.fit.fitfile import read_fit_file

    f = read_fit_file(fit_run["out"])
    assert f["status"] == "ok" and f["report"]["params"] == fit_run["report"]["params"]
    assert f["stages"]["frozen"]["done"]
    assert "model" in f["experiments"]["exp6"] and f["result"]["stderr"].shape == (2,)
    # resuming a finished fit re-evaluates its end point and reports the same fit
    rc, o, e = invoke("fit", fit_run["config"], "--json", "--resume", fit_run["out"], "--out", fit_run["dir"] / "r.h5")
    assert rc == 0, e
    r = json.loads(o)
    assert r["iterations"] == fit_run["report"]["iterations"]
    for k, v in fit_run["report"]["params"].items():
        assert r["params"][k] == pytest.approx(v, rel=1e-10)
    # a different fit refuses the file
    other = write_config(fit_run["dir"], name="other.toml")
    other.write_text(other.read_text().replace("bounds = [650.0, 820.0]", "bounds = [640.0, 820.0]"))
    rc, o, e = invoke("fit", other, "--resume", fit_run["out"])
    assert rc == 2 and "different fit" in e


@pytest.fixture(scope="module")
def problem(fit_run):
    """A prepared Problem of the same config (its compiled evaluators are reused by the tests below)."""
    from diffsph.fit import driver

    fc = fitconfig.load_fit_config(fit_run["config"])
    return fc, driver.Problem(fc).prepare()


def test_interrupt_saves_best_and_resume_finishes(fit_run, problem, tmp_path):
    """Ctrl-C (a KeyboardInterrupt in the loop) ends cleanly with the best point saved; --resume continues
    to the same optimum as the uninterrupted fit."""
    from diffsph.fit import driver

    fc, prob = problem
    out = tmp_path / "int.h5"
    calls = []

    def cb(info):
        calls.append(info.iteration)
        if info.iteration == 2:
            raise KeyboardInterrupt

    o = driver.run_fit(fc, out=out, callback=cb, problem=prob)
    assert o.status == "interrupted" and o.exit_code == 130
    f = driver.read_fit_file(out)
    assert f["status"] == "interrupted" and not f["stages"]["frozen"]["done"]
    assert f["stages"]["frozen"]["checkpoint"]["iterations"] == 2
    o2 = driver.run_fit(fc, out=out, resume=out, problem=prob)
    assert o2.status == "ok" and o2.report["converged"]
    for k, v in fit_run["report"]["params"].items():
        assert o2.report["params"][k] == pytest.approx(v, rel=1e-6)


def test_nonfinite_simulation_ends_cleanly(fit_run, tmp_path):
    """A model that returns NaN: the fit stops with reason 'nonfinite', exit code 3, best point kept."""
    from diffsph.fit import driver

    fc = fitconfig.load_fit_config(fit_run["config"])
    prob = driver.Problem(fc).prepare()
    prob._res.clear()
    real = prob.residual_fn("frozen")
    z1 = float(prob.space.z0()[1])

    def poisoned(z, data):
        import jax.numpy as jnp

        r, aux = real(z, data)
        return jnp.where(jnp.abs(z[1] - z1) > 1e-9, jnp.nan, 1.0) * r, aux

    prob._res[("frozen", "step")] = poisoned
    o = driver.run_fit(fc, problem=prob, out=tmp_path / "nan.h5")
    assert o.status == "nonfinite" and o.exit_code == 3
    assert driver.read_fit_file(tmp_path / "nan.h5")["status"] == "nonfinite"
    np.testing.assert_allclose(o.result.z, prob.space.z0())


def test_grid_cli_landscape(fit_run):
    d = fit_run["dir"]
    out = d / "g.h5"
    rc, o, e = invoke("grid", fit_run["config"], "--param", "T_ign=700:760:13", "--param", "c2=3e-6:1e-4:9:log",
                      "--batch-size", "40", "--out", out, "--json")
    assert rc == 0, e
    s = json.loads(o)
    assert s["n_points"] == 117 and s["shape"] == [13, 9] and s["finite"] == 117
    g = grid.read_grid_file(out)
    assert g["loss"].shape == (13, 9) and g["experiments"]["exp6"]["curves"].shape[0] == 117
    assert (d / "g.png").stat().st_size > 1000
    # the grid's best point lies next to the fitted optimum
    best = s["best"]["params"]
    fit = fit_run["report"]["params"]
    assert abs(best["T_ign"] - fit["T_ign"]) <= 5.0 + 1e-9
    assert abs(math.log(best["c2"] / fit["c2"])) <= math.log(1e-4 / 3e-6) / 8 + 1e-9
    # the grid loss at the fitted point's neighbours is not below the fitted loss
    assert np.nanmin(g["loss"]) >= fit_run["report"]["loss"] - 1e-6 * fit_run["report"]["loss"]


def test_grid_default_batch_is_1024_points_in_frozen_mode(fit_run):
    """Without --batch-size a frozen grid goes in batches of up to 1024 points (one batch here, 17 x 17),
    with the same losses as batches of 40."""
    axes = ["--param", "T_ign=700:760:17", "--param", "c2=3e-6:1e-4:17:log", "--no-curves", "--json"]
    rc, o, e = invoke("grid", fit_run["config"], *axes)
    assert rc == 0, e
    s = json.loads(o)
    assert s["n_points"] == 289 and s["batch_size"] == 289
    rc, o2, e = invoke("grid", fit_run["config"], *axes, "--batch-size", "40")
    assert rc == 0, e
    assert json.loads(o2)["batch_size"] == 40
    b40 = json.loads(o2)["best"]
    assert b40["index"] == s["best"]["index"]
    assert b40["loss"] == pytest.approx(s["best"]["loss"], rel=1e-12)  # batching changes round-off only


def test_curve_from_hdf5_group_relative_to_config(tmp_path):
    """A config's curve may be an HDF5 group (file.h5:/group), relative to the config file."""
    import h5py

    from diffsph.fit import driver

    c = load_curve(FITTING / "data" / "exp6_synthetic.csv")
    (tmp_path / "data").mkdir()
    with h5py.File(tmp_path / "data" / "cam.h5", "w") as f:
        g = f.create_group("run1")
        g["time_s"], g["intensity"], g["sigma"] = c.t, c.y, c.sigma
    p = write_config(tmp_path, curve="data/cam.h5:/run1")
    prob = driver.Problem(fitconfig.load_fit_config(p))
    e = prob.experiments[0]
    assert e.curve.source.endswith("cam.h5:/run1")
    keep = (c.t >= -0.5e-3) & (c.t <= 3.5e-3)
    np.testing.assert_array_equal(e.curve.y, c.y[keep])
    assert prob.sigma_known and prob.n_linear == 2


@pytest.mark.slow  # thorough tier: benchmarks/thorough_tests.py (the README's command leaves it out for time)
def test_fit_reports_profile_likelihood_intervals_when_asked(tmp_path):
    """[uncertainty] profile = true: each parameter gets a profile interval that brackets the
    optimum, whose rise of the loss at its ends is the 1-sigma Delta (0.5 with sigma given)."""
    p = write_config(tmp_path, extra="\n[uncertainty]\nprofile = true\n")
    rc, o, e = invoke("fit", p, "--json")
    assert rc == 0, e
    r = json.loads(o)
    for n in ("c2", "T_ign"):
        pr = r["profile"][n]
        assert pr["lower"] < r["params"][n] < pr["upper"]
        assert r["stderr_profile"][n] == pytest.approx(0.5 * (pr["upper"] - pr["lower"]))
        # the sampled profile straddles the Delta it was asked to reach, on both sides
        d = [q[1] for q in pr["points"]]
        assert min(d) < 0.5 <= max(d) and pr["delta"] == 0.5
        assert pr["evals"] > 0
    # the human report prints the intervals
    rc, o, e = invoke("fit", p)
    assert rc == 0 and "profile-likelihood 1-sigma interval" in o
