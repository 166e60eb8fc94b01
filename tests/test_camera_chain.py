"""The shipped SYNTHETIC camera record (fitting/data/exp6_camera/) through `diffsph curve` and a frozen fit:
the cheap version of benchmarks/camera_chain.py (render -> curve -> coupled fit on 5 noise seeds).

* `diffsph curve` with the command of fitting/README.md reproduces the shipped curve exactly;
* the frozen fit of that curve equals the frozen fit of the run's own intensity curve (the record
  ``burn_rate`` averaged over each exposure, from truth.json) with the same sigma: what the camera chain
  changes in the fitted parameters, with the frozen model's own bias (fitting/README.md) taken out.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from inprocess import invoke
from diffsph.fit.data import load_curve, write_curve_csv

pytestmark = pytest.mark.extra  # needs the optional extra diffsph[camera]; .ci/run's second environment
pytest.importorskip("tifffile", reason="the camera extra is not installed (pip install '.[camera]')")

FITTING = Path(__file__).resolve().parents[1] / "fitting"
REC = FITTING / "data" / "exp6_camera"


@pytest.fixture(scope="module")
def extracted(tmp_path_factory):
    truth = json.loads((REC / "truth.json").read_text())
    out = tmp_path_factory.mktemp("chain") / "curve.csv"
    rc, o, err = invoke("curve", REC / "frames.tif", "--out", out, "--fps", 20000, "--exposure", 40e-6, "--bit-depth",
                        12, "--frame0-time", repr(truth["camera"]["t_first_s"]), "--reflection-from",
                        REC / "sensors.csv", "--sensor", "S8", "--no-progress")
    assert rc == 0, err
    return out, truth


def test_shipped_curve_is_what_diffsph_curve_makes_of_the_shipped_record(extracted):
    out, truth = extracted
    a, b = load_curve(out), load_curve(FITTING / "data" / "exp6_camera_curve.csv")
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.sigma, b.sigma)
    assert truth["synthetic"] is True


def _frozen_fit(curve_path, tmp_path):
    from diffsph.fit.driver import run_fit
    from diffsph.fit.config import load_fit_config

    text = (FITTING / "exp6_camera.toml").read_text()
    text = text.replace('curve = "data/exp6_camera_curve.csv"', f"curve = {json.dumps(str(curve_path))}")
    cfg = tmp_path / f"{Path(curve_path).stem}.toml"
    cfg.write_text(text)
    return run_fit(load_fit_config(cfg, ['fit.mode="frozen"'])).report


def test_frozen_fit_of_the_camera_curve_is_the_fit_of_the_runs_own_curve(extracted, tmp_path):
    out, truth = extracted
    c = load_curve(out)
    own = np.asarray(truth["frames"]["intensity_records"])
    own_csv = tmp_path / "own.csv"
    write_curve_csv(own_csv, c.t, own, c.sigma * own.max() / c.y.max())
    cam, ref = _frozen_fit(out, tmp_path), _frozen_fit(own_csv, tmp_path)
    # measured (history_dt = 1 us): 720.433 vs 720.438 K, c2 4.6318e-5 vs 4.6306e-5 s (0.03 %)
    assert abs(cam["params"]["T_ign"] - ref["params"]["T_ign"]) < 0.1
    assert cam["params"]["c2"] == pytest.approx(ref["params"]["c2"], rel=5e-3)
