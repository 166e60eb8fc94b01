"""The README's quick tour, run as a new user would: every line of its first ``bash`` block, in order, in a
fresh ``git clone`` of this repository (the committed files only), with this interpreter and
``PYTHONPATH=<clone>/src``. Every line exits 0, and every run that takes more than 10 s has said how long
it would take (issue 17): the particle count, the steps and an estimate, on stderr, before its summary.
The tour's runs are short by their own ``--set`` lines (about 2 minutes in all on 2 cores)."""
from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def tour_lines(readme: str) -> list[str]:
    block = readme.split("## Quick tour", 1)[1].split("```bash", 1)[1].split("```", 1)[0]
    return [ln.strip() for ln in block.strip().splitlines() if ln.strip() and not ln.strip().startswith("#")]


def test_readme_tour_lines_are_diffsph_commands():
    lines = tour_lines((ROOT / "README.md").read_text())
    assert len(lines) >= 8 and all(ln.startswith("diffsph ") for ln in lines)
    assert any(ln.startswith("diffsph run ") for ln in lines) and any("--format" in ln for ln in lines)


@pytest.mark.slow  # thorough tier: benchmarks/thorough_tests.py (the README's command leaves it out for time)
@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_readme_tour_runs_on_a_fresh_clone_and_announces_long_runs(tmp_path):
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "--quiet", str(ROOT), str(clone)], check=True, timeout=120)
    env = dict(os.environ, PYTHONPATH=str(clone / "src"), DIFFSPH_CACHE="off")
    py = shlex.quote(sys.executable)
    announced, long_runs, report = 0, 0, []
    for line in tour_lines((clone / "README.md").read_text()):
        cmd = re.sub(r"^diffsph ", f"{py} -m diffsph ", line)
        t0 = time.perf_counter()
        p = subprocess.run(["bash", "-c", cmd], cwd=clone, env=env, capture_output=True, text=True, timeout=600)
        wall = time.perf_counter() - t0
        report.append(f"{wall:6.1f} s  {line[:70]}")
        assert p.returncode == 0, (line, p.stderr[-1500:])
        said = "steps; " in p.stderr and "estimated " in p.stderr
        if line.startswith("diffsph run "):
            announced += said
            if wall > 10.0:
                long_runs += 1
                assert said, f"{line}: {wall:.0f} s without an estimate; stderr: {p.stderr[-500:]}"
                if "--json" not in line:  # the estimate comes before the summary
                    assert p.stdout.strip(), line
    assert announced >= 1, "\n".join(report)
    assert (clone / "e6.h5").is_file() and any((clone / "e6_pdf").glob("*.pdf"))
    print("\n".join(report), f"\n{long_runs} runs over 10 s, {announced} announced")
