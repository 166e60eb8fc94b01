#!/usr/bin/env python
"""The thorough tests: the ones marked ``slow`` (each a minute or more on 2 cores), which the README's test
command leaves out to stay within its time budget. Runs ``python -m pytest -q -m slow`` and records what it
measured -- every test's outcome and duration, the total wall time, the machine -- in
``benchmarks/results/thorough_tests.json``. Exit status: pytest's (a failing test fails this script).

    python benchmarks/thorough_tests.py              # about 45 min on 2 cores
    python benchmarks/thorough_tests.py -k stability # a subset (pytest's -k)

What they check is physics, not speed (no test asserts a time): the exp 6 checks at the scenes' own
resolution, stability of the inert clouds over the whole run, dusty-shock and dusty-wave convergence orders,
conservation over long runs, the coupled fit's derivatives against finite differences, the quick benchmark
suite.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import xml.etree.ElementTree as ET

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as C  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-k", dest="expr", default=None, help="only the tests matching this pytest -k expression")
    ap.add_argument("--out", default=os.path.join(C.HERE, "results", "thorough_tests.json"))
    a = ap.parse_args(argv)
    head = C.header(False)
    with tempfile.TemporaryDirectory() as d:
        xml = os.path.join(d, "junit.xml")
        args = ["-m", "pytest", "-q", "-m", "slow", "-p", "no:cacheprovider", f"--junitxml={xml}"]
        if a.expr:
            args += ["-k", a.expr]
        t0 = time.perf_counter()
        rc, out, err, _ = C.run_python(args, cwd=C.ROOT)
        wall = time.perf_counter() - t0
        rows = []
        if os.path.exists(xml):
            for tc in ET.parse(xml).getroot().iter("testcase"):
                kids = {c.tag for c in tc}
                outcome = ("failed" if kids & {"failure", "error"} else "skipped" if "skipped" in kids else "passed")
                rows.append(dict(test=f"{tc.get('classname')}::{tc.get('name')}", outcome=outcome,
                                 seconds=float(tc.get("time", "nan"))))
    res = dict(head, benchmark="thorough_tests", pytest_exit=rc, wall_s=wall,
               passed=sum(r["outcome"] == "passed" for r in rows), failed=sum(r["outcome"] == "failed" for r in rows),
               skipped=sum(r["outcome"] == "skipped" for r in rows), tests=rows, tail=C.last_lines(out + err, 12),
               loadavg_after=C.loadavg())
    C.write_json(res, a.out)
    C.log(f"thorough tests: {res['passed']} passed, {res['failed']} failed, {res['skipped']} skipped in "
          f"{wall:.0f} s (pytest exit {rc}); wrote {a.out}")
    return rc


if __name__ == "__main__":
    sys.exit(main())
