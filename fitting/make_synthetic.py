#!/usr/bin/env python3
"""Generate the synthetic camera curves in ``fitting/data`` (the paper's measured curves are not public).

Each curve is produced by the *full* reactive two-phase simulation (the simulator's own stepper,
``diffsph.core.integrator.start``/``advance``, with the burn model on from the membrane rupture and the
scene's own time step -- not the fit's frozen or coupled shortcuts) at stated "true" burn
parameters, at a finer resolution than the fit's (``--dx``, default the scenes' own dx = 4 mm; the
fits run at 8 mm: a real record was not made at the model's resolution either, so the twin carries
the model's discretisation error, issue 14 item 5), and then corrupted the way a high-speed camera
record is:

1. the model intensity is the cloud's total burn rate (record ``burn_rate``, every ~1 us);
2. frames at ``FPS`` = 20 000 frames/s with a random phase, each frame's exposure centre
   jittered by N(0, ``JITTER`` = 5 us) (the analyst only knows the nominal frame times);
3. each frame averages the intensity over its exposure ``EXPOSURE`` = 40 us;
4. an unknown camera gain (the peak is scaled to ~1000 counts), a constant background
   ``BASELINE`` = 3 % of the peak;
5. multiplicative noise ``NOISE`` = 6 % (Gaussian, one value per frame) plus additive read
   noise 0.5 % of the peak;
6. ``sigma`` column: the noise model's standard deviation at the noiseless frame value.

Times are written on the data clock: zero is the incident shock's reflection at the end wall,
as measured in the same run (``t_reflection_s`` of the run summary).  Each CSV starts with
``#`` comment lines stating its provenance (also in a sidecar ``.json``); the loader skips them.

Usage (from the repository root; ~1 min per curve on two cores)::

    python fitting/make_synthetic.py            # all curves, dx = 4 mm (~4 min each on two cores)
    python fitting/make_synthetic.py exp6 exp6_kv
    python fitting/make_synthetic.py exp6 --dx 2e-3 --noiseless /tmp/truth   # + the noiseless model curve (npz)
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DATA = HERE / "data"

#: the fit's resolution (fitting/*.toml: fit.overrides)
FIT_DX = 8e-3
#: the data's resolution (default of --dx): the scenes' own dx, finer than the fit's
DATA_DX = 4e-3
FPS = 20_000.0
EXPOSURE = 40e-6
JITTER = 5e-6
BASELINE = 0.03
NOISE = 0.06
READ_NOISE = 0.005
T_DATA = (-1.0e-3, 4.5e-3)  # data span on the data clock [s]

#: shared O&H truth (the joint fit's target): c2 [s] (Table 3: 1.39e-5), Ea2 [J/mol] (= Table 3, so the
#: single-experiment fits, which hold Ea2 at Table 3's value, are exact twins)
OH_TRUE = dict(c2=1.10e-5, Ea2=30.85e3)
#: name -> (scene, burn model, true parameters, seed)
TRUTH = {
    "exp6": ("exp6_inert", "oh", dict(OH_TRUE, T_ign=730.0), 6),
    "exp6_kv": ("exp6_inert", "kv", dict(K=30.0e4, T_ign=730.0), 66),
    "exp28": ("exp28_inert", "oh", dict(OH_TRUE, T_ign=760.0), 28),
    "exp29": ("exp29_inert", "oh", dict(OH_TRUE, T_ign=770.0), 29),
    "exp30": ("exp30_inert", "oh", dict(OH_TRUE, T_ign=750.0), 30),
}
#: the fixed parameters: Table 3 test 4 (adopted unit reading, diffsph.burn.presets)
FIXED_PRESET = "test4"


def scene_overrides(model: str, truth: dict, dx: float = DATA_DX) -> list:
    from diffsph.burn.presets import preset

    base = preset(FIXED_PRESET)._asdict()
    base.update(truth)
    ov = [f"numerics.dx={float(dx)!r}"] + [f'burn.model="{model}"', 'burn.preset=""', 'burn.ignition="smooth"', "burn.width=5.0"]
    ov += [f"burn.{k}={float(v)!r}" for k, v in base.items()]
    return ov


def simulate(scene: str, overrides: list, t_end: float, record_dt: float = 1e-6):
    """The full reactive run from the membrane rupture with the scene's own time step (so the fit,
    which builds the same scene, steps exactly alike), recorded every ~``record_dt``.

    Returns (cfg, t, burn_rate, p_sensors, dt, burnt_fraction)."""
    import dataclasses

    import jax

    from diffsph.scenes import load as config
    from diffsph.core import integrator
    from diffsph import scenes

    cfg = config.load_scene(scene, overrides)
    setup = scenes.build(cfg)
    n_sub = max(1, int(round(record_dt / setup.model.dt)))
    model = dataclasses.replace(setup.model, n_sub=n_sub, n_rec=200, n_snap=1)
    state, rec0 = integrator.start(setup.state, setup.params, model)
    recs = [jax.tree.map(lambda a: np.asarray(a)[None], rec0)]
    while float(state.t) < t_end:
        state, (r, _) = integrator.advance(state, setup.params, model)
        recs.append(jax.tree.map(np.asarray, r))
        if int(state.err.code) != 0:
            raise RuntimeError(f"{scene}: the reactive run failed (error code {int(state.err.code)})")
    rec = {k: np.concatenate([x[k] for x in recs]) for k in ("t", "burn_rate", "p_sensors", "dust_mass")}
    burnt = 1.0 - float(rec["dust_mass"][-1]) / float(rec["dust_mass"][0])
    return cfg, setup.model, rec["t"], rec["burn_rate"], rec["p_sensors"], burnt


def corrupt(t_sim, I, t_ref, rng):
    """Frames on the data clock (nominal times, intensity, sigma) from the model intensity."""
    t = np.asarray(t_sim) - t_ref
    C = np.concatenate([[0.0], np.cumsum(0.5 * (I[1:] + I[:-1]) * np.diff(t))])
    phase = rng.uniform(0.0, 1.0 / FPS)
    t_nom = np.arange(T_DATA[0] + phase, T_DATA[1], 1.0 / FPS)
    t_true = t_nom + rng.normal(0.0, JITTER, t_nom.shape)
    avg = (np.interp(t_true + EXPOSURE / 2, t, C) - np.interp(t_true - EXPOSURE / 2, t, C)) / EXPOSURE
    gain = 1000.0 / np.max(avg)
    clean = gain * avg
    peak = np.max(clean)
    sd = np.sqrt((NOISE * clean) ** 2 + (READ_NOISE * peak) ** 2)
    y = BASELINE * peak + clean * (1.0 + NOISE * rng.standard_normal(t_nom.shape)) \
        + READ_NOISE * peak * rng.standard_normal(t_nom.shape)
    return t_nom, y, sd, dict(gain=gain, baseline=BASELINE * peak, phase_s=phase)


def write(name: str, t, y, sd, meta: dict) -> Path:
    from diffsph.fit.data import load_curve

    path = DATA / f"{name}_synthetic.csv"
    lines = ["# SYNTHETIC camera curve -- generated by fitting/make_synthetic.py, not measured data.",
             "# The measured pixel-intensity curves of Omang, Hauge & Trulsen (2023) are not public.",
             f"# scene {meta['scene']} with {' '.join(meta['overrides'])}",
             f"# true parameters (SI): {json.dumps(meta['true_parameters'])}",
             f"# corruption: {FPS:g} frames/s, exposure {EXPOSURE:g} s, jitter {JITTER:g} s, baseline {BASELINE:g} "
             f"of peak, multiplicative noise {NOISE:g}, read noise {READ_NOISE:g} of peak, seed {meta['seed']}",
             f"# time zero: reflection of the incident shock at the end wall, t_sim = {meta['t_reflection_s']!r} s",
             "time_s,intensity,sigma"]
    lines += [f"{a!r},{b!r},{c!r}" for a, b, c in zip(t.tolist(), y.tolist(), sd.tolist())]
    tmp = path.with_suffix(".csv.tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(path)
    load_curve(path)  # validate as the fit will read it
    path.with_suffix(".json").write_text(json.dumps(meta, indent=2) + "\n")
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("names", nargs="*", default=list(TRUTH), help=f"which curves ({', '.join(TRUTH)})")
    ap.add_argument("--dx", type=float, default=DATA_DX, help=f"the data's resolution [m] (default {DATA_DX:g}; "
                    f"the fits run at {FIT_DX:g})")
    ap.add_argument("--noiseless", default=None, metavar="DIR",
                    help="also write DIR/NAME_dxD.npz: the noiseless model curve (t_sim, burn_rate, t_ref) for twins")
    args = ap.parse_args(argv)
    import diffsph
    from diffsph.fit.history import _source_hash, reflection_time

    DATA.mkdir(parents=True, exist_ok=True)
    for name in args.names:
        if name not in TRUTH:
            ap.error(f"unknown curve {name!r}")
        scene, model, truth, seed = TRUTH[name]
        ov = scene_overrides(model, truth, args.dx)
        t0 = time.perf_counter()
        # the reflection is at ~5.5 ms in experiment 6 (earlier for the stronger shocks): run 0.5 ms past the data
        cfg, smodel, t_sim, rate, p_sensors, burnt = simulate(scene, ov, t_end=5.6e-3 + T_DATA[1] + 0.3e-3)
        # the reflection time as `diffsph run` reports it (half-rise of the end-wall sensor)
        t_ref = reflection_time(t_sim, p_sensors, smodel, cfg)
        if args.noiseless:
            Path(args.noiseless).mkdir(parents=True, exist_ok=True)
            np.savez(Path(args.noiseless) / f"{name}_dx{args.dx * 1e3:g}mm.npz", t_sim=t_sim, burn_rate=rate,
                     t_ref=t_ref, burnt=burnt, dx=args.dx)
        rng = np.random.default_rng(seed)
        t, y, sd, extra = corrupt(t_sim, rate, t_ref, rng)
        meta = dict(name=name, synthetic=True, generator="fitting/make_synthetic.py", scene=scene, overrides=ov,
                    burn_model=model, true_parameters={**truth}, fixed_preset=FIXED_PRESET, seed=seed,
                    dx_m=args.dx, fit_dx_m=FIT_DX,
                    t_reflection_s=t_ref, fps=FPS, exposure_s=EXPOSURE, jitter_s=JITTER, baseline_frac=BASELINE,
                    noise_frac=NOISE, read_noise_frac=READ_NOISE, data_span_s=list(T_DATA),
                    burnt_fraction=burnt, dt_s=smodel.dt,
                    diffsph_version=diffsph.__version__, simulator_source_hash=_source_hash(), **extra)
        p = write(name, t, y, sd, meta)
        print(f"{name}: {p.relative_to(HERE.parent)}  t_ref = {t_ref * 1e3:.4f} ms, {len(t)} frames, "
              f"burnt {meta['burnt_fraction']:.3f}, {time.perf_counter() - t0:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
