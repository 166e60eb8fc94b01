"""Measured widening of the reported intervals (issue 14, "intervals that cover"): the factor quoted in
``diffsph.fit.uncertainty.COVERAGE_INFLATION`` is the one its twin ensemble gives, the rule finds the right
factor on ensembles whose answer is known, and the report widens the intervals it says it widens."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from diffsph.base.errors import ConfigError
from diffsph.fit.config import load_fit_config
from diffsph.fit.report import add_inflation
from diffsph.fit.uncertainty import (COVERAGE_INFLATION, COVERAGE_MEASURED, COVERAGE_ONE, COVERAGE_TWO,
                                     coverage_fractions, inflation_factor, widen_interval)

ROOT = Path(__file__).resolve().parents[1]


def _rows(pulls, se=1.0, truth=0.0):
    """Twin records with Gauss-Newton intervals theta +- se, theta = truth + pull * se."""
    return [dict(converged=True, params={"a": truth + p * se},
                 intervals={"a": dict(lower=truth + p * se - se, upper=truth + p * se + se, kind="gauss-newton")})
            for p in pulls]


@pytest.mark.parametrize("key", sorted(COVERAGE_INFLATION))
def test_quoted_widening_is_what_its_twin_ensemble_gives(key):
    factor, source = COVERAGE_INFLATION[key]
    d = json.loads((ROOT / source).read_text())
    assert (d["model"], d["mode"]) == key
    names = list(d["rows"][0]["params"])
    assert inflation_factor(d["rows"], names, d["truth"]) == factor
    for one, two in coverage_fractions(d["rows"], names, d["truth"], factor).values():
        assert two >= COVERAGE_TWO and COVERAGE_ONE[0] <= one <= COVERAGE_ONE[1]


@pytest.mark.parametrize("key", sorted(COVERAGE_MEASURED))
def test_quoted_coverage_without_widening_is_what_its_twin_ensemble_gives(key):
    fractions, n_conv, source = COVERAGE_MEASURED[key]
    d = json.loads((ROOT / source).read_text())
    assert (d["model"], d["mode"]) == key[:2]
    # the shipped config's model-error term (method resolution), not switched off by an override
    assert key[2] == "resolution" and not any(x.startswith("model_error.") for x in d["overrides"])
    assert sum(bool(r["converged"]) for r in d["rows"]) == n_conv
    got = coverage_fractions(d["rows"], list(fractions), d["truth"])
    for n, (one, two) in fractions.items():
        assert got[n] == pytest.approx((one, two), abs=1e-12)
    # no widening is quoted for it: a factor >= 1 cannot bring an over-covering 1-sigma fraction into range
    assert key[:2] not in COVERAGE_INFLATION and inflation_factor(d["rows"], list(fractions), d["truth"]) is None


def test_widening_scales_each_side_about_the_estimate():
    assert widen_interval(10.0, 8.0, 13.0, 1.5) == (7.0, 14.5)
    assert widen_interval(10.0, None, 13.0, 2.0) == (None, 16.0)


def test_honest_gaussian_errors_need_no_widening_and_too_small_ones_need_their_ratio():
    z = np.random.default_rng(1).standard_normal(4000)
    names, truth = ["a"], {"a": 0.0}
    assert inflation_factor(_rows(z), names, truth) == 1.0
    # errors 1.4x too small: 90 % of |pull| lie below 1.645 x 1.4 = 2.30, so 2 k >= 2.30: k = 1.15 (steps of 0.05)
    k = inflation_factor(_rows(1.4 * z), names, truth)
    assert k == pytest.approx(1.15, abs=0.051)


def test_intervals_wrong_in_shape_are_not_mended_by_widening():
    # 85 % of records exact, 15 % far off: 1-sigma coverage is above 80 % before 2 sigma reaches 90 %
    pulls = np.r_[np.zeros(85), np.full(15, 40.0)]
    assert inflation_factor(_rows(pulls), ["a"], {"a": 0.0}) is None


def _report():
    return dict(params={"c2": 1e-5, "T_ign": 730.0},
                intervals={"c2": dict(lower=0.9e-5, upper=1.2e-5, kind="gauss-newton"),
                           "T_ign": dict(lower=729.0, upper=731.0, kind="profile likelihood")})


def test_report_widens_by_the_measured_factor_and_keeps_the_statistical_intervals():
    rep = _report()
    add_inflation(rep, "measured", 1.0, "oh", "frozen")
    k = COVERAGE_INFLATION[("oh", "frozen")][0]
    assert rep["interval_inflation"]["factor"] == k and rep["interval_inflation"]["measured"]
    assert rep["intervals_statistical"] == _report()["intervals"]
    assert rep["intervals"]["T_ign"]["lower"] == pytest.approx(730.0 - k * 1.0, rel=1e-15)
    assert rep["intervals"]["c2"]["upper"] == pytest.approx(1e-5 + k * 0.2e-5, rel=1e-12)
    assert "widened" in rep["intervals"]["c2"]["kind"]


def test_unmeasured_mode_is_reported_as_such_and_none_leaves_the_report_alone():
    rep = _report()
    add_inflation(rep, "measured", 1.0, "oh", "coupled")
    assert rep["intervals"] == _report()["intervals"] and not rep["interval_inflation"]["measured"]
    assert "not been measured" in rep["interval_inflation"]["message"]
    rep = _report()
    add_inflation(rep, "none", 1.0, "oh", "frozen")
    assert rep == _report()
    add_inflation(rep, "factor", 2.0, "oh", "coupled")
    assert rep["intervals"]["T_ign"]["upper"] == pytest.approx(732.0)


def test_measured_coverage_without_widening_is_quoted_and_leaves_the_intervals():
    rep = _report()
    add_inflation(rep, "measured", 1.0, "oh", "coupled", "resolution")
    assert rep["intervals"] == _report()["intervals"] and rep["interval_inflation"]["measured"]
    assert rep["interval_inflation"]["factor"] == 1.0 and "c2 89% / 100%" in rep["interval_inflation"]["message"]
    # 89 % (c2) and 94 % (T_ign) inside 1 sigma > COVERAGE_ONE[1]
    assert "over-cover" in rep["interval_inflation"]["message"] and "18 converged twin records" in rep["interval_inflation"]["message"]
    rep = _report()
    add_inflation(rep, "measured", 1.0, "kv", "coupled", "resolution")  # not measured for K&V
    assert "not been measured" in rep["interval_inflation"]["message"]


def test_a_narrowing_factor_is_refused_by_the_config():
    with pytest.raises(ConfigError, match="inflate_factor"):
        load_fit_config(ROOT / "fitting" / "exp6.toml", ["uncertainty.inflate_factor=0.5"])
