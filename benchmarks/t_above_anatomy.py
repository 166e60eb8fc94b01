#!/usr/bin/env python
"""Why max T_d rises above max T_g so late in exp 6 (the paper's Fig. 4: 15.3 ms; diffsph: ~29 ms).

The paper (sec. 4.2) plots "the overall maximum temperature of gas and particles" -- maxima over the
whole tube, which is what ``diffsph.host.ignition.particle_above_gas_time`` uses (records ``max_Tg``,
``max_Td``). This diagnostic runs exp6_inert to 32 ms with a snapshot every 0.5 ms and says, at each
snapshot, where the hottest gas is (x of max T_g), how hot the gas among the particles is (max T_g over
the cloud's current span, [min x_d - h, max x_d + h] with h = 2 dx), and max T_d; then the crossing
time of max T_d over (a) max T_g over the tube (the paper's definition) and (b) max T_g over the cloud.

Variants (one at a time against the defaults; all physical choices or a stated scale, none tuned):

* ``thermo_constant_cd900``: constant c_d = 900 J/(kg K), no latent heat (the pre-issue-15 default);
* ``k_x2``, ``k_x4``: the particle-gas heat transfer made faster by raising the gas conductivity that
  enters h = Nu k / d: ``coupling.conductivity = "prandtl"`` with Pr = 0.737 / s (the Eucken default's
  Pr is 0.737), so k is s times Eucken's and Nu's Re-term changes by s^(-1/3) with Pr: h grows by s
  at rest (Nu = 2) and by s^(2/3) in the Re-dominated term. A scale, not a physical choice: it answers
  "how much faster would the particles have to take up heat";
* ``gas_only``: exp6 without the cloud (where the hottest gas is without particles).

Each case also gives T_d at the second slip peak's onset (the default reading of
``diffsph.host.ignition``), so that a variant that moves the crossing shows its price at 718 K.

    python benchmarks/t_above_anatomy.py            # dx = 8 mm, ~35 min on 2 shared cores
    python benchmarks/t_above_anatomy.py --dx 4e-3 --cases default

Writes results/t_above_anatomy.json (after every case).
"""
from __future__ import annotations

import argparse
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

T_END = 32e-3
CASES = (("default", "exp6_inert", []),
         ("thermo_constant_cd900", "exp6_inert", ['cloud.thermo="constant"', "cloud.c_d=900.0"]),
         ("k_x2", "exp6_inert", ['coupling.conductivity="prandtl"', f"coupling.prandtl={0.737 / 2}"]),
         ("k_x4", "exp6_inert", ['coupling.conductivity="prandtl"', f"coupling.prandtl={0.737 / 4}"]),
         ("gas_only", "exp6", []))


def _crossing(t, above):
    """Start of the final interval where ``above`` > 0, linearly interpolated; None if not above at the end."""
    import numpy as np

    if not above[-1] > 0:
        return None
    below = np.nonzero(above <= 0)[0]
    if len(below) == 0:
        return float(t[0])
    i = int(below[-1])
    return float(t[i] + (t[i + 1] - t[i]) * (0.0 - above[i]) / (above[i + 1] - above[i]))


def analyse(r, dx):
    import numpy as np

    from diffsph.host.ignition import estimate

    s = r.snapshots
    t = np.asarray(s["t"])
    rows = []
    for i in range(len(t)):
        x, T = np.asarray(s["x"][i]), np.asarray(s["T"][i])
        j = int(np.argmax(T))
        row = dict(t_ms=1e3 * float(t[i]), max_Tg_K=float(T[j]), x_max_Tg_m=float(x[j]))
        if "dust_x" in s:
            xd, Td = np.asarray(s["dust_x"][i]), np.asarray(s["dust_T"][i])
            sel = (x >= xd.min() - 2 * dx) & (x <= xd.max() + 2 * dx)
            row.update(max_Td_K=float(Td.max()), x_max_Td_m=float(xd[int(np.argmax(Td))]),
                       cloud_m=[float(xd.min()), float(xd.max())], max_Tg_cloud_K=float(T[sel].max()))
        rows.append(row)
    out = dict(snapshots=rows, max_Tg_overall_K=float(np.max(np.asarray(r.records["max_Tg"]))))
    if "dust_x" in s:
        a = np.array([rw["max_Td_K"] - rw["max_Tg_K"] for rw in rows])
        b = np.array([rw["max_Td_K"] - rw["max_Tg_cloud_K"] for rw in rows])
        tm = np.array([rw["t_ms"] for rw in rows])
        e = estimate(r.records, r.cfg)
        fp = e["from_slip_peak"]
        out.update(t_above_ms=None if e["particle_above_gas_s"] is None else 1e3 * e["particle_above_gas_s"],
                   t_above_snapshots_ms=_crossing(tm, a), t_above_cloud_gas_ms=_crossing(tm, b),
                   T_slip_onset_K=None if fp is None else fp["T_ign_K"],
                   T_step4_onset_K=None if e["from_steps"] is None else e["from_steps"]["T_ign_K"],
                   max_Td_K=float(np.max(np.asarray(r.records["max_Td"]))))
        k = int(np.argmin(np.abs(tm - 15.0)))
        out["at_15ms"] = rows[k]
    return out


def main(argv=None):
    import jax

    jax.config.update("jax_enable_x64", True)
    import _common as C
    from paper_numbers import _run

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dx", type=float, default=8e-3)
    ap.add_argument("--cases", default=",".join(c[0] for c in CASES))
    a = ap.parse_args(argv)
    path = os.path.join(HERE, "results", "t_above_anatomy.json")
    out = dict(C.header(False), benchmark="t_above_anatomy", definitions=__doc__, dx=a.dx, cases={})
    want = set(a.cases.split(","))
    for tag, scene, over in CASES:
        if tag not in want:
            continue
        o = [f"numerics.dx={a.dx}", f"run.t_end={T_END}", f"run.n_snapshots={int(round(T_END / 0.5e-3))}",
             f"run.records_per_snapshot={int(round(0.5e-3 / 5e-6))}"] + over
        r, w = _run(scene, o)
        out["cases"][tag] = dict(scene=scene, overrides=over, wall_s=w, finite=bool(r.summary["finite"]),
                                 energy_rel_error=r.summary["energy_rel_error"], **analyse(r, a.dx))
        c = out["cases"][tag]
        C.log(f"{tag}: t_above {c.get('t_above_ms')} ms, over cloud gas {c.get('t_above_cloud_gas_ms')} ms, "
              f"T_slip {c.get('T_slip_onset_K')} K, 15 ms: {c.get('at_15ms')}")
        C.write_json(out, path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
