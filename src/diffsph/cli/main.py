"""The ``diffsph`` command line: the verbs, the parser and the one place errors become exit codes.

    diffsph run SCENE [--set section.key=value]... [--out FILE.h5] [--json] [--no-progress]
    diffsph fit CONFIG.toml [--set ...] [--json] [--out FIT.h5] [--resume FIT.h5]
    diffsph grid CONFIG.toml --param NAME=LO:HI:N[:log] ...
    diffsph ignition SCENE [--observed-time T] [--step N] [--json]
    diffsph scenes
    diffsph show SCENE [--set ...]
    diffsph plot FILE.h5 [--outdir DIR]
    diffsph export FILE.h5 [--phase gas|dust] [--time T] | --sensors | --curve NAME
    diffsph curve FRAMES... --out CURVE.csv [...]      (camera record -> intensity curve)
    diffsph render RUN.h5 --out DIR [...]              (reactive run -> synthetic camera record)

Exit codes: 0 success; 2 user error (bad arguments, invalid config, unreadable or malformed file),
printed as one line ``diffsph: error: <message>`` on stderr; 3 a run that went bad
(:class:`~diffsph.base.errors.SimulationError`: non-finite, positivity, CFL...). No output file is left
behind by a failed command.

A verb is a ``(help, configure(parser), handler(args) -> int)`` entry in :data:`COMMANDS`; a new verb
is one more entry. The verb modules import JAX-heavy code inside their handlers only.
"""
from __future__ import annotations

import argparse
import sys

from .. import __version__
from ..base.errors import DiffsphError, SimulationError
from . import camera as camera_cmds
from . import fit as fit_cmds
from . import ignition as ignition_cmds
from . import run as run_cmds
from .common import (EXIT_OK, EXIT_SIMULATION, EXIT_USAGE, Parser, StdoutError, UsageError, err, one_line,
                     silence_stdout, start_clock, write)

COMMANDS = {
    "run": ("run a scene and print its summary", run_cmds.configure_run, run_cmds.cmd_run),
    "fit": ("fit burn parameters to measured intensity curves (the main job)", fit_cmds.add_fit_arguments,
            fit_cmds.run_fit),
    "grid": ("evaluate the fit loss and curves on a parameter grid", fit_cmds.add_grid_arguments, fit_cmds.run_grid),
    "ignition": ("estimate the ignition temperature from an inert run (paper sec. 4.2)", ignition_cmds.add_arguments,
                 ignition_cmds.run),
    "curve": ("extract the fitter's intensity curve (CSV) from a high-speed camera record",
              camera_cmds.add_curve_arguments, camera_cmds.run_curve),
    "render": ("render a reactive run as a synthetic high-speed camera record (TIFF/PNG + truth)",
               camera_cmds.add_render_arguments, camera_cmds.run_render),
    "scenes": ("list the built-in scenes", run_cmds.configure_scenes, run_cmds.cmd_scenes),
    "show": ("print a scene's resolved config as TOML", run_cmds.configure_show, run_cmds.cmd_show),
    "plot": ("write PNG figures from a run file", run_cmds.configure_plot, run_cmds.cmd_plot),
    "export": ("write a snapshot, the sensor histories or a curve from a run file as CSV", run_cmds.configure_export,
               run_cmds.cmd_export),
}


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="diffsph", description="Differentiable two-phase SPH shock-tube solver (Omang et al. 2023).")
    p.add_argument("--version", action="version", version=f"diffsph {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for name, (help_, configure, handler) in COMMANDS.items():
        sp = sub.add_parser(name, help=help_, description=help_)
        configure(sp)
        sp.set_defaults(handler=handler)
    return p


def main(argv: list[str] | None = None) -> int:
    start_clock(process=argv is None)
    if argv is None:
        # a real `diffsph` process: compiled code is cached between commands (diffsph.base.cache)
        from ..base.cache import enable_compile_cache

        enable_compile_cache()
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if getattr(args, "handler", None) is None:
            raise UsageError(f"a command is required ({', '.join(COMMANDS)}); see diffsph --help")
        rc = args.handler(args)
        write("")  # flush what a verb wrote without flushing, inside this try
        return rc
    except SystemExit as e:  # --help / --version
        try:
            write("")
        except StdoutError as s:
            err(f"diffsph: error: {one_line(s)}")
            silence_stdout()
            return EXIT_USAGE
        return e.code if isinstance(e.code, int) else (0 if e.code is None else EXIT_USAGE)
    except SimulationError as e:
        err(f"diffsph: error: {one_line(e)}")
        return EXIT_SIMULATION
    except StdoutError as e:
        err(f"diffsph: error: {one_line(e)}")
        silence_stdout()
        return EXIT_USAGE
    except DiffsphError as e:
        err(f"diffsph: error: {one_line(e)}")
        return EXIT_USAGE
    except BrokenPipeError:
        # the reader went away (`diffsph export ... | head`): not an error
        silence_stdout()
        return EXIT_OK
    except KeyboardInterrupt:
        err("diffsph: interrupted")
        return 130
    except OSError as e:  # a file diffsph could not read or write that no check above foresaw
        name = f" ({e.filename})" if getattr(e, "filename", None) else ""
        err(f"diffsph: error: {e.strerror or one_line(e)}{name}")
        return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
