"""Behaviour is unchanged by code moves: the golden command lines of ``tests/golden/cases.py`` give the
numbers recorded on the commit named in ``golden.json`` (the last one before the layered redesign).

The numbers are compared to 1e-12 relative; every case is reported as bitwise where it is (XLA
fuses the same graph the same way, so a pure move of Python code should leave each bit in place).
A physics change that is meant to move a number re-records the file with ``tests/golden/record.py``
in the same commit, saying so.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "golden"))
from cases import CASES, compare, run_case  # noqa: E402

GOLDEN = json.loads((Path(__file__).parent / "golden" / "golden.json").read_text())


#: the fit and the two reactive/cloud runs are the long cases: the thorough tier (benchmarks/thorough_tests.py)
THOROUGH = {"fit_exp6_frozen", "exp6_burn", "exp6_inert"}


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in THOROUGH else n
                                  for n in sorted(CASES)])
def test_golden_outputs_are_unchanged_to_1e_12(name):
    now = run_case(name)
    diffs = compare(GOLDEN["cases"][name], now, rtol=1e-12)
    assert not diffs, f"{name}: {len(diffs)} differences from {GOLDEN['commit'][:7]}: " + "; ".join(diffs[:10])
