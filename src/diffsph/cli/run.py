"""The verbs around one run: ``run``, ``scenes``, ``show``, ``plot``, ``export``.

    diffsph run SCENE [--set section.key=value]... [--out FILE.h5] [--json] [--progress|--no-progress] [--cost]
    diffsph scenes
    diffsph show SCENE [--set ...]
    diffsph plot FILE.h5 [--outdir DIR] [--format png|pdf|svg] [--time T] [--fit FIT.h5]
    diffsph export FILE.h5 [--phase gas|dust] [--time T] | --sensors | --curve NAME

``run`` builds the scene (every check of the config and the lattice) and checks ``--out`` before
anything is compiled, prints a note when ``numerics.particles`` could not be met exactly, and, when
the cost model (:func:`diffsph.host.cost.estimate_run`) expects more than
:data:`~diffsph.cli.common.ESTIMATE_AT_S`, the particle count, steps and estimated wall time.
``plot`` takes any diffsph file: a run file (the run figures), a fit file (:mod:`diffsph.plots.fit`)
or a grid file (:mod:`diffsph.plots.landscape`).

matplotlib is imported only when a figure is drawn (:func:`diffsph.plots.pyplot`); everything else
these verbs need costs little beside JAX itself, which ``import diffsph`` loads.
"""
from __future__ import annotations

from pathlib import Path

import h5py

from ..base.errors import DiffsphError, SimulationError
from ..base.text import dumps, to_toml
from ..host.api import run
from ..host.cost import cost_of_particle_phase, estimate_run
from ..io.export import CURVES, EXPORTS, write_csv
from ..io.runfile import FORMAT as RUN_FORMAT
from ..io.runfile import read_result, write_result
from ..plots.run import FORMATS, plot_all
from ..scenes import build, builtin_scenes, load_scene
from ..scenes.schema import SCHEMA
from .common import (EXIT_OK, EXIT_SIMULATION, STDOUT, add_progress, add_set, announce, check_out, check_time, err,
                     one_line, out, progress_setting, write, Watch)

#: summary keys that ``run --json`` always carries (None when a value could not be measured)
JSON_KEYS = ("scene", "particles", "steps", "wall_s", "t_end_s", "finite", "mass_rel_error", "energy_rel_error")
JSON_KEYS_TUBE = ("shock_mach", "p2_Pa", "p5_Pa", "T5_K")


# --------------------------------------------------------------------------------------------- run

def configure_run(p):
    p.add_argument("scene", help="built-in scene name (see `diffsph scenes`) or a TOML file")
    add_set(p)
    p.add_argument("--out", metavar="FILE.h5", help="write the run to this HDF5 file (atomically)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    add_progress(p)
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


def particles_note(cfg, setup) -> str | None:
    """The note when the lattice could not place ``numerics.particles`` exactly: each segment of the
    tube (between its ends, the membrane and the refinement-zone edges) holds a whole number of cells,
    at least one."""
    want, got = cfg["numerics"]["particles"], setup.meta["particles"]
    if cfg["numerics"]["dx"] > 0 or not want or want == got:
        return None
    return (f"diffsph: note: numerics.particles = {want}: placed {got} gas particles (each tube segment between "
            "the ends, the membrane and the refinement-zone edges holds a whole number of cells, at least one)")


def cmd_run(args) -> int:
    cfg = load_scene(args.scene, args.overrides)
    dest = check_out(args.out) if args.out is not None else None
    setup = build(cfg)  # every check of the lattice and the time grid, before anything is compiled
    note = particles_note(cfg, setup)
    if note:
        err(note)
    est = estimate_run(setup)
    announce(cfg["scene"]["name"], est)
    try:
        res = run(cfg, progress=progress_setting(args), check=True, setup=setup, watch=Watch(cfg["scene"]["name"], est))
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


def key_comments(cfg) -> dict:
    """``{(section, key): "meaning [unit]; note"}`` from the schema's Field docs and notes."""
    out = {}
    for section, table in cfg.items():
        for key in table:
            f = SCHEMA.get(section, {}).get(key)
            if f is not None:
                text = f.doc + (f"; {f.note}" if getattr(f, "note", "") else "")
                if f.choices:
                    text += f" ({' | '.join(f.choices)})"
                out[(section, key)] = text
    return out


def cmd_show(args) -> int:
    cfg = load_scene(args.scene, args.overrides)
    head = (f"diffsph resolved config of {args.scene}" + (f" with {' '.join(args.overrides)}" if args.overrides else "")
            + "\neach key's comment: its meaning [unit] (and the choices); `diffsph run FILE.toml` reads this back")
    write(to_toml(cfg, header=head, comments=key_comments(cfg)))
    return EXIT_OK


# --------------------------------------------------------------------------------------------- plot

def configure_plot(p):
    p.add_argument("file", help="a diffsph file: a run (`diffsph run --out`), a fit (`diffsph fit --out`) "
                                "or a grid (`diffsph grid --out`)")
    p.add_argument("--outdir", help="directory for the figures (default: FILE's name without .h5, plus _plots)")
    p.add_argument("--format", choices=FORMATS, default="png", help="figure format (default png; pdf or svg for papers)")
    p.add_argument("--time", type=float, metavar="T",
                   help="run files: draw the profiles at the snapshot nearest this time [s] (default: the last)")
    p.add_argument("--fit", metavar="FIT.h5", help="grid files: draw this fit's optimum and 1-/2-sigma ellipses")


def file_format(path) -> str:
    """The ``format`` attribute of a diffsph HDF5 file ('diffsph-run', 'diffsph-fit', 'diffsph-grid'),
    or a one-line DiffsphError."""
    p = Path(path)
    if not p.exists():
        raise DiffsphError(f"{path}: no such file")
    if p.is_dir():
        raise DiffsphError(f"{path}: is a directory, not a diffsph file")
    try:
        with h5py.File(p, "r") as f:
            fmt = f.attrs.get("format", "")
    except OSError:
        raise DiffsphError(f"{path}: not an HDF5 file (expected a diffsph run, fit or grid file)") from None
    fmt = fmt.decode() if isinstance(fmt, bytes) else str(fmt)
    if fmt not in (RUN_FORMAT, "diffsph-fit", "diffsph-grid"):
        raise DiffsphError(f"{path}: not a diffsph file (format {fmt!r}; expected a run, fit or grid file)")
    return fmt


def _outdir(args) -> Path:
    f = Path(args.file)
    if args.outdir is not None and not args.outdir.strip():
        raise DiffsphError("--outdir: empty directory name")
    outdir = Path(args.outdir) if args.outdir is not None else f.with_name(f.stem + "_plots")
    if outdir.exists() and not outdir.is_dir():
        raise DiffsphError(f"--outdir {outdir}: exists and is not a directory")
    if not outdir.exists() and not outdir.parent.is_dir() and str(outdir.parent):
        raise DiffsphError(f"--outdir {outdir}: directory {outdir.parent} does not exist")
    return outdir


def cmd_plot(args) -> int:
    fmt = file_format(args.file)
    if fmt != RUN_FORMAT and args.time is not None:
        raise DiffsphError("plot: --time selects a run file's snapshot; this is a "
                           f"{fmt.split('-')[1]} file")
    if fmt != "diffsph-grid" and args.fit:
        raise DiffsphError("plot: --fit overlays a fit on a grid file's landscape; this is a "
                           f"{fmt.split('-')[1]} file")
    outdir = _outdir(args)
    if fmt == RUN_FORMAT:
        data = read_result(args.file)
        snap = check_time(args.time, data["snapshots"]["t"]) if args.time is not None else None
        make = lambda: plot_all(data, outdir, fmt=args.format, snapshot=snap)  # noqa: E731
    elif fmt == "diffsph-fit":
        from ..fit.fitfile import read_fit_file
        from ..plots.fit import plot_fit

        fit = read_fit_file(args.file)
        make = lambda: [Path(plot_fit(fit, outdir / f"fit.{args.format}"))]  # noqa: E731
    else:
        from ..fit.fitfile import read_fit_file
        from ..fit.grid import read_grid_file
        from ..plots.landscape import plot_landscape

        g = read_grid_file(args.file)
        ell = None
        if args.fit:
            fr = read_fit_file(args.fit)
            res = fr.get("result") or {}
            if "cov" not in res:
                raise DiffsphError(f"--fit {args.fit}: the fit file holds no covariance (unfinished fit?)")
            names = [n.decode() if isinstance(n, bytes) else str(n) for n in res["names"]]
            ell = dict(names=names, params=dict(zip(names, map(float, res["theta"]))), cov=res["cov"])
        make = lambda: [Path(plot_landscape(g, outdir / f"landscape.{args.format}", fit=ell))]  # noqa: E731
    tmp_made = not outdir.exists()
    try:
        outdir.mkdir(parents=True, exist_ok=True)
        paths = make()
    except OSError as e:
        if tmp_made:
            import shutil

            shutil.rmtree(outdir, ignore_errors=True)
        raise DiffsphError(f"cannot write plots to {outdir}: {e.strerror or e}") from None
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
    p.add_argument("--time", type=float, metavar="T",
                   help="--phase: the snapshot nearest this time [s] (default: the last); refused with --sensors "
                        "and --curve, which write whole histories")


def cmd_export(args) -> int:
    if args.time is not None and (args.sensors or args.curve):
        raise DiffsphError(f"export: --time selects a snapshot; {'--sensors' if args.sensors else '--curve'} "
                           "writes the whole history")
    fmt = file_format(args.file)
    if fmt != RUN_FORMAT:
        raise DiffsphError(f"{args.file}: a {fmt.split('-')[1]} file; export reads run files (`diffsph run --out`)")
    data = read_result(args.file)
    if args.sensors:
        fn = EXPORTS["sensors"]
    elif args.curve:
        fn = CURVES[args.curve]
    else:
        fn = EXPORTS[args.phase]
    if args.time is not None:
        i = check_time(args.time, data["snapshots"]["t"])
        args.time = float(data["snapshots"]["t"][i])
    header, cols = fn(data, args.time)
    if args.time is not None:
        err(f"diffsph: snapshot {i} at t = {args.time:.6g} s")
    write_csv(STDOUT, header, cols)
    return EXIT_OK
