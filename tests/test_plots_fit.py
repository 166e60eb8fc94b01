"""``diffsph plot`` on fit and grid files (issue 17): the figures are written as SVG (text kept as text)
and read back: the number of panels, the axis labels with their units, the parameter box with values,
units and intervals, the landscape's ellipse. The fit is the frozen exp6 fit at the test resolution
(dx = 16 mm) on the session's cache of inert histories (tests/test_fit_driver.py)."""
from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from test_fit_driver import fit_cache, invoke, write_config  # noqa: F401  (the session's history cache)

SVG = "{http://www.w3.org/2000/svg}"


def svg_axes(path) -> list[list[str]]:
    """The texts of every axes of a matplotlib SVG, one list per axes (``<g id="axes_N">``)."""
    root = ET.parse(path).getroot()
    out = []
    for g in root.iter(f"{SVG}g"):
        if (g.get("id") or "").startswith("axes_"):
            out.append(["".join(t.itertext()).strip() for t in g.iter(f"{SVG}text")])
    return out


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    d = tmp_path_factory.mktemp("fitplot")
    cfg = write_config(d)
    rc, o, e = invoke("fit", cfg, "--json", "--out", d / "fit.h5")
    assert rc == 0, e
    return dict(dir=d, config=cfg, fit=d / "fit.h5", report=json.loads(o))


def test_fit_file_stores_the_start_curve(fitted):
    from diffsph.fit.fitfile import read_fit_file

    f = read_fit_file(fitted["fit"])
    e = f["experiments"]["exp6"]
    assert e["start_model"].shape == e["model"].shape == e["intensity"].shape and e["start_stage"] == "frozen"
    # the fit moved the curve towards the data: its chi^2 is below the start's
    chi = lambda m: float(np.sum(((e["intensity"] - m) / e["sigma"]) ** 2))  # noqa: E731
    assert chi(e["model"]) < chi(e["start_model"])
    assert 2 * fitted["report"]["loss"] == pytest.approx(chi(e["model"]), rel=1e-9)


def test_plot_fit_file_has_data_fit_start_residuals_and_a_parameter_box(fitted, tmp_path):
    rc, o, e = invoke("plot", fitted["fit"], "--outdir", tmp_path, "--format", "svg")
    assert rc == 0, e
    assert o.split() == [str(tmp_path / "fit.svg")]
    axes = svg_axes(tmp_path / "fit.svg")
    assert len(axes) == 3  # one experiment: curve, residuals, parameter box
    curve, resid, box = axes
    assert "intensity [camera units]" in curve and "exp6 (exp6_inert)" in curve
    assert {"data +- sigma", "fit (frozen)", "start (frozen)"} <= set(curve)
    assert "(data - fit) / sigma [1]" in resid and "t after the shock reflection [ms]" in resid
    text = "\n".join(box)
    r = fitted["report"]
    assert f"c2 = {r['params']['c2']:.5g} s +- {r['stderr']['c2']:.2g}" in text
    assert f"T_ign = {r['params']['T_ign']:.5g} K +- {r['stderr']['T_ign']:.2g}" in text
    assert f"reduced chi^2 {r['reduced_chi2']:.3g}" in text
    assert "SYNTHETIC data (exp6), made with" in text and "c2 = 1.1e-05 s" in text and "T_ign = 730 K" in text
    assert "frozen mode" in text


def test_joint_fit_gets_one_column_per_experiment(tmp_path):
    from diffsph.plots.fit import plot_fit

    t = np.linspace(-0.5e-3, 3e-3, 40)
    ex = {n: dict(time_s=t, intensity=np.exp(-t ** 2 / 1e-6) + 0.01, sigma=np.full_like(t, 0.05),
                  model=np.exp(-t ** 2 / 1e-6), start_model=np.exp(-t ** 2 / 2e-6), start_stage="frozen",
                  scene=f"{n}_inert", curve=f"data/{n}_synthetic.csv") for n in ("exp6", "exp28", "exp29")}
    rep = dict(params={"c2": 1.2e-5, "Ea2": 3.1e4, "T_ign[0]": 731.0, "T_ign[1]": 762.0, "T_ign[2]": 768.0},
               stderr={"c2": 1e-6, "Ea2": 900.0, "T_ign[0]": 0.7, "T_ign[1]": 0.8, "T_ign[2]": 0.9},
               profile={"Ea2": dict(lower=2.9e4, upper=3.3e4)}, loss=40.0, reduced_chi2=1.02, dof=110,
               reason="ftol", iterations=9, burn_model="oh", final_stage="coupled", issues=[])
    plot_fit(dict(experiments=ex, report=rep, mode="frozen+coupled", status="ok", config=None), tmp_path / "j.svg")
    axes = svg_axes(tmp_path / "j.svg")
    assert len(axes) == 3 * 2 + 1
    box = "\n".join(axes[-1])
    assert "Ea2 = 31000 J/mol +- 9e+02 (2.9%)" in box and "profile 1-sigma [2.9e+04, 3.3e+04] J/mol" in box
    assert "T_ign[2] = 768 K" in box and "frozen mode" not in box


def test_grid_file_plot_has_units_and_the_fits_ellipse(fitted, tmp_path):
    g = tmp_path / "g.h5"
    rc, o, e = invoke("grid", fitted["config"], "--param", "c2=1e-5:1e-4:9:log", "--param", "T_ign=710:735:7",
                      "--out", g, "--format", "svg", "--json")
    assert rc == 0, e
    s = json.loads(o)
    assert (tmp_path / "g.svg").is_file()
    # the throughput is over the evaluation, timed apart from the compile even in one batch
    assert s["batch_size"] == 63 and s["run_s"] > 0 and s["points_per_s"] == pytest.approx(63 / s["run_s"])
    assert s["compile_s"] + s["run_s"] <= s["wall_s"] + 1e-9
    rc, o, e = invoke("plot", g, "--fit", fitted["fit"], "--outdir", tmp_path / "p", "--format", "svg")
    assert rc == 0, e
    axes = svg_axes(tmp_path / "p" / "landscape.svg")
    assert len(axes) == 2  # the landscape and its colour bar
    main = set(axes[0])
    assert {"c2 [s]", "T_ign [K]", "fit 1 sigma", "fit 2 sigma", "fit", "grid minimum"} <= main
    assert "log10 loss" in axes[1]
    # --fit without a grid file, --time without a run file: refused
    rc, o, e = invoke("plot", fitted["fit"], "--time", "0.001")
    assert rc == 2 and "selects a run file's snapshot" in e


def test_landscape_ellipse_is_the_covariance_contour():
    """The drawn 1-sigma ellipse satisfies (x - c)^T C^-1 (x - c) = 2.30 at every point (linear axes), and
    in ln(theta) on a log axis."""
    from diffsph.plots.landscape import ellipse as _ellipse

    C = np.array([[4e-12, -1e-6], [-1e-6, 0.64]])
    fit = dict(names=["c2", "T_ign"], params={"c2": 2e-5, "T_ign": 720.0}, cov=C)
    x, y = _ellipse(fit, "c2", "T_ign", False, False, 2.30)
    d = np.stack([x - 2e-5, y - 720.0])
    q = np.einsum("in,ij,jn->n", d, np.linalg.inv(C), d)
    np.testing.assert_allclose(q, 2.30, rtol=1e-9)
    x, y = _ellipse(fit, "c2", "T_ign", True, False, 6.18)
    J = np.diag([1 / 2e-5, 1.0])
    d = np.stack([np.log(x / 2e-5), y - 720.0])
    q = np.einsum("in,ij,jn->n", d, np.linalg.inv(J @ C @ J), d)
    np.testing.assert_allclose(q, 6.18, rtol=1e-9)


def test_fit_human_summary_has_units_reduced_chi2_and_the_frozen_warning(fitted):
    from diffsph.cli.fit import FROZEN_WARNING, _human

    rep = fitted["report"]
    text = "\n".join(_human(rep))
    assert f"c2 = {rep['params']['c2']:.6g} s +- {rep['stderr']['c2']:.3g} s" in text
    assert f"T_ign = {rep['params']['T_ign']:.6g} K +- {rep['stderr']['T_ign']:.3g} K" in text
    assert f"reduced chi^2 {rep['reduced_chi2']:.4g} with {rep['dof']} degrees of freedom (sigma from the data)" in text
    assert f"! {FROZEN_WARNING}" in text
    # what the report says about convergence is printed, a `convergence` dict too when there is one
    rep2 = dict(rep, convergence={"gradient": 1.5e-9, "step": "small"}, converged=False, reason="max_iter")
    text2 = "\n".join(_human(rep2))
    assert "max_iter (NOT converged)" in text2 and "convergence: gradient 1.5e-09, step small" in text2
    # profile-likelihood warnings of the report (kind `nonlinear`) reach the summary
    rep3 = dict(rep, issues=[dict(kind="nonlinear", params=["c2"], message="profile and Gauss-Newton differ")])
    assert "! nonlinear: profile and Gauss-Newton differ" in "\n".join(_human(rep3))
