#!/usr/bin/env python
"""Regenerate every benchmark and the report in one command.

    python benchmarks/run.py                       # full run -> benchmarks/RESULTS.md, benchmarks/results/
    python benchmarks/run.py --quick               # smoke run (< 5 min on 2 cores); numbers not meaningful
    python benchmarks/run.py --only pareto peers   # a subset; other sections keep their earlier JSON (labelled)
    python benchmarks/run.py --quick --out /tmp/b  # write /tmp/b/RESULTS.md and /tmp/b/results/ instead

Benchmarks (each in its own subprocess, so device-count flags and memory measurements start clean):

==========  ==========================================================  =============================
name        script                                                      writes (under OUT/results/)
==========  ==========================================================  =============================
pareto      benchmarks/bench_pareto.py                                  pareto.json
peers       benchmarks/peers/run_peers.py (PySPH, Clawpack/PyClaw)      peers.json
scaling     benchmarks/bench_scaling.py                                 scaling.json
grid        benchmarks/bench_grid_devices.py                            grid_devices.json
verify      benchmarks/bench_verify.py (two-phase accuracy figures)     verify.json
gas         benchmarks/gas_bench.py (if present)                        gas*.json / gas*.md
fit         benchmarks/fit_bench.py (if present)                        fit_costs.json
==========  ==========================================================  =============================

``pareto`` and ``peers`` run back to back in the same invocation, so our rows and the peers' are
measured side by side. Exit status: 0 if every benchmark that ran wrote its JSON and reported only
finite results; 1 otherwise (the report is still written, naming the failure); 2 if the report
itself cannot be written. ``--quick`` asserts no timings.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import _common as C  # noqa: E402

ORDER = ["pareto", "peers", "grid", "verify", "scaling", "gas", "fit"]
OWN = {"pareto": ("bench_pareto.py", "pareto.json"), "scaling": ("bench_scaling.py", "scaling.json"),
       "grid": ("bench_grid_devices.py", "grid_devices.json"), "verify": ("bench_verify.py", "verify.json")}
EXTERNAL = {"gas": "gas_bench.py", "fit": "fit_bench.py"}


def _help_text(script):
    rc, out, err, _ = C.run_python([script, "--help"], timeout=120)
    return out + err if rc == 0 else ""


def run_one(name, quick, resdir, logdir, timeout):
    """Run one benchmark; returns a dict with status ok | failed | absent, detail, seconds, loads."""
    info = dict(loadavg_before=C.loadavg())
    q = ["--quick"] if quick else []
    if name in OWN:
        script, out = OWN[name]
        args = [os.path.join(HERE, script), "--out", os.path.join(resdir, out)] + q
        expect = [os.path.join(resdir, out)]
    elif name == "peers":
        script = os.path.join(HERE, "peers", "run_peers.py")
        if not os.path.exists(script):
            return dict(info, status="absent", detail="benchmarks/peers/run_peers.py does not exist")
        runs = tempfile.mkdtemp(prefix="peers_runs_")
        args = [script, "--out", os.path.join(resdir, "peers.json"), "--no-profiles", "--runs-dir", runs] + q
        expect = [os.path.join(resdir, "peers.json")]
    else:
        script = os.path.join(HERE, EXTERNAL[name])
        if not os.path.exists(script):
            return dict(info, status="absent", detail=f"benchmarks/{EXTERNAL[name]} does not exist (yet)")
        h = _help_text(script)
        args = [script]
        if "--out-dir" in h:
            args += ["--out-dir", resdir]
        elif "--out" in h:
            args += ["--out", os.path.join(resdir, "fit_costs.json" if name == "fit" else "gas.json")]
        if quick and "--quick" in h:
            args += ["--quick"]
        expect = []
    cmd_text = "python " + " ".join(os.path.relpath(a, C.ROOT) if os.path.isabs(a) and a.startswith(C.ROOT) else a
                                    for a in args)
    C.log(f"[run] {name}: {cmd_text}")
    t_start = time.time()
    rc, out, err, sec = C.run_python(args, timeout=timeout)
    try:  # a log that cannot be written must not lose the measurement
        os.makedirs(logdir, exist_ok=True)
        with open(os.path.join(logdir, f"{name}.log"), "w") as f:
            f.write(f"$ {cmd_text}\n# exit {rc}, {sec:.1f} s\n--- stdout ---\n{out}\n--- stderr ---\n{err}\n")
    except OSError as e:
        C.log(f"[run] could not write the log of {name}: {e}")
    info.update(seconds=sec, command=cmd_text, rc=rc, loadavg_after=C.loadavg(), started=t_start)
    if rc != 0:
        return dict(info, status="failed", detail=f"exit {rc}: {C.last_lines(err or out)}")
    for p in expect:
        d = _load(p)
        if d is None:
            return dict(info, status="failed", detail=f"{p} missing or not valid JSON")
        if d.get("nonfinite"):
            return dict(info, status="failed", detail=f"non-finite values in {os.path.basename(p)}: {d['nonfinite'][:5]}")
        if d.get("failed"):
            return dict(info, status="failed", detail=f"failed runs in {os.path.basename(p)}: {d['failed'][:5]}")
    return dict(info, status="ok", detail="")


def _load(p):
    try:
        with open(p) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def _gather_and_report(outdir, resdir, logdir, meta, runs, quick):
    """Collect the JSON of this run (and, labelled, of earlier ones) and write RESULTS.md."""
    # gather: fresh JSON for what ran now, earlier JSON (labelled) for the rest
    data = {}
    for key, fname, bench in (("pareto", "pareto.json", "pareto"), ("peers", "peers.json", "peers"),
                              ("scaling", "scaling.json", "scaling"), ("grid", "grid_devices.json", "grid"),
                              ("verify", "verify.json", "verify")):
        d = _load(os.path.join(resdir, fname))
        data[key] = (d, bench in runs and runs[bench]["status"] == "ok")
        if d is None and bench in runs and runs[bench]["status"] == "ok":
            runs[bench].update(status="failed", detail=f"{fname} missing after the run")
    gas_files = []
    for p in sorted(os.listdir(resdir)):
        if p.startswith("gas") and p.endswith(".json"):
            d = _load(os.path.join(resdir, p))
            if d is not None:
                if quick != bool(d.get("quick", "quick" in p)):
                    continue
                cur = "gas" in runs and runs["gas"]["status"] == "ok" and os.path.getmtime(os.path.join(resdir, p)) >= runs["gas"]["started"]
                gas_files.append((p, d, cur))
    data["gas_files"] = gas_files
    fc = os.path.join(resdir, "fit_costs.json")
    if os.path.exists(fc) and _load(fc) is not None:
        cur = "fit" in runs and runs["fit"]["status"] == "ok" and os.path.getmtime(fc) >= runs["fit"]["started"]
        data["fit_costs"] = ("fit_costs.json", _load(fc), cur)
    meta["runs"] = runs
    try:
        import report

        path, render_errors = report.write_report(outdir, meta, data, runs)
        meta["render_errors"] = render_errors
        C.write_json(meta, os.path.join(resdir, "run_meta.json"))
    except Exception as e:  # noqa: BLE001
        import traceback

        traceback.print_exc()
        print(f"run.py: could not write the report: {type(e).__name__}: {e}", file=sys.stderr)
        return 2
    C.log(f"[run] wrote {path} ({meta['total_s']:.0f} s)")
    failed = [n for n, r in runs.items() if r["status"] == "failed"]
    if meta.get("render_errors"):
        C.log(f"[run] report sections that could not be rendered: {meta['render_errors']}")
        failed.append("report")
    if failed:
        C.log(f"[run] FAILED: {', '.join(failed)} (see {logdir})")
        return 1
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description="Run every diffsph benchmark and write RESULTS.md + plots.",
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--quick", action="store_true", help="smoke mode: tiny settings, < 5 min, asserts no timings")
    ap.add_argument("--only", nargs="+", choices=ORDER, metavar="NAME", help=f"run only these ({', '.join(ORDER)})")
    ap.add_argument("--skip", nargs="+", choices=ORDER, metavar="NAME", default=[], help="do not run these")
    ap.add_argument("--out", default=HERE, help="output folder for RESULTS.md and results/ (default: benchmarks/)")
    ap.add_argument("--timeout", type=float, default=None, help="per benchmark [s] (quick 600, full 7200)")
    ap.add_argument("--report-only", action="store_true",
                    help="run nothing: re-render RESULTS.md from the last run's JSON (results/run_meta.json); the "
                         "header keeps that run's command and says when it was re-rendered")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    outdir = os.path.abspath(a.out)
    resdir = os.path.join(outdir, "results")
    logdir = os.path.join(resdir, "logs")
    try:
        os.makedirs(logdir, exist_ok=True)
    except OSError as e:
        print(f"run.py: cannot create {logdir}: {e}", file=sys.stderr)
        return 2
    if a.report_only:
        meta = _load(os.path.join(resdir, "run_meta.json"))
        if meta is None:
            print(f"run.py: --report-only needs {os.path.join(resdir, 'run_meta.json')} from an earlier run", file=sys.stderr)
            return 2
        meta["rerendered"] = dict(date=C.now_iso(), command="python benchmarks/run.py" + "".join(
            " " + x for x in (argv if argv is not None else sys.argv[1:])))
        return _gather_and_report(outdir, resdir, logdir, meta, meta.get("runs", {}), bool(meta.get("quick")))
    meta = C.header(a.quick)
    meta["command"] = "python benchmarks/run.py" + "".join(" " + x for x in (argv if argv is not None else sys.argv[1:]))
    names = [n for n in ORDER if (a.only is None or n in a.only) and n not in a.skip]
    timeout = a.timeout or (600.0 if a.quick else 7200.0)
    runs = {}
    for n in names:
        runs[n] = run_one(n, a.quick, resdir, logdir, timeout)
        C.log(f"[run] {n}: {runs[n]['status']} ({runs[n].get('seconds', 0):.0f} s) {runs[n].get('detail', '')}")
    meta["loadavg_after"] = C.loadavg()
    meta["total_s"] = time.perf_counter() - t0
    return _gather_and_report(outdir, resdir, logdir, meta, runs, a.quick)


if __name__ == "__main__":
    sys.exit(main())
