"""``diffsph ignition``: the paper's ignition-temperature estimate from an inert run (section 4.2).

    diffsph ignition SCENE [--set section.key=value]... [--observed-time T] [--step N] [--peak N]
                     [--json] [--plot FILE.png]

runs SCENE as an *inert* two-phase tube (``burn.model`` is forced to ``none``; the scene must have a
cloud) and prints (s) the maximum particle temperature at the second relative-velocity peak (the
paper's stand-in for the observed ignition time; ``--peak N`` another), (b) the steps of the maximum
gas temperature curve with the particle temperature within step N (the paper: the 4th), (a) with
``--observed-time T`` (seconds after the incident shock's reflection at the end wall, the experiments'
reference) the maximum particle temperature at that time, and when max T_d rises above max T_g for
good. ``--plot`` draws the Fig. 4/5-style figure with the three marked (:mod:`diffsph.plots.ignition`).
Times are printed on both clocks: after the membrane's rupture (the run's, the paper's Fig. 4) and
after the reflection. Exit codes as ``diffsph run`` (0 ok, 2 user error, 3 a run that went bad).

Wiring (cli/main.py): ``COMMANDS["ignition"] = (HELP, add_arguments, run)``.
"""
from __future__ import annotations

from ..base.errors import ConfigError
from ..base.text import dumps
from ..host.api import run as run_scene
from ..host.cost import estimate_run
from ..host.ignition import estimate
from ..scenes import build, load_scene
from .common import Watch, add_progress, add_set, announce, check_out, progress_setting, write

HELP = "estimate the particle ignition temperature from an inert run (paper section 4.2)"


def add_arguments(p) -> None:
    p.add_argument("scene", help="built-in scene name (see `diffsph scenes`) or a TOML file; it needs a cloud")
    add_set(p)
    p.add_argument("--observed-time", type=float, metavar="T",
                   help="observed ignition time after the shock's reflection at the end wall [s]")
    p.add_argument("--step", type=int, default=4, metavar="N",
                   help="which rise of the maximum gas temperature marks ignition (default 4, the paper's)")
    p.add_argument("--peak", type=int, default=2, metavar="N",
                   help="which relative-velocity peak stands in for the observed ignition time (default 2, the paper's)")
    p.add_argument("--json", action="store_true", help="print the estimate as JSON on stdout")
    add_progress(p)
    p.add_argument("--plot", metavar="FILE.png", help="draw the Fig. 4/5-style figure with the estimates marked")


def _fmt_ms(t):
    return "n/a" if t is None else f"{t * 1e3:8.3f} ms"


def run(args) -> int:
    overrides = list(args.overrides) + ['burn.model="none"']
    cfg = load_scene(args.scene, overrides)
    if not cfg["cloud"]["enabled"]:
        raise ConfigError(f"ignition: scene {args.scene!r} has no particle cloud (cloud.enabled = false)")
    if cfg["scene"]["kind"] != "tube":
        raise ConfigError(f"ignition: scene {args.scene!r} is not a shock tube (scene.kind = {cfg['scene']['kind']!r})")
    if args.step < 1:
        raise ConfigError("ignition: --step must be >= 1")
    if args.observed_time is not None and not (args.observed_time == args.observed_time
                                               and abs(args.observed_time) != float("inf")):
        raise ConfigError(f"ignition: --observed-time {args.observed_time!r} is not a finite time")
    if args.observed_time is not None and not abs(args.observed_time) < cfg["run"]["t_end"]:
        raise ConfigError(f"ignition: --observed-time {args.observed_time:g} s (after the reflection) cannot fall "
                          f"inside a run of run.t_end = {cfg['run']['t_end']:g} s")
    if args.peak < 1:
        raise ConfigError("ignition: --peak must be >= 1")
    dest = check_out(args.plot, "--plot") if args.plot else None
    setup = build(cfg)
    est = estimate_run(setup)
    what = f"{cfg['scene']['name']} (inert)"
    announce(what, est)
    res = run_scene(cfg, progress=progress_setting(args), check=True, setup=setup, watch=Watch(what, est))
    try:
        e = estimate(res.records, cfg, observed_time_s=args.observed_time, step=args.step, slip_peak=args.peak)
    except ValueError as err:
        raise ConfigError(f"ignition: {err}") from None
    e["scene"] = cfg["scene"]["name"]
    e["step_used"] = args.step
    e["peak_used"] = args.peak
    e["clock"] = "t: after membrane rupture (the run's clock, the paper's Fig. 4); *_after_reflection: after the " \
                 "incident shock's reflection at the end wall (the experiments')"
    e["max_relative_velocity_m_s"] = res.summary.get("max_relative_velocity_m_s")
    for k in ("max_drag_acceleration_m_s2", "max_collision_acceleration_m_s2"):
        e[k] = res.summary.get(k)
    if dest is not None:
        from ..plots.ignition import plot_ignition

        e["plot"] = plot_ignition(res.records, e, dest, title=f"{e['scene']}: inert run, ignition estimates")
    if args.json:
        write(dumps(e, indent=2) + "\n")
        return 0
    out = write
    tr = e["t_reflection_s"]
    out(f"{e['scene']}: inert run to t = {float(res.records['t'][-1]) * 1e3:.3f} ms, "
        f"shock reflection at the end wall at {_fmt_ms(tr).strip()}\n")
    out("rises of the maximum gas temperature (times after the reflection):\n")
    for i, st in enumerate(e["steps"], 1):
        rel = st["t_mid_after_reflection"]
        out(f"  step {i}: {_fmt_ms(rel)}  {st['T_before']:7.1f} K -> {st['T_after']:7.1f} K\n")
    for i, pk in enumerate(e["slip_peaks"], 1):
        out(f"  relative-velocity peak {i}: {pk['dv_m_s']:6.1f} m/s at {_fmt_ms(pk['t']).strip()} after rupture, "
            f"{_fmt_ms(pk['t_after_reflection']).strip()} after the reflection\n")
    fp = e["from_slip_peak"]
    if fp is None:
        out(f"  (fewer than {args.peak} relative-velocity peaks: no estimate from them; run longer?)\n")
    else:
        out(f"T_ign at relative-velocity peak {args.peak}: {fp['T_ign_K']:.1f} K (max particle temperature at "
            f"{_fmt_ms(fp['t']).strip()} after rupture; {fp['T_range_K'][0]:.1f}-{fp['T_range_K'][1]:.1f} K over the peak)\n")
    fs = e["from_steps"]
    if fs is None:
        out(f"  (fewer than {args.step} steps: no estimate from the steps; run longer?)\n")
    else:
        out(f"T_ign from step {args.step}: {fs['T_ign_K']:.1f} K (max particle temperature at its steepest rise; "
            f"{fs['T_range_K'][0]:.1f}-{fs['T_range_K'][1]:.1f} K over the step)\n")
    fo = e["from_observation"]
    if fo is not None:
        out(f"T_ign at the observed time {fo['observed_time_s'] * 1e3:.3f} ms after the reflection: {fo['T_ign_K']:.1f} K\n")
    ta = e["particle_above_gas_s"]
    out("max T_d above max T_g " + ("not by the end of the run\n" if ta is None else
                                    f"from {_fmt_ms(ta).strip()} after rupture to the end of the run\n"))
    if e.get("plot"):
        out(f"figure: {e['plot']}\n")
    return 0
