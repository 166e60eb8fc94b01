"""The ``diffsph fit`` and ``diffsph grid`` verbs.

    diffsph fit CONFIG.toml [--set section.key=value]... [--json] [--out FIT.h5] [--resume FIT.h5]
                [--progress|--no-progress]
    diffsph grid CONFIG.toml --param NAME=LO:HI:N[:log] ... [--mode frozen|coupled] [--batch-size B]
                 [--out G.h5] [--png G.png] [--format png|pdf|svg] [--json] [--no-curves] [--restart]
                 [--coordinator HOST:PORT --num-processes N --process-id I | --distributed] [--connect-timeout S]

Before an inert history is run (not cached) and before a coupled stage, a line on stderr says what it
costs: particles, steps and the cost model's time (:func:`diffsph.host.cost.estimate_steps`). The human
summary gives every parameter with its unit, the reduced chi^2, and the report's warnings
(identifiability, profile vs Gauss-Newton, and the frozen mode's neglect of the burn's feedback).

Wiring (cli/main.py): ``COMMANDS["fit"] = (FIT_HELP, add_fit_arguments, run_fit)`` and
``COMMANDS["grid"] = (GRID_HELP, add_grid_arguments, run_grid)``.  Handlers return an exit code
and raise :class:`~diffsph.base.errors.DiffsphError` for user errors, which ``cli.main`` prints as one
line with exit code 2; every input (config, curves, arguments, output paths) is validated before
anything is run or written, so a bad input leaves no output file.

Exit codes of ``fit``: 0 the fit ran to its end (``converged`` says whether it met its tolerance);
2 a user error; 3 the simulation went non-finite (the best point so far is saved); 130 Ctrl-C (the
best point so far is saved; ``--resume`` continues).

``grid`` with ``--out G.h5`` saves its finished batches after every batch in ``G.h5.partial``
(:func:`diffsph.fit.grid.write_partial`, atomic); the same command run again continues from it (only
the missing batches are evaluated) -- automatically, so a killed or requeued job (SLURM ``--requeue``)
needs no other command; a checkpoint of another grid (config, curves, axes, mode, batch size or
``--no-curves`` differ) is refused with one line, and ``--restart`` discards it. The checkpoint is
removed once ``G.h5`` is written. Ctrl-C: exit 130, the finished batches saved. Exit codes otherwise
as ``fit``'s.

Several processes (``--coordinator/--num-processes/--process-id`` or ``--distributed``;
:mod:`diffsph.fit.processes`): started once here, before any JAX computation; each checks its inputs
and all stop together, one line each, when any of them refuses (process 0 alone probes ``--out`` and
reads the checkpoint); process 0 writes the files and prints, the others exit 0 printing nothing.
"""
from __future__ import annotations

import json
from pathlib import Path

from ..base.errors import DiffsphError
from ..base.progress import bar
from ..base.text import dumps
from ..burn.rates import PARAM_UNITS
from ..fit import driver, grid, processes
from ..fit.config import load_fit_config
from ..fit.fitfile import read_fit_file
from ..fit.processes import DEFAULT_TIMEOUT_S, Launch, parse_launch
from ..fit.model_error import describe as describe_model_error
from ..fit.problem import Problem
from ..plots.landscape import plot_landscape
from ..plots.run import FORMATS
from .common import add_progress, check_out, err, out, progress_setting

FIT_HELP = "fit burn-model parameters to measured intensity curves"
GRID_HELP = "evaluate the fit loss on a parameter grid (loss landscape)"


def _add_common(p):
    p.add_argument("config", help="fit config (TOML), e.g. fitting/exp6.toml")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override one fit-config value (TOML syntax; repeatable), e.g. --set optimizer.max_iter=5 "
                        "or --set 'fit.overrides=[\"numerics.dx=16e-3\"]'")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    add_progress(p)
    p.add_argument("--no-cache", action="store_true", help="do not read or write cached inert histories")


# --------------------------------------------------------------------------------------------- fit

def add_fit_arguments(p) -> None:
    _add_common(p)
    p.add_argument("--out", metavar="FIT.h5", help="write the result (and checkpoints, every iteration) here, atomically")
    p.add_argument("--resume", metavar="FIT.h5", help="continue the fit saved in this file (same config)")


def _unit(name: str) -> str:
    return PARAM_UNITS.get(name.split("[")[0], "")


#: the warning of a fit that stopped in frozen mode (the report's JSON carries mode and final_stage)
FROZEN_WARNING = ("frozen: the frozen mode integrates the burn along one inert run and neglects the burn's feedback "
                  "on the flow; the intervals above are statistical only, not this model error (on the shipped exp6 "
                  "twin the frozen c2 came out ~4x the truth: docs/fitting.md, 'Frozen against coupled'); polish with "
                  "--set fit.mode=\"frozen+coupled\"")


def _human(rep) -> list:
    conv = "converged" if rep.get("converged") else "NOT converged"
    lines = [f"fit ({rep['mode']}, {rep['burn_model']}): {rep.get('reason')} ({conv}), loss {rep['loss']:.6g}, "
             f"{rep['iterations']} iterations, {rep['forward_evals']} forward-run equivalents, {rep['wall_s']:.1f} s"]
    lines.append(_convergence_line(rep))
    if rep.get("reduced_chi2") is not None:
        known = "sigma from the data" if rep.get("sigma_known") else "no sigma in the data: residual scatter"
        if rep.get("model_error"):
            known += " and the model's resolution error"
        lines.append(f"  reduced chi^2 {rep['reduced_chi2']:.4g} with {rep.get('dof', '?')} degrees of freedom ({known})")
    for n, v in rep["params"].items():
        e = rep["stderr"].get(n)
        u = _unit(n)
        us = f" {u}" if u else ""
        es = "n/a" if e is None else f"{e:.3g}{us}"
        rel = "" if e is None or v == 0 else f" ({abs(e / v):.1%})"
        pr = (rep.get("profile") or {}).get(n)
        pl = ""
        if pr:
            f = lambda q: "open" if q is None else f"{q:.5g}"  # noqa: E731
            pl = f"   profile-likelihood 1-sigma interval [{f(pr['lower'])}, {f(pr['upper'])}]{us}"
        lines.append(f"  {n:>10s} = {v:.6g}{us} +- {es}{rel}{pl}")
    inf = rep.get("interval_inflation")
    if inf and inf["factor"] != 1.0:
        f = lambda q: "open" if q is None else f"{q:.5g}"  # noqa: E731
        lines.append(f"  1-sigma intervals {inf['message']}: " + "; ".join(
            f"{n} [{f(d['lower'])}, {f(d['upper'])}]{(' ' + _unit(n)) if _unit(n) else ''}"
            for n, d in rep["intervals"].items()))
    elif inf:
        lines.append(f"  note: {inf['message']}")
    names, corr = rep["names"], rep.get("correlation")
    if corr is not None and len(names) > 1:
        lines.append("  correlation: " + "; ".join(f"{names[i]}/{names[j]} {corr[i][j]:+.3f}"
                                                    for i in range(len(names)) for j in range(i + 1, len(names))))
    if rep.get("model_error"):
        lines.append(f"  {describe_model_error(rep['model_error'])}")
    for i in rep.get("issues", []):
        lines.append(f"  ! {i['kind']}: {i['message']}")
    if rep.get("final_stage") == "frozen" and rep.get("status") == "ok":
        lines.append(f"  ! {FROZEN_WARNING}")
    for name, e in rep["experiments"].items():
        extra = ""
        if "tau_b2_cloud_s" in e:
            extra = f", tau_b2 = {e['tau_b2_cloud_s'] * 1e3:.4g} ms at the cloud ({e['T_cloud_K']:.0f} K)"
        lines.append(f"  {name}: reflection at {e['t_reflection_s'] * 1e3:.4f} ms, coupled start "
                     f"{e['t_start_s'] * 1e3:.2f} ms{extra}")
    fc = rep.get("frozen_vs_coupled")
    if fc:
        d = ", ".join(f"{k} {v:.1%}" for k, v in fc["curve_rel_l2_difference"].items())
        shift = ", ".join(f"{k} {fc['params_frozen'][k] / v - 1:+.1%}" for k, v in fc["params_coupled"].items()
                          if v and k in fc["params_frozen"])
        lines.append(f"  frozen vs coupled at the final parameters: curve difference {d}; frozen optimum "
                     + ", ".join(f"{k}={v:.5g}{(' ' + _unit(k)) if _unit(k) else ''}" for k, v in fc["params_frozen"].items())
                     + (f" (the frozen mode's bias: {shift})" if shift else ""))
    return lines


def _convergence_line(rep) -> str:
    """Whether the fit converged by a statistical test, with the number that met it; a stop at the
    iteration budget (or any other stop) is printed as the failure it is."""
    c = rep.get("convergence") or {}
    why = {"max_iter": f"FAILED: stopped at the iteration budget (max_iter) after {rep['iterations']} iterations",
           "no_progress": "FAILED: no acceptable step (the damping overflowed)"}.get(
        rep["reason"], f"FAILED: stopped by {rep['reason']}")
    if c and not any(k in c for k in ("gn_step_stderr", "dchi2_pred", "test")):
        # a convergence dict of another method (no statistical test): its entries as they are
        return ("  convergence: " + ", ".join(f"{k} {_val(v)}" for k, v in c.items())
                + ("" if rep.get("converged") else f"; {why}"))
    step, chi2 = c.get("gn_step_stderr"), c.get("dchi2_pred")
    nums = []
    if step is not None:
        nums.append(f"Gauss-Newton step {step:.3g} standard errors (test < {c.get('step_tol', 0.1):g})")
    if chi2 is not None:
        nums.append(f"predicted chi^2 decrease {chi2:.3g} (test < {c.get('chi2_tol', 0.01):g})")
    where = f"{c.get('stage', rep.get('final_stage'))} stage, Jacobian: {c.get('jacobian', 'stage')}"
    if rep.get("converged"):
        met = f"{c.get('test', c.get('reason', rep['reason']))} {c.get('value', float('nan')):.3g} < {c.get('threshold', float('nan')):g}"
        return f"  convergence: converged ({met}); " + "; ".join(nums) + f" [{where}]"
    return f"  convergence: {why}; at the end " + ("; ".join(nums) or "no test numbers") + f" [{where}]"


def _val(v):
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def run_fit(args) -> int:
    fc = load_fit_config(args.config, args.overrides)
    if args.no_cache:
        fc.fit["cache"] = False
    dest = check_out(args.out) if args.out is not None else None
    if args.resume is not None:
        read_fit_file(args.resume)  # a bad file fails before any work
        if dest is None:
            dest = Path(check_out(args.resume, "--resume"))  # keep checkpointing into the file we resume from
    prob = Problem(fc)  # every scene and curve loaded and checked before anything runs
    outcome = driver.run_fit(fc, out=dest, resume=args.resume, progress=progress_setting(args), problem=prob,
                             log=lambda s: err(f"diffsph: {s}"))
    rep = outcome.report
    if args.json:
        out(dumps(rep, indent=2))
    else:
        for line in _human(rep):
            out(line)
    if dest is not None:
        err(f"wrote {dest}")
    if outcome.status == "interrupted":
        err("diffsph: interrupted; the best point so far is saved" + (f" in {dest} (--resume {dest})" if dest else ""))
    elif outcome.status == "nonfinite":
        err("diffsph: the simulation went non-finite; the best point so far is reported")
    return outcome.exit_code


# --------------------------------------------------------------------------------------------- grid

def add_launch_arguments(p) -> None:
    """The options that start a command as several processes of one JAX program
    (:mod:`diffsph.fit.processes`; docs/fitting.md, "Grids across machines")."""
    g = p.add_argument_group("several processes", "one per host or device group, one JAX program: every process runs "
                             "the same command on the same files; process 0 writes the output and prints, the others "
                             "print nothing (docs/fitting.md, 'Grids across machines')")
    g.add_argument("--coordinator", metavar="HOST:PORT",
                   help="process 0's address, the same in every process (process 0 listens on PORT)")
    g.add_argument("--num-processes", type=int, metavar="N", help="how many processes (default 1: this one alone)")
    g.add_argument("--process-id", type=int, metavar="I", help="this process's number, 0..N-1")
    g.add_argument("--distributed", action="store_true",
                   help="take the values not given from the cluster's environment (SLURM srun, Open MPI mpirun), "
                        "as jax.distributed.initialize detects them")
    g.add_argument("--connect-timeout", type=float, metavar="S",
                   help=f"seconds every process waits for all to connect (default {DEFAULT_TIMEOUT_S:g})")


def launch_from(args) -> Launch:
    """The :class:`~diffsph.fit.processes.Launch` of ``add_launch_arguments``' options (checked, one line)."""
    return parse_launch(args.coordinator, args.num_processes, args.process_id, args.distributed,
                        args.connect_timeout)


def add_grid_arguments(p) -> None:
    _add_common(p)
    p.add_argument("--param", dest="params", action="append", default=[], metavar="NAME=LO:HI:N[:log]",
                   help="one grid axis (repeatable), e.g. --param T_ign=700:760:31 --param c2=1e-6:1e-4:40:log")
    p.add_argument("--mode", choices=("frozen", "coupled"), default=None,
                   help="fidelity (default: frozen, or coupled when the config's mode is coupled)")
    p.add_argument("--batch-size", type=int, default=None, metavar="B",
                   help="grid points per vmapped batch (bounds memory; default 1024 in frozen mode, where it was "
                        "1.5x faster than 256 on 2 cores, and 256 in coupled mode)")
    p.add_argument("--out", metavar="G.h5", help="write the grid (loss, axes, curves) to this HDF5 file, atomically; "
                                                 "the finished batches are saved in G.h5.partial after every batch "
                                                 "and the same command run again continues from them")
    p.add_argument("--png", metavar="G.png", help="loss-landscape figure (default: next to --out; its suffix, or "
                                                  "--format, picks png, pdf or svg)")
    p.add_argument("--format", choices=FORMATS, default=None, help="format of the default figure next to --out "
                                                                   "(default png)")
    p.add_argument("--no-curves", action="store_true", help="do not keep the model curves of every point")
    p.add_argument("--restart", action="store_true",
                   help="discard the checkpoint beside --out (G.h5.partial) and start the grid over; without it a "
                        "rerun of the same command continues from the checkpoint, and one of another grid is refused")
    add_launch_arguments(p)


def _grid_outputs(args):
    """``--out``, the figure and the checkpoint beside ``--out``, each probed (process 0 only)."""
    dest = check_out(args.out) if args.out is not None else None
    png = check_out(args.png, "--png") if args.png is not None else (
        dest.with_suffix(f".{args.format or 'png'}") if dest else None)
    if png is not None and png != dest:
        check_out(str(png), "--png")
    partial = grid.partial_path(dest) if dest is not None else None
    if partial is not None:
        check_out(str(partial), "--out's checkpoint")
    return dest, png, partial


def run_grid(args) -> int:
    launch = launch_from(args)
    fc = load_fit_config(args.config, args.overrides)
    if args.no_cache:
        fc.fit["cache"] = False
    if not args.params:
        raise DiffsphError("grid: give at least one --param NAME=LO:HI:N[:log]")
    axes = [grid.parse_axis(t) for t in args.params]
    if args.batch_size is not None and args.batch_size < 1:
        raise DiffsphError("grid: --batch-size must be >= 1")
    if args.restart and args.out is None:
        raise DiffsphError("grid: --restart discards the checkpoint beside --out; there is none without --out")
    if args.png is not None and Path(args.png).suffix.lstrip(".").lower() not in FORMATS:
        raise DiffsphError(f"--png {args.png}: the figure's suffix must be one of {', '.join('.' + f for f in FORMATS)}")
    mode = args.mode or ("coupled" if fc.mode == "coupled" else "frozen")
    processes.start(launch)
    leader = processes.is_leader()
    with processes.native_stdout_quiet():
        rc, res, prob, dest, png, partial = _evaluate_grid(args, fc, axes, mode, leader)
    if rc is not None:
        return rc
    if dest is not None:
        grid.write_grid_file(dest, res, prob, fc.text)
        if partial.exists():
            partial.unlink()
    if png is not None:
        plot_landscape(res, png)
    s = res.summary()
    if args.json:
        out(dumps(s, indent=2))
    else:
        b, nb = s["best"], s["batches"]
        rate = "n/a" if s["points_per_s"] is None else f"{s['points_per_s']:.4g}"
        resumed = f", {nb['resumed']} of {nb['total']} batches resumed" if nb["resumed"] else ""
        procs = f" in {s['n_processes']} processes" if s["n_processes"] > 1 else ""
        out(f"grid ({mode}): {s['n_points']} points in {s['wall_s']:.2f} s ({rate} points/s over the {s['run_s']:.3g} s "
            f"of evaluation, after {s['compile_s']:.1f} s compile; batch {s['batch_size']} on {s['n_devices']} "
            f"device(s){procs}{resumed})")
        out("  best: loss " + f"{b['loss']:.6g} at " + ", ".join(
            f"{k}={v:.6g}{(' ' + _unit(k)) if _unit(k) else ''}" for k, v in b["params"].items()))
    for p in (dest, png):
        if p is not None:
            err(f"wrote {p}")
    return 0


def _evaluate_grid(args, fc, axes, mode, leader):
    """``run_grid`` once the processes are started: the checks (agreed by every process), then the
    batches. ``(exit code, None...)`` when the command ends here (Ctrl-C; a process other than 0),
    else ``(None, result, problem, --out, figure, checkpoint)``."""
    failure, plan, dest, png, partial, resume = None, None, None, None, None, None
    try:
        if leader:
            dest, png, partial = _grid_outputs(args)
        prob = Problem(fc)
        for a in axes:
            if a.experiment is not None and a.field in prob.names and a.name not in prob.space.names:
                raise DiffsphError(f"--param {a.name}: {a.field} is shared in this config; use --param {a.field}=...")
        batch = args.batch_size or (1024 if mode == "frozen" else 256)
        plan = grid.plan_grid(prob, axes, mode, batch, keep_curves=not args.no_curves,
                              identity=json.dumps([fc.text, list(args.overrides)]))
        if partial is not None and partial.exists() and not args.restart:
            resume = grid.read_partial(partial, plan, prob)
    except DiffsphError as e:
        failure = e
    processes.agree(failure, plan.key.encode() if plan else b"", "grid (config, curves, axes, mode or batch size)")
    progress = progress_setting(args) if leader else False
    driver.prepare_problem(prob, progress=progress, log=(lambda s: err(f"diffsph: {s}")) if leader else None)
    processes.agree(token=processes.fingerprint(prob.data(mode)), what="inert history",
                    hint="the processes must compute the same history (the same diffsph, JAX and CPU kind) or "
                         "read it from one shared DIFFSPH_CACHE")
    if resume is not None:
        err(f"diffsph: resuming {partial}: {resume.n_done} of {plan.n_batches} batches done")
    pbar = bar(plan.n_points, desc=f"grid ({mode})", unit="point", progress=progress)

    def show(i, total):
        pbar.update(i - pbar.n)

    try:
        res = grid.evaluate_grid(prob, plan=plan, resume=resume, progress=show,
                                 on_batch=(lambda part: grid.write_partial(partial, plan, part)) if partial else None)
    except KeyboardInterrupt:
        saved = grid.saved_batches(partial, plan) if partial is not None else 0
        if not saved:
            raise
        err(f"diffsph: interrupted; {saved} of {plan.n_batches} batches are saved in {partial}: rerun the same "
            "command to continue")
        return 130, None, None, None, None, None
    finally:
        pbar.close()
    if not leader:
        return 0, None, None, None, None, None
    return None, res, prob, dest, png, partial
