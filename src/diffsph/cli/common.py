"""What every verb of the command line shares: exit codes, the one-line error, stdout/stderr writers,
``--set`` and the output-path check (done before any work, so a bad path leaves nothing behind)."""
from __future__ import annotations

import argparse
import contextlib
import os
import tempfile
import sys
from pathlib import Path

from ..base.errors import DiffsphError
from ..base.progress import human_seconds

__all__ = ["EXIT_OK", "EXIT_USAGE", "EXIT_SIMULATION", "UsageError", "StdoutError", "Parser", "out", "write",
           "STDOUT", "err", "one_line", "add_set", "add_progress", "progress_setting", "announce", "ESTIMATE_AT_S",
           "check_out", "silence_stdout", "check_time", "Watch", "start_clock", "elapsed"]

#: commands the cost model expects to take longer than this [s] (counted from the start of the process,
#: so the imports count) announce their runs before they start (particles, steps, estimated wall time);
#: a run whose own measured rate says the command will pass it, when the model said it would not (a
#: slower or busier machine), is announced after its second snapshot interval (:class:`Watch`)
ESTIMATE_AT_S = 10.0

_CLOCK = {"t0": None}


def start_clock(process: bool = False) -> None:
    """Called by ``cli.main``: the command's clock starts at the process's start for a ``diffsph``
    command (``process``: main read ``sys.argv``; the interpreter's start and the imports count), else
    at this call (``cli.main(argv)`` in a long-lived process: a notebook, the tests)."""
    import time

    now = time.perf_counter()
    age = _process_age() if process else None
    _CLOCK["t0"] = now - age if age is not None else now


def _process_age():
    """Seconds since this process started (Linux /proc), or None."""
    try:
        with open("/proc/self/stat") as f:
            start_ticks = float(f.read().rsplit(")", 1)[1].split()[19])
        with open("/proc/uptime") as f:
            up = float(f.read().split()[0])
        return max(0.0, up - start_ticks / os.sysconf("SC_CLK_TCK"))
    except (OSError, ValueError, IndexError):
        return None


def elapsed() -> float:
    """Seconds on the command's clock (:func:`start_clock`; 0 before it started)."""
    import time

    t0 = _CLOCK["t0"]
    return 0.0 if t0 is None else time.perf_counter() - t0

EXIT_OK, EXIT_USAGE, EXIT_SIMULATION = 0, 2, 3


class UsageError(DiffsphError):
    """Bad command-line arguments (raised instead of argparse's print-usage-and-exit)."""


class StdoutError(DiffsphError):
    """Standard output cannot be written (``> /dev/full``, a closed descriptor); a reader that went
    away (BrokenPipeError) is not this: ``cli.main`` ends quietly then."""


class Parser(argparse.ArgumentParser):
    def error(self, message):
        verb = self.prog.partition(" ")[2]
        raise UsageError(f"{verb}: {message}" if verb else message)


def write(text: str) -> None:
    """Text to stdout, flushed; an OSError other than a broken pipe becomes :class:`StdoutError`."""
    try:
        sys.stdout.write(text)
        sys.stdout.flush()
    except BrokenPipeError:
        raise
    except OSError as e:
        raise StdoutError(f"cannot write to standard output: {e.strerror or e}") from None


def out(text: str = "") -> None:
    write(text + "\n")


class _Stdout:
    """A stream for writers that take one (``write_csv``): :func:`write` without the flush per call."""

    def write(self, text: str) -> int:
        try:
            return sys.stdout.write(text)
        except BrokenPipeError:
            raise
        except OSError as e:
            raise StdoutError(f"cannot write to standard output: {e.strerror or e}") from None


STDOUT = _Stdout()


def silence_stdout() -> None:
    """Point file descriptor 1 at /dev/null, so that the interpreter's last flush of a stdout that
    cannot be written (or whose reader went away) prints nothing."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass
    except Exception:  # io.UnsupportedOperation of an in-memory stream  # noqa: BLE001
        pass


def err(text: str) -> None:
    sys.stderr.write(text + "\n")
    sys.stderr.flush()


def one_line(e: BaseException) -> str:
    """An exception's message folded onto one line."""
    return " ".join(str(e).split()) or type(e).__name__


def add_set(p):
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override one config value (TOML syntax; repeatable), e.g. --set numerics.particles=200")


def add_progress(p) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("--progress", action="store_true", help="draw progress bars on stderr even when it is not a terminal")
    g.add_argument("--no-progress", action="store_true", help="no progress bars (default: bars when stderr is a terminal)")


def progress_setting(args):
    """None (bars when stderr is a terminal), True (``--progress``) or False (``--no-progress``, ``--json``)."""
    if getattr(args, "progress", False):
        return True
    if getattr(args, "no_progress", False) or getattr(args, "json", False):
        return False
    return None


def announce(what: str, est: dict, force: bool = False) -> None:
    """One stderr line before long work: ``diffsph: exp6: 722 gas particles, 10000 steps; estimated
    13 s (cost model ...)``, when the estimate passes :data:`ESTIMATE_AT_S` (or ``force``). Nothing is
    asked: the work starts right after."""
    if not force and not elapsed() + est["wall_s"] > ESTIMATE_AT_S:
        return
    cloud = f" + {est['cloud_particles']} cloud" if est.get("cloud_particles") else ""
    err(f"diffsph: {what}: {est['particles']} gas{cloud} particles, {est['steps']} steps; "
        f"estimated {human_seconds(est['wall_s'])} ({est['method']})")


class Watch:
    """``host.api.run``'s ``watch``: a short timed probe. After the second snapshot interval (the first
    one includes the compilation) the rate of the steps since the first gives the time left; if the
    command will then pass :data:`ESTIMATE_AT_S` and its run was not announced, one line says so, with
    the particles, steps and that measured estimate."""

    def __init__(self, what: str, est: dict):
        self.what, self.est = what, est
        self.done = elapsed() + est["wall_s"] > ESTIMATE_AT_S  # announced before it started
        self.first = None  # (steps, seconds) at the end of the first interval

    def __call__(self, steps_done: int, steps_total: int, run_s: float) -> None:
        if self.first is None:
            self.first = (steps_done, run_s)
            return
        if self.done or steps_done >= steps_total:
            return
        s1, t1 = self.first
        left = (run_s - t1) / max(steps_done - s1, 1) * (steps_total - steps_done)
        if not elapsed() + left > ESTIMATE_AT_S:
            return
        self.done = True
        cloud = f" + {self.est['cloud_particles']} cloud" if self.est.get("cloud_particles") else ""
        err(f"diffsph: {self.what}: {self.est['particles']} gas{cloud} particles, {steps_total} steps; "
            f"{steps_done} done in {human_seconds(run_s)}: estimated {human_seconds(left)} more "
            "(measured rate; the cost model expected less)")


def check_time(value, times, flag: str = "--time") -> int:
    """The index of the snapshot nearest ``value`` [s] among ``times``; refuses NaN/inf and a time
    outside the file's span (more than half a snapshot interval beyond its first or last)."""
    import math

    import numpy as np

    t = np.asarray(times, dtype=float)
    if not math.isfinite(value):
        raise DiffsphError(f"{flag} {value!r}: not a finite time")
    if len(t) == 0:
        raise DiffsphError(f"{flag}: the file holds no snapshots")
    half = 0.5 * float(np.min(np.diff(t))) if len(t) > 1 else 0.0
    if not (t[0] - half <= value <= t[-1] + half):
        raise DiffsphError(f"{flag} {value:g}: outside the snapshots, which span {t[0]:.6g} to {t[-1]:.6g} s")
    return int(np.argmin(np.abs(t - value)))


def check_out(path: str, flag: str = "--out") -> Path:
    """An output path that can be written, checked before anything runs; the error names the option
    ``flag``. Refused: an empty name, a directory, an existing file that is not a regular file (a
    device such as ``/dev/full``: the atomic write would replace the device node by a file), a
    missing directory, and a directory in which a file cannot be created -- found by creating and
    removing a probe file there (``os.access`` says yes for root and for ``/proc``, where the write
    then fails after the whole run)."""
    if not str(path).strip():
        raise DiffsphError(f"{flag}: empty file name")
    dest = Path(path)
    d = dest.parent if str(dest.parent) else Path(".")
    if dest.is_dir():
        raise DiffsphError(f"{flag} {path}: is a directory")
    if dest.exists() and not dest.is_file():
        raise DiffsphError(f"{flag} {path}: exists and is not a regular file")
    if not d.is_dir():
        raise DiffsphError(f"{flag} {path}: directory {d} does not exist")
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".probe", dir=d)
    except OSError as e:
        raise DiffsphError(f"{flag} {path}: cannot create a file in {d} ({e.strerror or e})") from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(probe)
    return dest
