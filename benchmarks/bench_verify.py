#!/usr/bin/env python
"""Accuracy figures of the two-phase and combustion physics, re-measured for ``RESULTS.md``.

The docs (docs/two_phase.md, docs/combustion.md) quote these figures; each row here has an id they
link to. Every figure is a run of a built-in scene and a number from its summary or records, so the
row says which scene, which overrides and what the reference is. The tests (``tests/test_twophase_*``,
``tests/test_combustion_*``) assert bounds on the same quantities at coarser settings.

Rows (``--parts``, all by default):

``dustywave``   dusty sound wave, weak (K = 1, ``dustywave``) and strong (K = 100, ``dustywave_strong``)
                drag: gas/dust velocity L1 against the analytic dispersion solution, amplitude and phase
                errors, at N = 32 ... 256; orders between successive N.
``dustyshock``  steady two-fluid dusty shock: gas and dust velocity L1 against the ODE solution at
                dx = 0.4, 0.2, 0.1; orders.
``relaxed``     far behind a dusty shock (``dustyshock_relaxed``, 2 um Al, loading 0.5): p, T_g, T_d, rho_g
                against the mixture's Rankine-Hugoniot jump.
``conservation`` a closed 1 m tube, shock through a 10 um cloud with drag, heat, radiation and collisions:
                total mass and energy change (relative, whole run).
``combustion``  ``burn_box`` (closed box, burning cloud): total mass and energy through complete K&V burnout; O&H
                with heat release Q = 1e5 J/kg: the largest |E(t) - E(0) - Q x burnt mass(t)|.
``gradients``  ``burn_box`` heated through T_ign (10 um, first-order gas): ``jax.grad`` of the burnt mass with
                respect to K (K&V), c2, E_a2 (O&H) and T_ign against central differences (steps 1e-4
                relative, 0.01 K).
``exp6_inert``  exp6 with and without the paper's inert cloud at the scene resolution (dx = 4 mm) to 12 ms:
                sensor changes S1-S7 (0.25 ms median windows) before and after the shock reflected
                through the cloud passes each sensor; p5 at S8 (cloud / gas - 1) with all terms and with
                drag alone; first and second peak of the maximum relative velocity; max T_d at the
                incident reflection.

``--quick``: the weak dusty wave at N = 16, 32, the relaxed jump and one closed-tube run (numbers not
meaningful; the exp6 runs take minutes and are left out unless named in ``--parts``, then at dx = 16 mm
to 8.6 ms).

Usage: ``python benchmarks/bench_verify.py --out results/verify.json [--quick] [--parts dustywave,relaxed]
[--update]`` (``--update``: re-measure only the parts named, keep the file's other rows).
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as C  # noqa: E402

def _run(scene, over):
    from diffsph.host.api import run
    from diffsph.scenes.load import load_scene

    t0 = time.perf_counter()
    r = run(load_scene(scene, list(over)))
    return r, time.perf_counter() - t0


def _orders(xs, es):
    return [math.log(es[i] / es[i + 1]) / math.log(xs[i + 1] / xs[i]) if es[i] > 0 and es[i + 1] > 0 else None
            for i in range(len(es) - 1)]


def part_dustywave(quick):
    rows = []
    studies = ((("dustywave", (16, 32)),) if quick else
               (("dustywave", (32, 64, 128, 256)), ("dustywave_strong", (32, 64, 128))))
    for scene, Ns in studies:
        pts = []
        for N in Ns:
            over = [f"numerics.particles={N}"]
            r, w = _run(scene, over)
            dw = r.summary["dustywave"]
            pts.append(dict(N=N, wall_s=w, finite=bool(r.summary["finite"]), **dw))
        g = [p["gas_velocity_l1"] for p in pts]
        d = [p["dust_velocity_l1"] for p in pts]
        rows.append(dict(id=f"verify-{scene}", scene=scene, points=pts, order_gas=_orders(list(Ns), g),
                         order_dust=_orders(list(Ns), d), command=f"diffsph run {scene} --set numerics.particles=N --json"))
    return rows


def part_dustyshock(quick):
    dxs = (0.4, 0.2) if quick else (0.4, 0.2, 0.1)
    pts = []
    for dx in dxs:
        r, w = _run("dustyshock", [f"numerics.dx={dx}"])
        ds = r.summary["dustyshock"]
        pts.append(dict(dx=dx, wall_s=w, finite=bool(r.summary["finite"]),
                        gas_velocity_l1=ds["gas_velocity_l1"], dust_velocity_l1=ds["dust_velocity_l1"],
                        shock_x=ds["shock_x"], shock_x_exact=ds["shock_x_exact"]))
    inv = [1.0 / dx for dx in dxs]
    return [dict(id="verify-dustyshock", scene="dustyshock", points=pts,
                 order_gas=_orders(inv, [p["gas_velocity_l1"] for p in pts]),
                 order_dust=_orders(inv, [p["dust_velocity_l1"] for p in pts]),
                 command="diffsph run dustyshock --set numerics.dx=DX --json")]


def part_relaxed(quick):
    r, w = _run("dustyshock_relaxed", [])
    s = r.summary["dustyshock_relaxed"]
    return [dict(id="verify-relaxed-jump", scene="dustyshock_relaxed", wall_s=w, finite=bool(r.summary["finite"]),
                 rel_error=s["rel_error"], numerical=s["numerical"], relaxed=s["relaxed"],
                 command="diffsph run dustyshock_relaxed --json")]


def part_conservation(quick):
    import numpy as np

    rows = []
    for heating in ("gas",) if quick else ("gas", "split"):
        r, w = _run("closed_cloud", [f'coupling.drag_heating="{heating}"'])
        M, E = np.asarray(r.records["mass"]), np.asarray(r.records["energy"])
        rows.append(dict(id=f"verify-conservation-{heating}", drag_heating=heating, wall_s=w,
                         finite=bool(r.summary["finite"]), mass_rel_change=float(np.max(np.abs(M - M[0])) / M[0]),
                         energy_rel_change=float(np.max(np.abs(E - E[0])) / E[0]),
                         max_particle_temperature_K=r.summary["max_particle_temperature_K"],
                         command=f'diffsph run closed_cloud --set coupling.drag_heating="{heating}" --json'))
    return rows


def part_exp6_inert(quick):
    import numpy as np

    from diffsph.host import measure

    dx = 16e-3 if quick else 4e-3
    t_end = 8.6e-3 if quick else 12e-3
    base = [f"run.t_end={t_end}", "run.n_snapshots=4", f"run.records_per_snapshot={int(round(t_end / 5e-6 / 4))}",
            f"numerics.dx={dx}"]
    runs = {}
    for tag, scene, over in (("gas", "exp6", []), ("inert", "exp6_inert", []),
                             ("drag_only", "exp6_inert", ['coupling.heat="off"', "coupling.radiation=false"])):
        r, w = _run(scene, base + over)
        runs[tag] = (r, w)
    (g, wg), (c, wc), (dr, wd) = runs["gas"], runs["inert"], runs["drag_only"]
    cfg = g.cfg
    names = cfg["sensors"]["names"]
    t = np.asarray(g.records["t"])
    whole = {n: float(t[-1]) for n in names}
    arr = measure.reflected_arrivals(cfg, g.summary["t_reflection_s"])
    pg, pc, pd = (np.asarray(x.records["p_sensors"]) for x in (g, c, dr))
    before = measure.sensor_changes(t, pg, pc, names, {n: min(arr[n], t[-1]) for n in names})
    overall = measure.sensor_changes(t, pg, pc, names, whole)
    drag_overall = measure.sensor_changes(t, pg, pd, names, whole)
    rec = c.records
    tt, dv = np.asarray(rec["t"]), np.asarray(rec["max_dv"])
    first = float(np.max(dv[tt < 6e-3]))
    late = (tt > 7e-3) & (tt < min(8.6e-3, tt[-1]))
    second = float(np.max(dv[late])) if late.any() else None
    t2 = float(tt[late][np.argmax(dv[late])]) if late.any() else None
    t_ref = c.summary["t_reflection_s"]
    Td_ref = float(np.interp(t_ref, tt, np.asarray(rec["max_Td"])))
    row = dict(id="verify-exp6-inert", dx=dx, t_end=t_end, wall_s=dict(gas=wg, inert=wc, drag_only=wd),
               finite=bool(g.summary["finite"] and c.summary["finite"] and dr.summary["finite"]),
               reflected_arrival_s=arr,
               change_before_reflected={n: before[n][0] for n in names},
               change_overall={n: overall[n][0] for n in names},
               change_overall_at_s={n: overall[n][1] for n in names},
               change_overall_drag_only={n: drag_overall[n][0] for n in names},
               p5_gas_Pa=g.summary["p5_Pa"], p5_inert_Pa=c.summary["p5_Pa"], p5_drag_only_Pa=dr.summary["p5_Pa"],
               p5_change=c.summary["p5_Pa"] / g.summary["p5_Pa"] - 1.0,
               p5_change_drag_only=dr.summary["p5_Pa"] / g.summary["p5_Pa"] - 1.0,
               dv_first_peak_m_s=first, dv_second_peak_m_s=second, dv_second_peak_t_s=t2,
               max_Td_at_reflection_K=Td_ref, max_Td_initial_K=float(rec["max_Td"][0]),
               command=f"bench_verify.py --parts exp6_inert (exp6 / exp6_inert, dx = {dx}, t_end = {t_end})")
    return [row]


def part_combustion(quick):
    """burn_box: complete K&V burnout (mass, energy), and O&H with heat release Q: E(t) - E(0) = Q x burnt."""
    import numpy as np

    rows = []
    r, w = _run("burn_box", [])
    rec = r.records
    M, E, md = (np.asarray(rec[k]) for k in ("mass", "energy", "dust_mass"))
    rows.append(dict(id="verify-burnout-conservation", scene="burn_box", wall_s=w, finite=bool(r.summary["finite"]),
                     burnt_fraction=float(1.0 - md[-1] / md[0]), mass_rel_change=float(np.max(np.abs(M - M[0])) / M[0]),
                     energy_rel_change=float(np.max(np.abs(E - E[0])) / E[0]), command="diffsph run burn_box --json"))
    Q = 1.0e5
    r, w = _run("burn_box", ['burn.model="oh"', f"burn.heat_release={Q}", "cloud.u0=0.0", "run.t_end=2e-4"])
    rec = r.records
    E, md = np.asarray(rec["energy"]), np.asarray(rec["dust_mass"])
    burnt = md[0] - md
    rows.append(dict(id="verify-heat-release", scene="burn_box", wall_s=w, finite=bool(r.summary["finite"]), Q_J_kg=Q,
                     burnt_fraction=float(burnt[-1] / md[0]),
                     max_error_rel_to_E=float(np.max(np.abs((E - E[0]) - Q * burnt)) / E[0]),
                     max_error_rel_to_released=float(np.max(np.abs((E - E[0]) - Q * burnt)) / max(Q * burnt[-1], 1e-300)),
                     command=f'diffsph run burn_box --set burn.model="oh" --set burn.heat_release={Q} --set cloud.u0=0 '
                             '--set run.t_end=2e-4 --json'))
    return rows


def part_gradients(quick):
    """jax.grad of the burnt mass through the whole reactive run (burn_box heated through T_ign) against
    central differences (the set-up of tests/test_combustion_gradients.py)."""
    import jax
    import jax.numpy as jnp

    from diffsph.core import integrator
    from diffsph.scenes.load import load_scene
    from diffsph.scenes import build

    base = ["cloud.diameter=10e-6", "cloud.T0=600.0", "cloud.u0=0.0", "burn.T_ign=800.0", "burn.width=10.0",
            "run.t_end=3e-4", "run.n_snapshots=1", "run.records_per_snapshot=2", "numerics.second_order=false"]
    rows = []
    for model, extra, names in (("kv", ["burn.K=2e7"], ("K", "T_ign")), ("oh", [], ("c2", "Ea2", "T_ign"))):
        su = build(load_scene("burn_box", base + [f'burn.model="{model}"'] + extra))

        def burnt(params, su=su):
            final = integrator.simulate(su.state, params, su.model)[0]
            return 1.0 - jnp.sum(final.dust.m) / jnp.sum(su.state.dust.m)

        f, vg = jax.jit(burnt), jax.jit(jax.value_and_grad(burnt))
        p = su.params
        t0 = time.perf_counter()
        val, g = vg(p)
        for name in names:
            x = float(getattr(p, name))
            h = 0.01 if name == "T_ign" else 1e-4 * abs(x)
            up = p._replace(**{name: jnp.asarray(x + h, p.K.dtype)})
            dn = p._replace(**{name: jnp.asarray(x - h, p.K.dtype)})
            fd = (float(f(up)) - float(f(dn))) / (2 * h)
            ad = float(getattr(g, name))
            rows.append(dict(id=f"verify-grad-{model}-{name.replace('_', '')}", model=model, param=name, value=x,
                             fd_step=h, burnt=float(val), grad=ad, fd=fd, rel_diff=abs(ad - fd) / abs(fd) if fd else None,
                             finite=bool(jnp.isfinite(ad))))
        rows[-1]["wall_s"] = time.perf_counter() - t0
    return rows


PARTS = dict(dustywave=part_dustywave, dustyshock=part_dustyshock, relaxed=part_relaxed,
             conservation=part_conservation, combustion=part_combustion, gradients=part_gradients,
             exp6_inert=part_exp6_inert)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=os.path.join(C.HERE, "results", "verify.json"))
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--parts", default=None, help=f"comma list of {', '.join(PARTS)} (default all; "
                                                  "--quick: dustywave, relaxed, conservation, combustion)")
    ap.add_argument("--update", action="store_true",
                    help="keep the rows of the existing --out file that these parts do not re-measure (each kept "
                         "row records the date it was measured in 'measured')")
    a = ap.parse_args(argv)
    if a.parts is None:
        a.parts = "dustywave,relaxed,conservation,combustion" if a.quick else ",".join(PARTS)
    import jax

    jax.config.update("jax_enable_x64", True)
    out = C.header(a.quick)
    out.update(benchmark="verify", definitions=__doc__, rows=[])
    t0 = time.perf_counter()
    for name in a.parts.split(","):
        if name not in PARTS:
            ap.error(f"unknown part {name!r}; known: {', '.join(PARTS)}")
        C.log(f"[verify] {name}")
        out["rows"] += PARTS[name](a.quick)
    out["total_s"] = time.perf_counter() - t0
    out["loadavg_after"] = C.loadavg()
    for r in out["rows"]:
        r.setdefault("measured", out["date"])
    if a.update and os.path.exists(a.out):
        import json

        with open(a.out) as fh:
            old = json.load(fh)
        new_ids = {r["id"] for r in out["rows"]}
        kept = [dict(r, measured=r.get("measured", old.get("date"))) for r in old.get("rows", []) if r["id"] not in new_ids]
        out["rows"] = kept + out["rows"]
        out["updated_parts"] = a.parts.split(",")
        out["command"] += f" (rows of other parts kept from {old.get('date')})"
    out["failed"] = [r["id"] for r in out["rows"] if not r.get("finite", True)
                     or any(not p.get("finite", True) for p in r.get("points", []))]
    bad = C.write_json(out, a.out)
    C.log(f"[verify] wrote {a.out}")
    return 1 if (out["failed"] or bad) else 0


if __name__ == "__main__":
    sys.exit(main())
