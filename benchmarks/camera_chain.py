#!/usr/bin/env python
"""The camera chain as a twin test (issue 16): reactive run -> ``diffsph render`` -> ``diffsph curve`` ->
``diffsph fit``, against the parameters that made the run. Everything here is SYNTHETIC.

1. One reactive run of ``exp6_inert`` with the O&H burn model at the twin truth of
   ``fitting/make_synthetic.py`` (c2 = 1.1e-5 s, Ea2 = 30.85 kJ/mol, T_ign = 730 K, the rest Table 3
   test 4; dx = 8 mm), with a snapshot every 10 us (the renderer's per-parcel histories), to 10.6 ms.
2. ``seeds``: per noise seed, a render at a realistic camera (12-bit, 20 000 frames/s, 40 us exposure,
   the brightest noiseless pixel at ``--peak-dn 8000`` above black, so the peak frames saturate; the
   other camera settings at their defaults: gain 0.25 DN/e-, read noise 2.5 DN, PRNU 1 %, hot and dead
   pixels, background glow), ``diffsph curve`` with its defaults (time zero from the rendered
   ``sensors.csv``, S8, the fitter's half-rise rule; saturated frames: sigma inflated), and
   ``fitting/exp6_camera.toml`` (frozen fit + coupled polish from Table 3 test 3) on that curve.
   Acceptance: T_ign within 5 K, tau_b2 = c2 exp(Ea2/(R T_cloud)) within 10 % on >= 4 of 5 seeds, and
   the reported interval (Gauss-Newton, +-1.96 stderr; also scaled by sqrt(reduced chi^2) when that
   exceeds 1) covering the truth.
3. ``choices``: on one seed, the fit's T_ign under other ``diffsph curve`` choices (ROI, background
   window, saturation handling, binning) -- the figures of docs/camera.md.
4. ``own``: the run's own intensity curve (no camera: the ``burn_rate`` record averaged over each
   exposure) with the camera curve's sigma, fitted the same way: the fitter's own error at this noise.

Writes ``benchmarks/results/camera_chain.json`` (machine, date, command, per seed: truth, fitted values,
errors, intervals). ~3 min per fit on 2 cores; the run and the inert history are cached.

Usage: ``python benchmarks/camera_chain.py [--parts seeds,choices,own] [--seeds 1,2,3,4,5] [--work DIR]``
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as C  # noqa: E402

R_MOL = 8.314462618
TRUTH = dict(c2=1.10e-5, Ea2=30.85e3, T_ign=730.0)
RUN_SET = ["numerics.dx=8e-3", 'burn.model="oh"', 'burn.preset=""', 'burn.ignition="smooth"', "burn.width=5.0",
           "burn.K=220000.0", f"burn.c2={TRUTH['c2']!r}", f"burn.Ea2={TRUTH['Ea2']!r}", f"burn.T_ign={TRUTH['T_ign']!r}",
           "burn.Ea1=128000000.0", "burn.Z_hyb=3500.0",
           "run.t_end=10.6e-3", "run.n_snapshots=1060", "run.records_per_snapshot=10"]
CAMERA = ["--fps", "20000", "--exposure", "40e-6", "--bit-depth", "12", "--peak-dn", "8000"]
CONFIG = os.path.join(C.ROOT, "fitting", "exp6_camera.toml")


def cli(*argv):
    from diffsph.cli import main

    rc = main([str(a) for a in argv])
    if rc != 0:
        raise RuntimeError(f"diffsph {' '.join(map(str, argv))}: exit {rc}")


def make_run(work):
    path = os.path.join(work, "run.h5")
    if not os.path.exists(path):
        args = ["run", "exp6_inert"]
        for s in RUN_SET:
            args += ["--set", s]
        cli(*args, "--out", path, "--no-progress")
    return path


def render(run, work, seed, extra=()):
    out = os.path.join(work, f"render_seed{seed}")
    if not os.path.exists(os.path.join(out, "truth.json")):
        cli("render", run, "--out", out, "--seed", seed, *CAMERA, *extra, "--no-progress")
    with open(os.path.join(out, "truth.json")) as f:
        return out, json.load(f)


def curve(rdir, truth, out_csv, extra=()):
    t0 = truth["camera"]["t_first_s"]
    cli("curve", os.path.join(rdir, "frames.tif"), "--out", out_csv, "--fps", "20000", "--exposure", "40e-6",
        "--bit-depth", "12", "--frame0-time", repr(t0), "--reflection-from", os.path.join(rdir, "sensors.csv"),
        "--sensor", "S8", "--no-progress", *extra)
    with open(os.path.splitext(out_csv)[0] + ".json") as f:
        return json.load(f)


def fit(csv, work, tag, overrides=()):
    from diffsph.fit.driver import run_fit
    from diffsph.fit.config import load_fit_config

    with open(CONFIG) as f:
        text = f.read()
    text = text.replace('curve = "data/exp6_camera_curve.csv"', f"curve = {json.dumps(os.path.abspath(csv))}")
    cfg = os.path.join(work, f"fit_{tag}.toml")
    with open(cfg, "w") as f:
        f.write(text)
    fc = load_fit_config(cfg, list(overrides))
    t0 = time.perf_counter()
    out = run_fit(fc)
    rep = out.report
    rep["wall_measured_s"] = time.perf_counter() - t0
    return out, rep


def assess(out, rep):
    import numpy as np

    e = out.problem.experiments[0]
    names = out.problem.names
    Tc = e.cloud_temperature(np.asarray([TRUTH[n] for n in names]), names)
    tau_true = TRUTH["c2"] * math.exp(TRUTH["Ea2"] / (R_MOL * Tc))
    tau_fit = rep["params"]["c2"] * math.exp(e.base_params.Ea2 / (R_MOL * Tc))
    chi2 = rep.get("reduced_chi2") or 1.0
    infl = math.sqrt(max(1.0, chi2))
    res = dict(T_cloud_true_K=Tc, tau_b2_true_s=tau_true, tau_b2_fit_s=tau_fit, tau_b2_rel_err=tau_fit / tau_true - 1,
               tau_b2_cloud_reported_s=rep["experiments"]["exp6"].get("tau_b2_cloud_s"), reduced_chi2=chi2,
               n_points=rep.get("n_points"), converged=rep.get("converged"), reason=rep.get("reason"),
               wall_s=rep.get("wall_measured_s"), stages={k: v.get("params") for k, v in rep["stages"].items()})
    for n in names:
        v, s = rep["params"][n], rep["stderr"][n]
        res[n] = dict(true=TRUTH[n], fit=v, error=v - TRUTH[n], rel_error=(v - TRUTH[n]) / TRUTH[n], stderr=s,
                      interval_95=[v - 1.96 * s, v + 1.96 * s],
                      interval_95_chi2_scaled=[v - 1.96 * s * infl, v + 1.96 * s * infl],
                      covered=bool(abs(v - TRUTH[n]) <= 1.96 * s),
                      covered_chi2_scaled=bool(abs(v - TRUTH[n]) <= 1.96 * s * infl))
    res["pass"] = dict(T_ign_within_5K=abs(res["T_ign"]["error"]) < 5.0, tau_b2_within_10pct=abs(res["tau_b2_rel_err"]) < 0.10,
                       interval_covers=res["T_ign"]["covered"] and res["c2"]["covered"],
                       interval_covers_chi2_scaled=res["T_ign"]["covered_chi2_scaled"] and res["c2"]["covered_chi2_scaled"])
    return res


def part_seeds(run, work, seeds):
    out = {}
    for seed in seeds:
        t0 = time.perf_counter()
        rdir, truth = render(run, work, seed)
        csv = os.path.join(work, f"curve_seed{seed}.csv")
        prov = curve(rdir, truth, csv)
        o, rep = fit(csv, work, f"seed{seed}")
        res = assess(o, rep)
        res["saturated_frames"] = len(prov["saturation"]["frames"])
        res["curve_noise_model"] = prov["noise_model"]
        res["seconds"] = time.perf_counter() - t0
        out[str(seed)] = res
        print(f"seed {seed}: T_ign {res['T_ign']['fit']:.3f} +- {res['T_ign']['stderr']:.3f} K, tau_b2 err "
              f"{res['tau_b2_rel_err']:+.4f}, chi2_red {res['reduced_chi2']:.3g}, {res['saturated_frames']} saturated frames, "
              f"{res['seconds']:.0f} s", flush=True)
    n_pass = sum(1 for r in out.values() if r["pass"]["T_ign_within_5K"] and r["pass"]["tau_b2_within_10pct"])
    return dict(per_seed=out, n_seeds=len(out), n_within_5K_and_10pct=n_pass,
                n_interval_covers=sum(1 for r in out.values() if r["pass"]["interval_covers"]),
                n_interval_covers_chi2_scaled=sum(1 for r in out.values() if r["pass"]["interval_covers_chi2_scaled"]),
                camera=CAMERA, acceptance_4_of_5=n_pass >= 4)


#: docs/camera.md's choices: name -> diffsph curve flags
CHOICES = {
    "default": [],
    "roi_cloud": ["--roi", "60:116,0:96"],        # around the cloud's light (99.9 % of it in columns 64-111)
    "roi_cut": ["--roi", "92:116,0:96"],          # loses the cloud once it drifts upstream (the peak, ~2.4 ms)
    "roi_half_height": ["--roi", "0:120,24:72"],  # half the tube's height
    "background_5": ["--background", "25:30"],
    "background_early": ["--background", "0:10"],
    "saturation_drop": ["--saturated", "drop"],
    "saturation_flag": ["--saturated", "flag"],
    "bin_4": ["--bin", "4"],
    "no_bad_pixel_fix": ["--hot-sigma", "1e9", "--dead-ratio", "0"],
}


def part_choices(run, work, seed, names):
    rdir, truth = render(run, work, seed)
    out = {}
    for name in names:
        csv = os.path.join(work, f"curve_choice_{name}.csv")
        try:
            prov = curve(rdir, truth, csv, CHOICES[name])
        except RuntimeError as e:
            out[name] = dict(flags=CHOICES[name], error=str(e))
            continue
        o, rep = fit(csv, work, f"choice_{name}")
        res = assess(o, rep)
        out[name] = dict(flags=CHOICES[name], T_ign=res["T_ign"], c2=res["c2"], tau_b2_rel_err=res["tau_b2_rel_err"],
                         reduced_chi2=res["reduced_chi2"], rows=prov["rows"], saturated_frames=len(prov["saturation"]["frames"]),
                         bad_pixels=prov["bad_pixels"]["total"], wall_s=res["wall_s"])
        print(f"choice {name}: T_ign {res['T_ign']['fit']:.3f} +- {res['T_ign']['stderr']:.3f} K, tau_b2 err "
              f"{res['tau_b2_rel_err']:+.4f}, chi2_red {res['reduced_chi2']:.3g}", flush=True)
    return dict(seed=seed, choices=out)


def part_own(run, work, seed):
    """The fitter alone: the run's own intensity curve (the ``burn_rate`` record averaged over each exposure,
    noise-free, from truth.json) with the camera curve's sigma and times, fitted the same way. What it misses
    of the truth is the fit's own error (model resolution, optimiser), not the camera chain's."""
    from diffsph.fit.data import load_curve, write_curve_csv
    import numpy as np

    rdir, truth = render(run, work, seed)
    cam_csv = os.path.join(work, f"curve_seed{seed}.csv")
    if not os.path.exists(cam_csv):
        curve(rdir, truth, cam_csv)
    c = load_curve(cam_csv)
    own = np.asarray(truth["frames"]["intensity_records"])
    csv = os.path.join(work, "curve_own.csv")
    write_curve_csv(csv, c.t, own, c.sigma * own.max() / c.y.max(),
                    comments=["SYNTHETIC: the run's own burn_rate record averaged over each exposure (no camera)"])
    o, rep = fit(csv, work, "own")
    res = assess(o, rep)
    print(f"own curve: T_ign {res['T_ign']['fit']:.3f} +- {res['T_ign']['stderr']:.3f} K, tau_b2 err "
          f"{res['tau_b2_rel_err']:+.4f}, chi2_red {res['reduced_chi2']:.3g}", flush=True)
    return dict(seed_for_sigma=seed, **res)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--parts", default="seeds,choices")
    ap.add_argument("--seeds", default="1,2,3,4,5")
    ap.add_argument("--choices", default=",".join(CHOICES))
    ap.add_argument("--choice-seed", type=int, default=1)
    ap.add_argument("--work", default=os.path.join(C.ROOT, "benchmarks", "results", "camera_chain_work"))
    ap.add_argument("--out", default=os.path.join(C.ROOT, "benchmarks", "results", "camera_chain.json"))
    args = ap.parse_args(argv)
    os.makedirs(args.work, exist_ok=True)
    try:
        with open(args.out) as f:
            result = json.load(f)
    except (OSError, ValueError):
        result = {}
    result.update(date=C.now_iso(), command="python benchmarks/camera_chain.py " + " ".join(argv or sys.argv[1:]),
                  machine=C.machine_info(), loadavg_before=C.loadavg(), truth=TRUTH, run_overrides=RUN_SET,
                  synthetic=True, note="SYNTHETIC: every record here is rendered by diffsph from a simulation")
    t0 = time.perf_counter()
    run = make_run(args.work)
    parts = args.parts.split(",")
    if "seeds" in parts:
        result["seeds"] = part_seeds(run, args.work, [int(s) for s in args.seeds.split(",")])
        result["seeds"]["measured"] = dict(date=C.now_iso(), command=result["command"])
    if "own" in parts:
        result["own"] = part_own(run, args.work, args.choice_seed)
        result["own"]["measured"] = dict(date=C.now_iso(), command=result["command"])
    if "choices" in parts:
        result["choices"] = part_choices(run, args.work, args.choice_seed, args.choices.split(","))
        result["choices"]["measured"] = dict(date=C.now_iso(), command=result["command"])
    result["seconds"] = time.perf_counter() - t0
    result["loadavg_after"] = C.loadavg()
    from diffsph.base.text import dumps

    with open(args.out + ".tmp", "w") as f:
        f.write(dumps(result, indent=1) + "\n")
    os.replace(args.out + ".tmp", args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
