#!/usr/bin/env python
"""Does the observable converge in dx? The exp6 intensity curve at dx = 16 ... 2 mm and with more cloud parcels.

The curve the fits compare with the camera is the cloud's total burn rate (record ``burn_rate``) of the full
reactive run, on the data clock (zero at the incident shock's reflection at the end wall, measured in the
same run), averaged over the camera's 40 us exposure. This runs ``fitting/make_synthetic.simulate`` (the
shipped data's generator: the simulator's own stepper from the membrane, the scene's own time step) at the
O&H (``--model oh``) or K&V (``kv``) truth of ``make_synthetic.TRUTH`` for every resolution in ``--dx`` [mm]
and every cloud parcel count in ``--parcels`` (at ``--parcels-dx``), and reports per run

* the reflection time, the peak time and the half-rise time (first crossing of half the peak) of the
  exposure-averaged curve after the reflection, the burnt fraction;
* against the finest run: the L2 and max differences of the peak-normalised curves on the fit window
  (-0.5 ... 4 ms after the reflection), and of the curves shifted to a common half-rise (shape alone);
* the wall time of the run.

Each configuration is one subprocess-free run in this process; finished ones are kept in the output
(``results/observable_dx_<model>.json``) and skipped on a rerun with ``--resume``. The curves are
synthetic; nothing here is measured data.

    python benchmarks/observable_dx.py --dx 16 8 4 2            # dx = 2 mm: ~15-40 min on 2 shared cores
    python benchmarks/observable_dx.py --dx 8 --parcels 80 160 320 --resume
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(ROOT, "fitting"))

NAMES = {"oh": "exp6", "kv": "exp6_kv"}
EXPOSURE = 40e-6
WINDOW = (-0.5e-3, 4.0e-3)


def _metrics(t, I):
    """Exposure-averaged curve on a 2 us grid over the window, its peak and half-rise times."""
    import numpy as np

    C = np.concatenate([[0.0], np.cumsum(0.5 * (I[1:] + I[:-1]) * np.diff(t))])
    tg = np.arange(WINDOW[0], WINDOW[1] + 1e-9, 2e-6)
    avg = (np.interp(tg + EXPOSURE / 2, t, C) - np.interp(tg - EXPOSURE / 2, t, C)) / EXPOSURE
    k = int(np.argmax(avg))
    peak = float(avg[k])
    j = int(np.nonzero(avg >= 0.5 * peak)[0][0])
    # linear interpolation of the half crossing
    t_half = float(tg[j - 1] + (0.5 * peak - avg[j - 1]) / (avg[j] - avg[j - 1]) * (tg[j] - tg[j - 1])) if j > 0 else float(tg[0])
    return tg, avg, dict(t_peak_s=float(tg[k]), t_half_rise_s=t_half, peak=peak)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", choices=sorted(NAMES), default="oh")
    ap.add_argument("--dx", type=float, nargs="*", default=[16.0, 8.0, 4.0, 2.0], help="resolutions [mm]")
    ap.add_argument("--parcels", type=int, nargs="*", default=[], help="cloud parcel counts (numerics.cloud_particles)")
    ap.add_argument("--parcels-dx", type=float, default=8.0, help="resolution of the parcel runs [mm]")
    ap.add_argument("--set", dest="extra", action="append", default=[], help="further scene overrides")
    ap.add_argument("--resume", action="store_true", help="keep finished configurations of the output file")
    ap.add_argument("--tag", default="")
    a = ap.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    import numpy as np

    import _common as C
    import make_synthetic as MS
    from diffsph.fit.history import reflection_time

    tail = f"_{a.tag}" if a.tag else ""
    path = os.path.join(HERE, "results", f"observable_dx_{a.model}{tail}.json")
    runs = {}
    if a.resume and os.path.exists(path):
        runs = json.load(open(path)).get("runs", {})
    scene, model, truth, _ = MS.TRUTH[NAMES[a.model]]
    configs = [(f"dx{d:g}mm", [f"numerics.dx={d * 1e-3!r}"]) for d in a.dx]
    configs += [(f"dx{a.parcels_dx:g}mm_parcels{n}", [f"numerics.dx={a.parcels_dx * 1e-3!r}",
                                                     f"numerics.cloud_particles={n}"]) for n in a.parcels]
    curves = {}
    for label, ov in configs:
        if label in runs and "curve" in runs[label]:
            continue
        overrides = [o for o in MS.scene_overrides(model, truth) if not o.startswith("numerics.dx=")] + ov + list(a.extra)
        t0 = time.perf_counter()
        cfg, smodel, t_sim, rate, p_sensors, burnt = MS.simulate(scene, overrides, t_end=5.6e-3 + WINDOW[1] + 0.3e-3)
        wall = time.perf_counter() - t0
        t_ref = reflection_time(t_sim, p_sensors, smodel, cfg)
        tg, avg, m = _metrics(np.asarray(t_sim) - t_ref, np.asarray(rate))
        runs[label] = dict(overrides=overrides, t_reflection_s=t_ref, burnt_fraction=burnt, dt_s=smodel.dt,
                           gas_particles=int(cfg["numerics"].get("particles", 0)) or None, wall_s=wall, **m,
                           curve=avg.tolist())
        C.log(f"{label}: reflection {t_ref * 1e3:.4f} ms, peak {m['t_peak_s'] * 1e3:.4f} ms, half-rise "
              f"{m['t_half_rise_s'] * 1e3:.4f} ms after it, burnt {burnt:.3f}, {wall:.0f} s")
        C.write_json(dict(C.header(False), benchmark="observable_dx", definitions=__doc__, model=a.model, truth=truth,
                          runs=runs), path)
    # comparisons against the finest resolution (and the largest parcel count at its dx)
    tg = np.arange(WINDOW[0], WINDOW[1] + 1e-9, 2e-6)
    dx_runs = sorted([k for k in runs if "parcels" not in k], key=lambda k: float(k[2:-2]))
    cmp = {}
    if dx_runs:
        ref = np.asarray(runs[dx_runs[0]]["curve"])
        ref_n = ref / ref.max()
        t_half_ref = runs[dx_runs[0]]["t_half_rise_s"]
        for k, r in runs.items():
            c = np.asarray(r["curve"])
            cn = c / c.max()
            shifted = np.interp(tg + (r["t_half_rise_s"] - t_half_ref), tg, cn)
            cmp[k] = dict(against=dx_runs[0], l2=float(np.linalg.norm(cn - ref_n) / np.linalg.norm(ref_n)),
                          max=float(np.max(np.abs(cn - ref_n))),
                          shape_l2=float(np.linalg.norm(shifted - ref_n) / np.linalg.norm(ref_n)),
                          d_t_peak_s=r["t_peak_s"] - runs[dx_runs[0]]["t_peak_s"],
                          d_t_half_rise_s=r["t_half_rise_s"] - t_half_ref)
            C.log(f"{k} vs {dx_runs[0]}: L2 {cmp[k]['l2']:.3f}, max {cmp[k]['max']:.3f}, shape L2 {cmp[k]['shape_l2']:.3f}, "
                  f"peak {cmp[k]['d_t_peak_s'] * 1e6:+.1f} us, half-rise {cmp[k]['d_t_half_rise_s'] * 1e6:+.1f} us")
    C.write_json(dict(C.header(False), benchmark="observable_dx", definitions=__doc__, model=a.model, truth=truth,
                      runs=runs, comparison=cmp, grid_s=[float(tg[0]), 2e-6, len(tg)]), path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
