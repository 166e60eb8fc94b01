"""write_curve_csv(comments=...): the provenance lines of `diffsph curve` (no camera extra needed)."""
from __future__ import annotations

import numpy as np
import pytest

from diffsph.fit.data import CurveError, load_curve, write_curve_csv


def test_comment_lines_come_first_and_the_loader_skips_them(tmp_path):
    t = np.linspace(0, 1e-3, 6)
    y = np.arange(6.0)
    p = tmp_path / "c.csv"
    write_curve_csv(p, t, y, y + 1, comments=["SYNTHETIC: made here", "", "sha256 abc"])
    lines = p.read_text().splitlines()
    assert lines[:4] == ["# SYNTHETIC: made here", "#", "# sha256 abc", "time_s,intensity,sigma"]
    c = load_curve(p)
    np.testing.assert_array_equal(c.y, y)
    np.testing.assert_array_equal(c.sigma, y + 1)


def test_a_comment_with_a_line_break_is_refused_and_nothing_written(tmp_path):
    with pytest.raises(CurveError, match="line break"):
        write_curve_csv(tmp_path / "c.csv", np.arange(6.0), np.arange(6.0), comments=["a\ntime_s,intensity"])
    assert list(tmp_path.iterdir()) == []


def test_error_line_numbers_count_the_comment_lines(tmp_path):
    t = np.arange(6.0)
    t[3] = t[2]
    with pytest.raises(CurveError) as e:
        write_curve_csv(tmp_path / "c.csv", t, np.arange(6.0), comments=["x", "y"])
    assert e.value.line == 3 + 2 + 2  # sample 3, after the header and two comment lines
    assert list(tmp_path.iterdir()) == []
