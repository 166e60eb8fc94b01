#!/usr/bin/env python
"""End-wall sensor S8 with and without the inert exp6 cloud, window by window after the reflection.

RESULTS.md row ``verify-exp6-inert-p5`` compares one plateau value (p5 from ``summary``); the paper
(sec. 4.2) says only that S8 shows "a slightly higher pressure level" with the cloud. This diagnostic
(not a report section) runs exp6 and exp6_inert (all coupling terms, and drag alone) at dx = 4 mm to
40 ms and prints the mean S8 pressure change, cloud / gas - 1, in windows measured from the gas-only
run's reflection time (to 34.4 ms after it: the particles, heated to ~1200 K, start returning heat to
the cooling gas after ~20 ms). The JSON records both runs' reflection times (at dx = 4 mm the cloud delays the
reflection by under 1 us, so the windows compare levels, not a shifted front).

``--variants`` adds the modelling choices the paper leaves open, one at a time against the defaults
(Nusselt law: Ranz-Marshall, conduction only Nu = 2; drag law: Schiller-Naumann, Gilbert; radiation
off; drag dissipation split between the phases), to see whether any of them turns the sign.

    python benchmarks/s8_windows.py              # ~5 min on 2 shared cores; writes results/s8_windows.json
    python benchmarks/s8_windows.py --variants   # ~15 min
"""
from __future__ import annotations

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

WINDOWS_MS = [(0.02, 0.1), (0.1, 0.25), (0.25, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, 3.0), (3.0, 5.0), (5.0, 10.0),
              (10.0, 15.0), (15.0, 20.0), (20.0, 25.0), (25.0, 30.0), (30.0, 34.4)]


VARIANTS = (("nu_ranz_marshall", ['coupling.heat="ranz_marshall"']),
            ("nu_conduction", ['coupling.heat="conduction"']),
            ("drag_schiller_naumann", ['coupling.drag="schiller_naumann"']),
            ("drag_gilbert", ['coupling.drag="gilbert"']),
            ("no_radiation", ["coupling.radiation=false"]),
            ("drag_heating_split", ['coupling.drag_heating="split"']))


def main(argv=None):
    import argparse

    import jax
    import numpy as np

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--variants", action="store_true", help="also the open modelling choices, one at a time")
    a = ap.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    import _common as C
    import bench_verify as BV

    t_end, dx = 40e-3, 4e-3
    base = [f"run.t_end={t_end}", "run.n_snapshots=4", f"run.records_per_snapshot={int(round(t_end / 5e-6 / 4))}",
            f"numerics.dx={dx}"]
    cases = (("gas", "exp6", []), ("inert", "exp6_inert", []),
             ("drag_only", "exp6_inert", ['coupling.heat="off"', "coupling.radiation=false"]))
    if a.variants:
        cases = cases + tuple((tag, "exp6_inert", over) for tag, over in VARIANTS)
    runs = {tag: BV._run(scene, base + over)[0] for tag, scene, over in cases}
    t = np.asarray(runs["gas"].records["t"])
    tr = float(runs["gas"].summary["t_reflection_s"])
    p8 = {k: np.asarray(v.records["p_sensors"])[:, -1] for k, v in runs.items()}
    rows = []
    for a, b in WINDOWS_MS:
        m = (t > tr + a * 1e-3) & (t < tr + b * 1e-3)
        row = dict(window_ms=[a, b], n=int(m.sum()))
        for k in p8:
            if k != "gas":
                row[k] = float(p8[k][m].mean() / p8["gas"][m].mean() - 1.0) if m.any() else None
        rows.append(row)
        print(f"S8 {a:.2f}-{b:.2f} ms after reflection: " + ", ".join(
            f"{k} {100 * row[k]:+.3f} %" for k in p8 if k != "gas"))
    out = dict(C.header(False), benchmark="s8_windows", definitions=__doc__, dx=dx, t_end=t_end,
               t_reflection_gas_s=tr, t_reflection_inert_s=float(runs["inert"].summary["t_reflection_s"]),
               p5_change={k: float(v.summary["p5_Pa"] / runs["gas"].summary["p5_Pa"] - 1.0)
                          for k, v in runs.items() if k != "gas"},
               cases={tag: over for tag, _, over in cases}, rows=rows)
    C.write_json(out, os.path.join(HERE, "results", "s8_windows.json"))
    print("p5 at S8, cloud / gas - 1: " + ", ".join(f"{k} {100 * v:+.3f} %" for k, v in out["p5_change"].items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
