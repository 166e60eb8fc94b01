"""Host-side driver of one run: build a scene, run it (optionally with a progress bar), check its
health, and summarise it. The differentiable path for fitting uses
:func:`diffsph.core.integrator.simulate`."""
from __future__ import annotations

import time
from dataclasses import dataclass

import jax
import numpy as np

from ..base.errors import SimulationError
from ..base.progress import bar
from ..core import integrator
from ..core.diagnostics import snapshot
from ..core.state import describe_error
from ..exact.riemann import sample
from ..scenes import Setup, build
from .burn_summary import burn_summary
from .measure import density_l1, tube_summary
from .summary import run_summary


@dataclass
class RunResult:
    cfg: dict
    setup: Setup
    final: object
    records: dict  # name -> array (n_records + 1, ...), first row at t = 0
    snapshots: dict  # name -> array (n_snap + 1, ...), first row at t = 0
    wall_s: float
    compile_s: float
    summary: dict


def run(cfg: dict, progress: bool | None = False, check: bool = True, setup: Setup | None = None,
        watch=None) -> RunResult:
    """Run a validated config: ``setup`` (default ``build(cfg)``; pass it when it was built already,
    e.g. to print an estimate first), ``progress`` a bar over the steps (:mod:`diffsph.base.progress`:
    None = when stderr is a terminal, True = always, False = never), ``check`` raise
    :class:`SimulationError` when the run went bad, ``watch(steps_done, steps_total, elapsed_s)`` called
    after every snapshot interval (the CLI's late estimate)."""
    setup = build(cfg) if setup is None else setup
    model = setup.model
    steps_per_snap = model.n_sub * model.n_rec
    pbar = bar(model.n_steps, desc=cfg["scene"]["name"], unit="step", progress=progress, unit_scale=True)
    t0 = time.perf_counter()
    state, rec0 = integrator.start(setup.state, setup.params, model)
    jax.block_until_ready(state)
    snap0 = snapshot(state, setup.params, model)
    recs, snaps = [jax.tree.map(lambda a: np.asarray(a)[None], rec0)], [jax.tree.map(lambda a: np.asarray(a)[None], snap0)]
    t_compile = None
    for i in range(model.n_snap):
        ts = time.perf_counter()
        state, (r, s) = integrator.advance(state, setup.params, model)
        jax.block_until_ready(state)
        if t_compile is None:
            t_compile = time.perf_counter() - ts  # first call: compile + one interval
        recs.append(jax.tree.map(np.asarray, r))
        snaps.append(jax.tree.map(lambda a: np.asarray(a)[None], s))
        pbar.update(steps_per_snap)
        pbar.set_postfix_str(f"t = {float(state.t):.4g} s", refresh=False)
        if watch is not None:
            watch((i + 1) * steps_per_snap, model.n_steps, time.perf_counter() - t0)
        if int(state.err.code) != 0:
            break
    pbar.close()
    wall = time.perf_counter() - t0
    records = {k: np.concatenate([np.asarray(r[k]) for r in recs]) for k in recs[0]}
    snapshots = {k: np.concatenate([s[k] for s in snaps]) for k in snaps[0]}
    # the compile share: the first interval minus a later one's run time
    if model.n_snap > 1:
        per = (wall - t_compile) / max(1, len(recs) - 2)
        compile_s = max(0.0, t_compile - per)
    else:
        compile_s = float("nan")
    res = RunResult(cfg, setup, state, records, snapshots, wall, compile_s, {})
    res.summary = summarise(res)
    if check and not res.summary["finite"]:
        raise SimulationError(res.summary["error"])
    return res


def error_text(err, cfg, final_state) -> str:
    code = int(err.code)
    if code == 0:
        return ""
    return (f"simulation failed: {describe_error(code)} (first at step {int(err.step)}, t = {float(err.t):.6e} s, "
            f"particle {int(err.index)}); max Courant number {float(err.cfl_max):.3f}")


def summarise(res: RunResult) -> dict:
    cfg, setup, rec = res.cfg, res.setup, res.records
    err = res.final.err
    m0, e0 = float(rec["mass"][0]), float(rec["energy"][0])
    out = dict(
        scene=cfg["scene"]["name"],
        particles=setup.meta["particles"],
        cloud_particles=setup.meta["cloud_particles"],
        stencil=setup.meta["stencil"],
        steps=int(res.final.step),
        dt_s=setup.model.dt,
        wall_s=res.wall_s,
        compile_s=res.compile_s,
        t_end_s=float(res.final.t),
        finite=int(err.code) == 0,
        error=error_text(err, cfg, res.final),
        cfl_max=float(err.cfl_max),
        mass_rel_error=abs(float(rec["mass"][-1]) - m0) / abs(m0),
        energy_rel_error=abs(float(rec["energy"][-1]) - e0) / abs(e0),
        dtype=cfg["numerics"]["dtype"],
    )
    kind = cfg["scene"]["kind"]
    snaps = res.snapshots
    if kind == "riemann" and out["finite"]:
        L, R = cfg["left"], cfg["right"]
        x, rho = snaps["x"][-1], snaps["rho"][-1]
        re, _, _ = sample(x, float(snaps["t"][-1]), cfg["domain"]["x_membrane"], (L["rho"], L["u"], L["p"]),
                          (R["rho"], R["u"], R["p"]), cfg["gas"]["gamma"])
        win = cfg["run"]["l1_window"] or [cfg["domain"]["x_min"], cfg["domain"]["x_max"]]
        out["l1_density"] = density_l1(x, rho, re, cfg["domain"]["x_min"], cfg["domain"]["x_max"], window=win)
    if kind == "tube":
        s = tube_summary(rec["t"], rec["p_sensors"], rec["T_sensors"], setup.meta["sensor_names"],
                         list(cfg["sensors"]["positions"]), cfg)
        out.update({k: v for k, v in s.items() if k != "ideal"})
        out["ideal"] = s["ideal"]
    if setup.state.dust is not None:
        out.update(run_summary(res))
        if "burn_rate" in rec:
            out.update(burn_summary(rec, out, reference=cfg["burn"].get("time_reference", "reflection")))
    return out
