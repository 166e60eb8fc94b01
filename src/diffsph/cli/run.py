"""The verbs around one run: ``run``, ``scenes``, ``show``, ``plot``, ``export``.

    diffsph run SCENE [--set section.key=value]... [--out FILE.h5] [--json] [--no-progress] [--cost]
    diffsph scenes
    diffsph show SCENE [--set ...]
    diffsph plot FILE.h5 [--outdir DIR]
    diffsph export FILE.h5 [--phase gas|dust] [--time T] | --sensors | --curve NAME

matplotlib is imported only when a figure is drawn (:func:`diffsph.plots.pyplot`); everything else
these verbs need costs little beside JAX itself, which ``import diffsph`` loads.
"""
from __future__ import annotations

import sys
from pathlib import Path

from ..base.errors import DiffsphError, SimulationError
from ..base.text import dumps, to_toml
from ..host.api import run
from ..host.cost import cost_of_particle_phase
from ..io.export import CURVES, EXPORTS, nearest_snapshot, write_csv
from ..io.runfile import read_result, write_result
from ..plots.run import plot_all
from ..scenes import builtin_scenes, load_scene
from .common import EXIT_OK, EXIT_SIMULATION, add_set, check_out, err, one_line, out

#: summary keys that ``run --json`` always carries (None when a value could not be measured)
JSON_KEYS = ("scene", "particles", "steps", "wall_s", "t_end_s", "finite", "mass_rel_error", "energy_rel_error")
JSON_KEYS_TUBE = ("shock_mach", "p2_Pa", "p5_Pa", "T5_K")


# --------------------------------------------------------------------------------------------- run

def configure_run(p):
    p.add_argument("scene", help="built-in scene name (see `diffsph scenes`) or a TOML file")
    add_set(p)
    p.add_argument("--out", metavar="FILE.h5", help="write the run to this HDF5 file (atomically)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--cost", action="store_true",
                   help="two-phase scenes: also run the gas alone (same lattice and steps) and report the "
                        "particle phase's cost in the summary (particle_phase_cost)")


def _fmt(v, spec=".4g", unit=""):
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:{spec}}{unit}"
    return f"{v}{unit}"


def human_summary(s: dict) -> list[str]:
    lines = [f"{s.get('scene')}: {s.get('particles')} particles"
             + (f" + {s['cloud_particles']} cloud particles" if s.get("cloud_particles") else "")
             + f", {s.get('steps')} steps to t = {_fmt(s.get('t_end_s'), '.6g')} s"
             + f" in {_fmt(s.get('wall_s'), '.3g')} s (compile {_fmt(s.get('compile_s'), '.2g')} s)",
             f"  finite: {s.get('finite')}   max Courant number: {_fmt(s.get('cfl_max'), '.3f')}",
             f"  relative change of mass {_fmt(s.get('mass_rel_error'), '.2e')}, "
             f"of energy {_fmt(s.get('energy_rel_error'), '.2e')}"]
    if "l1_density" in s:
        lines.append(f"  L1 density error against the exact Riemann solution: {_fmt(s['l1_density'], '.4g')}")
    ideal = s.get("ideal")
    if isinstance(ideal, dict):
        for k, label, unit, spec in (("shock_mach", "shock Mach number", "", ".4f"), ("p2_Pa", "p2", " Pa", ".4g"),
                                     ("p5_Pa", "p5", " Pa", ".4g"), ("T5_K", "T5", " K", ".1f")):
            lines.append(f"  {label:18s} {_fmt(s.get(k), spec, unit):>14s}   (ideal tube {_fmt(ideal.get(k), spec, unit)})")
    return lines


def cmd_run(args) -> int:
    cfg = load_scene(args.scene, args.overrides)
    dest = check_out(args.out) if args.out else None
    progress = not args.json and not args.no_progress and sys.stderr.isatty()
    try:
        res = run(cfg, progress=progress, check=True, log_steps=bool(args.cost and cfg["cloud"]["enabled"]))
    except SimulationError as e:
        err(f"diffsph: error: {one_line(e)}")
        return EXIT_SIMULATION
    if dest is not None:
        write_result(dest, res)
    s = dict(res.summary)
    if args.cost and cfg["cloud"]["enabled"]:
        s["particle_phase_cost"] = cost_of_particle_phase(cfg, result=res)
    if args.json:
        for k in JSON_KEYS:
            s.setdefault(k, None)
        if cfg["scene"]["kind"] == "tube":
            for k in JSON_KEYS_TUBE:
                s.setdefault(k, None)
        out(dumps(s, indent=2))
        if dest is not None:
            err(f"wrote {dest}")
    else:
        for line in human_summary(s):
            out(line)
        if dest is not None:
            out(f"wrote {dest}")
    return EXIT_OK


# --------------------------------------------------------------------------------------------- scenes / show

def configure_scenes(p):
    pass


def cmd_scenes(args) -> int:
    rows = []
    for name in builtin_scenes():
        try:
            cfg = load_scene(name)
            rows.append((name, cfg["scene"]["kind"], cfg["scene"]["description"]))
        except DiffsphError as e:  # a broken built-in scene should not hide the others
            rows.append((name, "?", f"(invalid: {one_line(e)})"))
    w = max((len(r[0]) for r in rows), default=4)
    wk = max((len(r[1]) for r in rows), default=4)
    for name, kind, desc in rows:
        out(f"{name:{w}s}  {kind:{wk}s}  {desc}")
    return EXIT_OK


def configure_show(p):
    p.add_argument("scene", help="built-in scene name or a TOML file")
    add_set(p)


def cmd_show(args) -> int:
    cfg = load_scene(args.scene, args.overrides)
    head = f"diffsph resolved config of {args.scene}" + (f" with {' '.join(args.overrides)}" if args.overrides else "")
    sys.stdout.write(to_toml(cfg, header=head))
    return EXIT_OK


# --------------------------------------------------------------------------------------------- plot

def configure_plot(p):
    p.add_argument("file", help="a run file written by `diffsph run --out`")
    p.add_argument("--outdir", help="directory for the PNGs (default: FILE's name without .h5, plus _plots)")


def cmd_plot(args) -> int:
    data = read_result(args.file)
    f = Path(args.file)
    outdir = Path(args.outdir) if args.outdir else f.with_name(f.stem + "_plots")
    if outdir.exists() and not outdir.is_dir():
        raise DiffsphError(f"--outdir {outdir}: exists and is not a directory")
    try:
        paths = plot_all(data, outdir)
    except OSError as e:
        raise DiffsphError(f"cannot write plots to {outdir}: {e}") from None
    for p in paths:
        out(str(p))
    return EXIT_OK


# --------------------------------------------------------------------------------------------- export

def configure_export(p):
    p.add_argument("file", help="a run file written by `diffsph run --out`")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--phase", choices=sorted(k for k in EXPORTS if k != "sensors"), default="gas",
                   help="which phase of one snapshot to write (default gas)")
    g.add_argument("--sensors", action="store_true", help="write the sensor pressure histories instead")
    g.add_argument("--curve", choices=sorted(CURVES), help="write one diagnostic curve against time")
    p.add_argument("--time", type=float, metavar="T", help="snapshot nearest to this time [s] (default: the last)")


def cmd_export(args) -> int:
    data = read_result(args.file)
    if args.sensors:
        fn = EXPORTS["sensors"]
    elif args.curve:
        fn = CURVES[args.curve]
    else:
        fn = EXPORTS[args.phase]
    header, cols = fn(data, args.time)
    if args.time is not None and not (args.sensors or args.curve):
        i = nearest_snapshot(data, args.time)
        err(f"diffsph: snapshot {i} at t = {float(data['snapshots']['t'][i]):.6g} s")
    write_csv(sys.stdout, header, cols)
    return EXIT_OK
