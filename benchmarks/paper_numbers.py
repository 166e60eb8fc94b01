#!/usr/bin/env python
"""The paper's inert-run numbers (issue 15), measured at the scenes' resolution and at half its dx, and
the measured effect of each modelling choice of docs/physics.md §10 on them.

The five numbers (Omang, Hauge & Trulsen 2023, sec. 4.2 and Table 3), all from inert runs
(``diffsph.host.ignition.estimate``):

* ``T_slip_K``: exp 6's max T_d at the second relative-velocity peak (the paper: 718 K; the observed
  ignition time "coincides with this second relative velocity peak"), read at the peak's maximum;
  ``T_slip_range_K`` its range over the peak (where the smoothed slip stands above half its prominence);
* ``T_step4_K``: max T_d at the steepest point of the fourth rise of max T_g (the paper: "the ignition
  occurs as the fourth temperature rise is observed");
* exp 28 / exp 29's ``T_slip_K`` and ``T_step4_K`` (Table 3 tests 5-7: 792 / 800 K);
* ``t_above_ms``: when max T_d rises above max T_g for the rest of the run (the paper's Fig. 4: 15.3 ms);
* ``slip2_m_s``: the second relative-velocity peak (the paper: "as high as 200 m/s").

Clocks: ``*_ms`` times are after the membrane's rupture (the run's t = 0, the clock of the paper's Fig.
4); ``*_after_reflection_ms`` after the incident shock's reflection at the end wall (the experiments').

Parts (``--parts``, all by default):

``defaults``  exp6_inert (to 40 ms), exp28_inert and exp29_inert (to 14 ms) at dx = 4 mm and 2 mm with
              the shipped defaults; exp6 gas-only to 40 ms at both resolutions for the sensors: the
              time-integrated relative L1 of each sensor's inert vs gas-only pressure history over 0-40 ms,
              sum |p_inert - p_gas| / sum |p_gas| (the paper: the curves "cover each other almost
              completely"), and the energy conservation of every run.
``choices``   exp6_inert to 40 ms at dx = 4 mm with one choice changed at a time (and exp28/29 to 14 ms
              for the particle thermophysics and the viscosity): what each moves.
``burn``      exp6_burn to 25 ms at dx = 4 mm: eq. (14) at T_5 (default) vs the local gas temperature, and
              eqs. (5), (7) as printed vs the conservative merge: energy error, burnt mass, and the time and
              value of the burn-intensity peak.

    python benchmarks/paper_numbers.py                 # ~2 h on 2 shared cores
    python benchmarks/paper_numbers.py --parts burn    # ~10 min

Writes results/paper_numbers.json (after every case, with ``complete`` false until the end).
"""
from __future__ import annotations

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

T_LONG, T_SHORT, T_BURN = 40e-3, 14e-3, 25e-3

#: (tag, overrides, also exp28/29) -- one choice at a time against the defaults (docs/physics.md §10)
CHOICES = (
    ("thermo_constant_cd900", ['cloud.thermo="constant"', "cloud.c_d=900.0"], True),
    ("viscosity_chapman_enskog", ['coupling.viscosity="chapman_enskog"'], True),
    ("conductivity_prandtl", ['coupling.conductivity="prandtl"'], False),
    ("viscosity_chapman_enskog_prandtl", ['coupling.viscosity="chapman_enskog"', 'coupling.conductivity="prandtl"'],
     False),
    ("previous_defaults", ['cloud.thermo="constant"', "cloud.c_d=900.0", 'coupling.viscosity="chapman_enskog"',
                           'coupling.conductivity="prandtl"'], True),
    ("melt_width_1K", ["cloud.melt_width=1.0"], False),
    ("nusselt_ranz_marshall", ['coupling.heat="ranz_marshall"'], False),
    ("drag_heating_split", ['coupling.drag_heating="split"'], False),
    ("radiation_off", ["coupling.radiation=false"], False),
    ("drag_gilbert", ['coupling.drag="gilbert"'], False),
    ("collision_harris_crighton", ["coupling.collision=true"], False),
    ("collision_slip", ["coupling.collision=true", 'coupling.collision_law="slip"'], False),
)


def _over(t_end, dx, per_ms):
    n_snap = int(round(t_end / 0.5e-3))
    rec = int(round(per_ms * 0.5))
    return [f"run.t_end={t_end}", f"run.n_snapshots={n_snap}", f"run.records_per_snapshot={rec}",
            f"numerics.dx={dx}"]


def _run(scene, over):
    from diffsph.host.api import run
    from diffsph.scenes.load import load_scene

    t0 = time.perf_counter()
    r = run(load_scene(scene, list(over)), check=False)
    return r, time.perf_counter() - t0


def _numbers(r, wall):
    """The inert-run numbers of one run (module docstring)."""
    import numpy as np

    from diffsph.host.ignition import estimate

    s = r.summary
    out = dict(wall_s=wall, finite=bool(s["finite"]), error=s["error"], t_end_s=s["t_end_s"],
               energy_rel_error=s["energy_rel_error"], max_particle_temperature_K=s.get("max_particle_temperature_K"),
               max_drag_acceleration_m_s2=s.get("max_drag_acceleration_m_s2"),
               max_collision_acceleration_m_s2=s.get("max_collision_acceleration_m_s2"),
               collision_to_drag_acceleration=s.get("collision_to_drag_acceleration"))
    rec = {k: np.asarray(v) for k, v in r.records.items()}
    n = len(rec["t"])
    if not out["finite"]:  # keep the records up to the failure
        good = np.nonzero(rec["err_code"] == 0)[0]
        n = int(good[-1]) + 1 if len(good) else 1
        rec = {k: v[:n] for k, v in rec.items()}
    if n < 3:
        return out
    e = estimate(rec, r.cfg)
    tr = e["t_reflection_s"]
    out["t_reflection_ms"] = None if tr is None else 1e3 * tr
    ms = lambda v: None if v is None else 1e3 * v  # noqa: E731
    fp, fs = e["from_slip_peak"], e["from_steps"]
    if fp is not None:
        out.update(T_slip_K=fp["T_ign_K"], T_slip_range_K=fp["T_range_K"], slip2_m_s=fp["dv_m_s"], t_slip_ms=ms(fp["t"]),
                   t_slip_after_reflection_ms=ms(fp["t_after_reflection"]), slip2_extent_ms=[ms(fp["t_start"]),
                                                                                            ms(fp["t_end"])])
    out["slip_peaks_m_s"] = [p["dv_m_s"] for p in e["slip_peaks"]]
    out["slip_peak_times_ms"] = [ms(p["t"]) for p in e["slip_peaks"]]
    if fs is not None:
        out.update(T_step4_K=fs["T_ign_K"], T_step4_range_K=fs["T_range_K"], t_step4_ms=ms(fs["t_mid"]),
                   t_step4_after_reflection_ms=ms(fs["t_mid_after_reflection"]))
    out["step_times_ms"] = [ms(st["t_mid"]) for st in e["steps"]]
    out["t_above_ms"] = ms(e["particle_above_gas_s"])
    t = rec["t"]
    out["max_Tg_at_15_3ms_K"] = float(np.interp(15.3e-3, t, rec["max_Tg"])) if t[-1] >= 15.3e-3 else None
    out["max_Td_at_15_3ms_K"] = float(np.interp(15.3e-3, t, rec["max_Td"])) if t[-1] >= 15.3e-3 else None
    return out


def _sensor_l1(gas, inert, t_max):
    """Per sensor: sum |p_inert - p_gas| / sum |p_gas| over the records up to t_max (same record clock)."""
    import numpy as np

    t = np.asarray(gas.records["t"])
    assert np.allclose(t, np.asarray(inert.records["t"]))
    sel = t <= t_max + 1e-12
    pg, pc = np.asarray(gas.records["p_sensors"])[sel], np.asarray(inert.records["p_sensors"])[sel]
    names = gas.cfg["sensors"]["names"]
    return {n: float(np.sum(np.abs(pc[:, k] - pg[:, k])) / np.sum(np.abs(pg[:, k]))) for k, n in enumerate(names)}


def part_defaults(C, out, save):
    res = out.setdefault("defaults", {})
    for dx, per_ms in ((4e-3, 400), (2e-3, 800)):
        key = f"dx{dx * 1e3:g}mm"
        row = res.setdefault(key, {"dx": dx})
        inert, w = _run("exp6_inert", _over(T_LONG, dx, per_ms))
        row["exp6"] = _numbers(inert, w)
        C.log(f"defaults {key} exp6: {row['exp6']}")
        save()
        gas, wg = _run("exp6", _over(T_LONG, dx, per_ms))
        row["gas_only_wall_s"] = wg
        row["gas_only_energy_rel_error"] = gas.summary["energy_rel_error"]
        row["sensor_l1"] = _sensor_l1(gas, inert, T_LONG)
        C.log(f"defaults {key} sensor L1: {row['sensor_l1']}")
        del gas, inert
        save()
        for scene in ("exp28_inert", "exp29_inert"):
            r, w = _run(scene, _over(T_SHORT, dx, per_ms))
            row[scene.split("_")[0]] = _numbers(r, w)
            C.log(f"defaults {key} {scene}: {row[scene.split('_')[0]]}")
            save()


def part_choices(C, out, save):
    res = out.setdefault("choices", {})
    dx, per_ms = 4e-3, 400
    for tag, over, also_28_29 in CHOICES:
        row = res.setdefault(tag, {"overrides": over})
        r, w = _run("exp6_inert", _over(T_LONG, dx, per_ms) + over)
        row["exp6"] = _numbers(r, w)
        C.log(f"choice {tag} exp6: {row['exp6']}")
        save()
        if also_28_29:
            for scene in ("exp28_inert", "exp29_inert"):
                r, w = _run(scene, _over(T_SHORT, dx, per_ms) + over)
                row[scene.split("_")[0]] = _numbers(r, w)
                save()


def _burn_numbers(r, wall):
    import numpy as np

    s = r.summary
    rec = r.records
    t = np.asarray(rec["t"])
    b = np.asarray(rec["burn_rate"])
    i = int(np.argmax(b))
    return dict(wall_s=wall, finite=bool(s["finite"]), error=s["error"], energy_rel_error=s["energy_rel_error"],
                momentum_note="eqs. (5), (7) as printed also change the momentum; not measured here",
                burnt_mass_fraction=s.get("burnt_mass_fraction"), burn_rate_peak_kg_m2_s=float(b[i]),
                burn_rate_peak_ms=1e3 * float(t[i]),
                burn_rate_peak_after_reflection_ms=1e3 * (float(t[i]) - float(s["t_reflection_s"])),
                burn_duration_ms=1e3 * float(np.ptp(t[b > 0.1 * b[i]])) if b[i] > 0 else None)


def part_burn(C, out, save):
    res = out.setdefault("burn", {})
    dx, per_ms = 4e-3, 400
    for tag, over in (("default_T5_merge", []), ("oh_gas_local", ['burn.oh_temperature="gas_local"']),
                      ("mass_exchange_printed", ['burn.mass_exchange="printed"'])):
        r, w = _run("exp6_burn", _over(T_BURN, dx, per_ms) + over)
        res[tag] = dict(overrides=over, **_burn_numbers(r, w))
        C.log(f"burn {tag}: {res[tag]}")
        save()


def main(argv=None):
    import jax

    jax.config.update("jax_enable_x64", True)
    import _common as C

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--parts", default="defaults,choices,burn")
    a = ap.parse_args(argv)
    path = os.path.join(HERE, "results", "paper_numbers.json")
    out = dict(C.header(False), benchmark="paper_numbers", definitions=__doc__, complete=False,
               targets=dict(exp6_T_ign_K=718.0, exp28_T_ign_K=792.0, exp29_T_ign_K=800.0, t_above_ms=15.3,
                            slip2_m_s=200.0))

    def save():
        C.write_json(out, path)

    parts = {"defaults": part_defaults, "choices": part_choices, "burn": part_burn}
    for p in a.parts.split(","):
        parts[p](C, out, save)
    out["complete"] = True
    save()
    return 0


if __name__ == "__main__":
    sys.exit(main())
