#!/usr/bin/env python
"""The paper's inert-run numbers (issue 15), measured at the scenes' resolution and at half its dx, and
the measured effect of each modelling choice of docs/physics.md §10 on them.

The five numbers (Omang, Hauge & Trulsen 2023, sec. 4.2 and Table 3), all from inert runs
(``diffsph.host.ignition.estimate``):

* ``T_slip_K``: exp 6's max T_d at the second relative-velocity peak (the paper: 718 K; the observed
  ignition time "coincides with this second relative velocity peak"), read at the peak's onset
  (``diffsph.host.ignition``'s default reading; ``T_slip_at_max_K`` at the slip maximum, the reading
  before); ``T_slip_range_K`` its range over the peak (where the smoothed slip stands above half its
  prominence);
* ``T_step4_K``: max T_d at the onset of the fourth rise of max T_g (the paper: "the ignition occurs as
  the fourth temperature rise is observed"; ``T_step4_steepest_K`` at its steepest point, the reading
  before);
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
    python benchmarks/paper_numbers.py --parts defaults --dx 2e-3 --scenes exp6      # one resolution, one group
    python benchmarks/paper_numbers.py --reanalyse     # the numbers again from the saved records (seconds)

Writes results/paper_numbers.json after every case, merged into what the file already holds (so
processes measuring different cases can run side by side; the file is locked while it is written);
``complete`` is true once every case of every part is there. Each case also carries the date,
command and git revision that measured it (``measured``). The records of every run are kept in
results/paper_numbers_records/<part>_<key>_<case>.npz (not committed) so that ``--reanalyse``
recomputes the numbers with the current ``diffsph.host.ignition`` definitions without a rerun (and
draws results/paper_numbers_exp6_<dx>.png, the Fig. 4/5-style figure of exp 6's default runs).
"""
from __future__ import annotations

import argparse
import fcntl
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

T_LONG, T_SHORT, T_BURN, T_IGN = 40e-3, 14e-3, 25e-3, 10e-3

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


RECORDS = os.path.join(HERE, "results", "paper_numbers_records")
SCENE_OF = {"exp6": "exp6_inert", "exp28": "exp28_inert", "exp29": "exp29_inert", "gas": "exp6"}


def _keep(r, name, scene, over):
    """Save a run's records (and how to rebuild its config) for ``--reanalyse``."""
    import numpy as np

    os.makedirs(RECORDS, exist_ok=True)
    np.savez_compressed(os.path.join(RECORDS, name + ".npz"), **{k: np.asarray(v) for k, v in r.records.items()},
                        _scene=np.array(scene), _over=np.array(json.dumps(list(over))),
                        _summary=np.array(json.dumps({k: r.summary.get(k) for k in ("finite", "error", "t_end_s",
                                                                                      "energy_rel_error")})))


def _numbers(r, wall):
    """The inert-run numbers of one run (module docstring)."""
    s = r.summary
    out = dict(wall_s=wall, finite=bool(s["finite"]), error=s["error"], t_end_s=s["t_end_s"],
               energy_rel_error=s["energy_rel_error"], max_particle_temperature_K=s.get("max_particle_temperature_K"),
               max_drag_acceleration_m_s2=s.get("max_drag_acceleration_m_s2"),
               max_collision_acceleration_m_s2=s.get("max_collision_acceleration_m_s2"),
               collision_to_drag_acceleration=s.get("collision_to_drag_acceleration"))
    out.update(_from_records(r.records, r.cfg, out["finite"]))
    return out


def _from_records(records, cfg, finite):
    """The numbers that the records alone give (``diffsph.host.ignition.estimate``)."""
    import numpy as np

    from diffsph.host.ignition import estimate

    out = {}
    rec = {k: np.asarray(v) for k, v in records.items()}
    n = len(rec["t"])
    if not finite:  # keep the records up to the failure
        good = np.nonzero(rec["err_code"] == 0)[0]
        n = int(good[-1]) + 1 if len(good) else 1
        rec = {k: v[:n] for k, v in rec.items()}
    if n < 3:
        return out
    e = estimate(rec, cfg)
    alt = estimate(rec, cfg, step_point="steepest", slip_point="peak")  # the readings used before
    tr = e["t_reflection_s"]
    out["t_reflection_ms"] = None if tr is None else 1e3 * tr
    ms = lambda v: None if v is None else 1e3 * v  # noqa: E731
    fp, fs = e["from_slip_peak"], e["from_steps"]
    if fp is not None:
        out.update(T_slip_K=fp["T_ign_K"], T_slip_at_max_K=alt["from_slip_peak"]["T_ign_K"], t_slip_onset_ms=ms(fp["t_read"]),
                   T_slip_range_K=fp["T_range_K"], slip2_m_s=fp["dv_m_s"], t_slip_ms=ms(fp["t"]),
                   t_slip_after_reflection_ms=ms(fp["t_after_reflection"]), slip2_extent_ms=[ms(fp["t_start"]),
                                                                                            ms(fp["t_end"])])
    out["slip_peaks_m_s"] = [p["dv_m_s"] for p in e["slip_peaks"]]
    out["slip_peak_times_ms"] = [ms(p["t"]) for p in e["slip_peaks"]]
    if fs is not None:
        out.update(T_step4_K=fs["T_ign_K"], T_step4_steepest_K=alt["from_steps"]["T_ign_K"],
                   t_step4_onset_ms=ms(fs["t_read"]), T_step4_range_K=fs["T_range_K"], t_step4_ms=ms(fs["t_mid"]),
                   t_step4_after_reflection_ms=ms(fs["t_mid_after_reflection"]))
    out["step_times_ms"] = [ms(st["t_mid"]) for st in e["steps"]]
    out["t_above_ms"] = ms(e["particle_above_gas_s"])
    t = rec["t"]
    out["max_Tg_at_15_3ms_K"] = float(np.interp(15.3e-3, t, rec["max_Tg"])) if t[-1] >= 15.3e-3 else None
    out["max_Td_at_15_3ms_K"] = float(np.interp(15.3e-3, t, rec["max_Td"])) if t[-1] >= 15.3e-3 else None
    return out


def _sensor_l1(gas, inert, names, t_max):
    """Per sensor: sum |p_inert - p_gas| / sum |p_gas| over the records up to t_max (same record clock);
    ``gas``, ``inert``: records."""
    import numpy as np

    t = np.asarray(gas["t"])
    assert np.allclose(t, np.asarray(inert["t"]))
    sel = t <= t_max + 1e-12
    pg, pc = np.asarray(gas["p_sensors"])[sel], np.asarray(inert["p_sensors"])[sel]
    return {n: float(np.sum(np.abs(pc[:, k] - pg[:, k])) / np.sum(np.abs(pg[:, k]))) for k, n in enumerate(names)}


_GIT = []  # the revision this process started from (a later commit does not change the code it runs)


def _stamp(C):
    if not _GIT:
        _GIT.append(C.versions()["diffsph_git"])
    return dict(date=C.now_iso(), command=" ".join(["python"] + sys.argv), git=_GIT[0], loadavg=C.loadavg())


def part_defaults(C, out, save, dxs=(4e-3, 2e-3), scenes=("exp6", "exp28", "exp29")):
    res = out.setdefault("defaults", {})
    for dx in dxs:
        per_ms = int(round(400 * 4e-3 / dx))
        key = f"dx{dx * 1e3:g}mm"
        row = res.setdefault(key, {"dx": dx})
        over = _over(T_LONG, dx, per_ms)
        inert = None
        if "exp6" in scenes:
            inert, w = _run("exp6_inert", over)
            _keep(inert, f"defaults_{key}_exp6", "exp6_inert", over)
            row["exp6"] = dict(_numbers(inert, w), measured=_stamp(C))
            C.log(f"defaults {key} exp6: {row['exp6']}")
            inert = inert.records
            save()
        if "exp6_10ms" in scenes:  # the ignition numbers alone (they come before 10 ms): a shorter run
            o = _over(T_IGN, dx, per_ms)
            r, w = _run("exp6_inert", o)
            _keep(r, f"defaults_{key}_exp6to10ms", "exp6_inert", o)
            row["exp6to10ms"] = dict(_numbers(r, w), measured=_stamp(C))
            C.log(f"defaults {key} exp6 to 10 ms: {row['exp6to10ms']}")
            save()
        if "exp6" in scenes or "gas" in scenes:  # "gas" alone: the inert records from an earlier process
            import numpy as np

            gas, wg = _run("exp6", over)
            _keep(gas, f"defaults_{key}_gas", "exp6", over)
            row["gas_only_wall_s"] = wg
            row["gas_only_energy_rel_error"] = gas.summary["energy_rel_error"]
            row["gas_only_max_Tg_K"] = float(np.max(np.asarray(gas.records["max_Tg"])))
            fn = os.path.join(RECORDS, f"defaults_{key}_exp6.npz")
            if inert is None and os.path.exists(fn):
                inert = dict(np.load(fn))
            if inert is not None:
                row["sensor_l1"] = _sensor_l1(gas.records, inert, gas.cfg["sensors"]["names"], T_LONG)
                C.log(f"defaults {key} sensor L1: {row['sensor_l1']}")
            del gas, inert
            save()
        for name in ("exp28", "exp29"):
            if name not in scenes:
                continue
            over = _over(T_SHORT, dx, per_ms)
            r, w = _run(SCENE_OF[name], over)
            _keep(r, f"defaults_{key}_{name}", SCENE_OF[name], over)
            row[name] = dict(_numbers(r, w), measured=_stamp(C))
            C.log(f"defaults {key} {name}: {row[name]}")
            save()


def part_choices(C, out, save, tags=None, t_end=T_LONG, also=True, scenes=("exp6", "exp28", "exp29")):
    res = out.setdefault("choices", {})
    dx, per_ms = 4e-3, 400
    for tag, over, also_28_29 in CHOICES:
        if tags is not None and tag not in tags:
            continue
        also_28_29 = also_28_29 and also
        row = res.setdefault(tag, {"overrides": over})
        o = _over(t_end, dx, per_ms) + over
        if "exp6" in scenes:
            r, w = _run("exp6_inert", o)
            _keep(r, f"choices_{tag}_exp6", "exp6_inert", o)
            row["exp6"] = dict(_numbers(r, w), measured=_stamp(C))
            C.log(f"choice {tag} exp6: {row['exp6']}")
            save()
        if also_28_29:
            for scene in [f"{n}_inert" for n in ("exp28", "exp29") if n in scenes]:
                o = _over(T_SHORT, dx, per_ms) + over
                r, w = _run(scene, o)
                _keep(r, f"choices_{tag}_{scene.split('_')[0]}", scene, o)
                row[scene.split("_")[0]] = dict(_numbers(r, w), measured=_stamp(C))
                C.log(f"choice {tag} {scene}: {row[scene.split('_')[0]]}")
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


def _merge(dst, src):
    for k, v in src.items():
        if isinstance(v, dict) and isinstance(dst.get(k), dict):
            _merge(dst[k], v)
        else:
            dst[k] = v


def _complete(d):
    """Every case of every part is in ``d``."""
    rows = d.get("defaults", {})
    ok = all(all(n in rows.get(k, {}) for n in ("exp6", "exp28", "exp29", "sensor_l1")) for k in ("dx4mm", "dx2mm"))
    ch = d.get("choices", {})
    ok &= all("exp6" in ch.get(tag, {}) and (not also or ("exp28" in ch[tag] and "exp29" in ch[tag]))
              for tag, _, also in CHOICES)
    return ok and all(k in d.get("burn", {}) for k in ("default_T5_merge", "oh_gas_local", "mass_exchange_printed"))


def reanalyse(C, path):
    """Recompute every record-derived number of the results file from the saved records (with the file
    locked: run it when no measuring process is left, or they merge their own rows back in)."""
    with open(path + ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        with open(path) as f:
            d = json.load(f)
        _reanalyse(C, d)
        C.write_json(d, path)


def _reanalyse(C, d):
    import glob

    import numpy as np

    from diffsph.scenes.load import load_scene

    rec_of = {}
    for fn in sorted(glob.glob(os.path.join(RECORDS, "*.npz"))):
        z = np.load(fn)
        rec_of[os.path.basename(fn)[:-4]] = z
    for name, z in rec_of.items():
        part, rest = name.split("_", 1)
        key, case = rest.rsplit("_", 1)
        if part not in ("defaults", "choices") or case == "gas":
            continue
        row = d.get(part, {}).get(key, {}).get(case)
        if row is None:
            continue
        cfg = load_scene(str(z["_scene"]), json.loads(str(z["_over"])))
        records = {k: z[k] for k in z.files if not k.startswith("_")}
        row.update(_from_records(records, cfg, row["finite"]))
        row["reanalysed"] = C.now_iso()
        if part == "defaults" and case == "exp6":  # the Fig. 4/5-style figure, the onsets marked
            from diffsph.host.ignition import estimate
            from diffsph.plots.ignition import plot_ignition

            png = os.path.join(HERE, "results", f"paper_numbers_exp6_{key}.png")
            plot_ignition(records, estimate(records, cfg), png, title=f"exp6_inert, {key}: inert run, ignition estimates")
            row["figure"] = os.path.relpath(png, HERE)
        C.log(f"reanalysed {name}")
    for key, row in d.get("defaults", {}).items():
        g, i = rec_of.get(f"defaults_{key}_gas"), rec_of.get(f"defaults_{key}_exp6")
        if g is not None and i is not None:
            cfg = load_scene("exp6", json.loads(str(g["_over"])))
            row["sensor_l1"] = _sensor_l1(g, i, cfg["sensors"]["names"], T_LONG)
    d["complete"] = _complete(d)


def main(argv=None):
    import jax

    jax.config.update("jax_enable_x64", True)
    import _common as C

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--parts", default="defaults,choices,burn")
    ap.add_argument("--dx", default="4e-3,2e-3", help="defaults: the resolutions [m], comma-separated")
    ap.add_argument("--scenes", default="exp6,exp28,exp29", help="defaults: which of exp6 (with its gas-only "
                    "run), gas (the gas-only run alone), exp6_10ms (exp6 to 10 ms: the ignition numbers only), exp28, exp29")
    ap.add_argument("--choices", default=None, help="choices: which tags (comma-separated; default all)")
    ap.add_argument("--choices-t-end", type=float, default=T_LONG, help="choices: exp6's run length [s] (10e-3 gives "
                    "the ignition numbers without t_above)")
    ap.add_argument("--choices-exp6-only", action="store_true", help="choices: not exp28/29")
    ap.add_argument("--choices-scenes", default="exp6,exp28,exp29", help="choices: which of exp6, exp28, exp29")
    ap.add_argument("--reanalyse", action="store_true", help="recompute the numbers from the saved records")
    a = ap.parse_args(argv)
    _stamp(C)
    path = os.path.join(HERE, "results", "paper_numbers.json")
    if a.reanalyse:
        reanalyse(C, path)
        return 0
    out = dict(C.header(False), benchmark="paper_numbers", definitions=__doc__,
               targets=dict(exp6_T_ign_K=718.0, exp28_T_ign_K=792.0, exp29_T_ign_K=800.0, t_above_ms=15.3,
                            slip2_m_s=200.0))

    def save():
        with open(path + ".lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            d = {}
            if os.path.exists(path):
                with open(path) as f:
                    d = json.load(f)
            _merge(d, out)
            d["complete"] = _complete(d)
            d.pop("nonfinite", None)
            C.write_json(d, path)

    parts = {"defaults": lambda: part_defaults(C, out, save, tuple(float(x) for x in a.dx.split(",")),
                                               tuple(a.scenes.split(","))),
             "choices": lambda: part_choices(C, out, save, None if a.choices is None else set(a.choices.split(",")),
                                             a.choices_t_end, not a.choices_exp6_only,
                                             tuple(a.choices_scenes.split(","))),
             "burn": lambda: part_burn(C, out, save)}
    for p in a.parts.split(","):
        parts[p]()
    save()
    return 0


if __name__ == "__main__":
    sys.exit(main())
