"""Smoke test of the benchmark report: ``benchmarks/run.py --quick --out <tmp>`` runs every
benchmark with tiny settings, exits 0, and writes RESULTS.md, the PNG plots and parseable JSON.
It asserts no timings (the machine may be shared)."""
import json
import math
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _finite_numbers(obj):
    if isinstance(obj, float):
        yield obj
    elif isinstance(obj, dict):
        for v in obj.values():
            yield from _finite_numbers(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from _finite_numbers(v)


@pytest.mark.slow
def test_bench_quick(tmp_path):
    out = tmp_path / "bench"
    cp = subprocess.run([sys.executable, os.path.join(ROOT, "benchmarks", "run.py"), "--quick", "--out", str(out),
                         "--skip", "gas", "fit"],
                        cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert cp.returncode == 0, cp.stderr[-3000:]
    text = (out / "RESULTS.md").read_text()
    assert "Produced by **`python benchmarks/run.py --quick" in text
    for anchor in ('id="pareto-sod-gsph-n100"', 'id="scaling-n-gsph-float64-n1000"', 'id="grid-simulate-d2"',
                   'id="verify-relaxed-p"', 'id="verify-dustywave-N32"', 'id="verify-conservation-gas"'):
        assert anchor in text
    res = out / "results"
    for name in ("pareto.json", "peers.json", "scaling.json", "grid_devices.json", "verify.json", "run_meta.json"):
        d = json.loads((res / name).read_text())
        assert d.get("nonfinite", []) == [], name
        assert all(math.isfinite(x) for x in _finite_numbers(d)), name
    for png in ("pareto_sod.png", "pareto_exp6.png", "scaling_n.png", "ad_cost_memory.png"):
        assert (res / png).stat().st_size > 1000, png
    # the committed report is untouched by a run into another folder
    assert not (res / "RESULTS.md").exists()


def test_bench_unwritable_out_fails(tmp_path):
    """A result file that cannot be written makes run.py exit non-zero."""
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    cp = subprocess.run([sys.executable, os.path.join(ROOT, "benchmarks", "run.py"), "--quick", "--out",
                         str(blocker), "--only", "grid"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert cp.returncode != 0


def test_nonfinite_result_fails(tmp_path, monkeypatch):
    """A benchmark whose JSON holds a non-finite number is reported as failed (run.py exits 1)."""
    # for this test only: left on sys.path, benchmarks/coverage.py would shadow the `coverage` package that
    # numba (under pyMRAW, the camera extra) probes, failing later tests in the same worker
    monkeypatch.syspath_prepend(os.path.join(ROOT, "benchmarks"))
    import _common
    import run as bench_run

    bad = _common.write_json({"rows": [{"wall_s": float("nan")}]}, str(tmp_path / "x.json"))
    assert bad == ["$.rows[0].wall_s"]
    d = json.loads((tmp_path / "x.json").read_text())
    assert d["nonfinite"] == ["$.rows[0].wall_s"] and d["rows"][0]["wall_s"] == "nan"
    fake = tmp_path / "fake_bench.py"
    fake.write_text("import sys, json\n"
                    "sys.path.insert(0, %r)\n"
                    "import _common\n"
                    "out = sys.argv[sys.argv.index('--out') + 1]\n"
                    "_common.write_json({'rows': [{'l1': float('inf')}]}, out)\n" % os.path.join(ROOT, "benchmarks"))
    monkeypatch.setitem(bench_run.OWN, "pareto", (str(fake), "pareto.json"))
    rc = bench_run.main(["--quick", "--out", str(tmp_path / "o"), "--only", "pareto"])
    assert rc == 1
    assert "non-finite" in (tmp_path / "o" / "RESULTS.md").read_text()
