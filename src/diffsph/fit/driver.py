r"""The fit driver behind ``diffsph fit``: config -> experiments -> stages -> result file.

:func:`run_fit` does, for a validated :class:`~diffsph.fit.config.FitConfig`:

1. builds every experiment (scene + curve; bad input fails here, before anything runs or is
   written) and runs or loads its inert history (:mod:`diffsph.fit.history`);
2. runs the stages of the mode -- ``frozen``; ``coupled``; or ``frozen`` then a ``coupled``
   polish started at the frozen optimum -- each one :func:`diffsph.fit.optimize.minimize` on the
   stacked residuals of all experiments (closed-form scale and optional baseline per curve,
   :func:`diffsph.fit.loss.scaled_fit`; weights ``1/sigma^2`` when the curves carry sigma, else
   each curve is divided by its maximum so the experiments weigh alike);
3. the Gauss--Newton uncertainty at the final optimum (:func:`diffsph.fit.uncertainty.fit_uncertainty`,
   ``n_linear`` = one scale (+ one baseline) per experiment);
4. the report: fitted values, standard errors, correlation, identifiability issues, per-stage
   counts, per-experiment scale/baseline/tau_b2 at the cloud, and -- for ``frozen+coupled`` --
   the difference between the two fidelities at the final parameters.

Robustness: Ctrl-C (``reason = "interrupted"``) and a non-finite simulation (``"nonfinite"``)
end the stage with the best point so far, which is written to the output file; the output file
is rewritten atomically after every iteration, so ``--resume FIT.h5`` continues a killed fit
(the LM damping is restored; a finished stage is not redone).  Exit status: 0 (fit completed,
converged or not -- see ``converged``), 3 (non-finite simulation), 130 (interrupted).

The measured camera curves of the paper are not public: ``fitting/data`` holds synthetic ones.
"""
from __future__ import annotations

import dataclasses
import datetime as _dt
import functools
import math
import os
import sys
import time
from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np

from ..base.errors import ConfigError
from .fitfile import fingerprint, read_fit_file, write_fit_file
from .model_error import describe as describe_model_error
from .model_error import Background, comparison_problem, resolution_error
from .optimize import minimize
from .optimize.evaluators import is_host
from .optimize.stopping import StatTest
from .problem import Problem
from .profile import gn_screen, profile_intervals
from ..base.progress import bar, human_seconds
from ..host.cost import estimate_steps
from .progress import ProgressBar
from .report import add_inflation, add_profile, add_screen, basin_issues, compare_modes, fit_report
from .start import grid_start
from .transforms import from_unconstrained
from .uncertainty import fit_uncertainty

__all__ = ["Problem", "FitOutcome", "run_fit", "prepare_problem", "coupled_estimate", "EXIT"]

EXIT = {"ok": 0, "nonfinite": 3, "interrupted": 130}


# ----------------------------------------------------------------------------------------------
# stages
# ----------------------------------------------------------------------------------------------

def _stages(mode: str):
    return {"frozen": ["frozen"], "coupled": ["coupled"], "frozen+coupled": ["frozen", "coupled"]}[mode]


def _stage_settings(fc, stage_index: int) -> dict:
    return fc.optimizer if stage_index == 0 else fc.polish


def _stage_residual(prob, fc, stage: str, stage_index: int):
    """The residual a stage minimises (and its uncertainty and profiles use): for a host-looped mode
    (:data:`~diffsph.fit.problem.FD_BATCH`) the compiled single runs the finite-difference Jacobians share,
    unless the stage differentiates it (``jac = "fwd"``/``"rev"``, or a method with its own gradient): then
    it is built with the config's rematerialisation."""
    s = _stage_settings(fc, stage_index)
    if s["method"] == "lm" and s["jac"] in ("fd", "fd_forward", "jvp"):
        return prob.residual_fn(stage)
    return prob.residual_fn(stage, fc.fit["remat"])


#: prepare the model-error term's comparison problem on a second thread while the fit's own inert run and
#: first stage go on (``DIFFSPH_BACKGROUND=0`` turns it off). Measured on the cold main job, 3 alternated
#: rounds on 2 cores: fit 48.1 s against 61.5 s without (medians; the comparison's 4-mm inert history and
#: reactive-run compilation overlap the 8-mm ones; benchmarks/results/main_job_bg_ab.json, where side b's
#: switch had its development name ``_NOBG=1``). The result is the same: the thread only prepares.
BACKGROUND = os.environ.get("DIFFSPH_BACKGROUND", "1") != "0"


def _prepare_comparison(fine, mode: str):
    """Prepare the model-error term's comparison problem ``fine`` and, for a host-looped ``mode``, compile its
    single runs by one evaluation at the start point (a run that fails there is left to the real call to
    report). Returns ``fine``."""
    fine.prepare()
    r = fine.residual_fn(mode)
    if is_host(r):
        try:
            jax.block_until_ready(r(jnp.asarray(fine.space.z0()), fine.data(mode)))
        except Exception:  # noqa: BLE001  (only a warm-up: resolution_error evaluates it again and reports)
            pass
    return fine


def _options(method, s, prob=None, stage=None):
    if method == "adam":
        return {"learning_rate": s["learning_rate"]}
    if method == "lm":
        opt = {"lambda0": s["lambda0"], "speculate": s["speculate"], "broyden": s["broyden"]}
        if s["stop"] == "statistical" and prob is not None:
            opt["stat"] = StatTest(sigma_known=prob.sigma_known, n_linear=prob.n_linear, step_tol=s["stop_step"],
                                   chi2_tol=s["stop_chi2"], resolution=s["stop_resolution"],
                                   axes=s["stop_axes"], confirm=prob.resolution_jac(stage),
                                   line=prob.loss_batch(stage) if s["stop_line_chi2"] > 0 else None,
                                   line_chi2=s["stop_line_chi2"])
        return opt
    return {}


class _Checkpointer:
    """minimize callback: progress bar + user callback + output rewrite after every iteration."""

    def __init__(self, writer, stage, names, bar=None, user=None):
        self.writer, self.stage, self.names, self.bar, self.user = writer, stage, names, bar, user
        self.history = []

    def __call__(self, info):
        if self.bar is not None:
            self.bar(info)
        self.history.append((info.iteration, info.loss, info.forward_evals))
        if self.writer is not None:
            self.writer(self.stage, info)
        if self.user is not None:
            return self.user(info)
        return None

    def close(self):
        if self.bar is not None:
            self.bar.close()


def coupled_estimate(prob, settings, n_params: int) -> str:
    """The line printed before a coupled stage: each evaluation's reactive run (steps, particles, the
    cost model's time) and the stage's bound, ``max_iter`` iterations of one residual and one Jacobian
    (``jac = fd``: 2p runs; fwd/jvp: about p + 1 runs' worth; rev: about 3)."""
    steps = [e.window_steps() for e in prob.experiments]
    per = sum(estimate_steps(n, int(e.setup.meta["particles"]), int(e.setup.meta["cloud_particles"]), burn=True,
                             compile=False)["wall_s"] for n, e in zip(steps, prob.experiments))
    jac_runs = {"fd": 2 * n_params, "fd_forward": n_params, "fwd": n_params + 1, "jvp": n_params + 1, "rev": 3}.get(settings["jac"], n_params + 1)
    bound = settings["max_iter"] * (1 + jac_runs) * per
    return (f"coupled stage: each evaluation is a reactive run of {' + '.join(map(str, steps))} steps "
            f"(estimated {human_seconds(per)} after compiling); at most {settings['max_iter']} iterations of "
            f"1 + {jac_runs} runs (jac = {settings['jac']}): at most {human_seconds(bound)} "
            "(cost model, benchmarks/cost_model.py)")


def _stage_dict(res, wall, names) -> dict:
    return dict(method=res.method, reason=res.reason, converged=bool(res.converged), loss=float(res.loss),
                iterations=int(res.iterations), forward_evals=int(res.forward_evals), n_residual=int(res.n_residual),
                n_jacobian=int(res.n_jacobian), n_gradient=int(res.n_gradient), wall_s=float(wall),
                params={n: float(v) for n, v in zip(names, res.theta)},
                history=[float(h) for h in res.history], eval_history=[int(e) for e in res.eval_history],
                convergence=res.convergence)


def prepare_problem(prob, progress=False, log=None):
    """Run (or load) every experiment's inert history, each announced first through ``log``: cached, or
    its particles, steps and the cost model's time (:func:`diffsph.host.cost.estimate_steps`), with a
    progress bar in simulated milliseconds (:mod:`diffsph.base.progress`)."""
    log = log or (lambda s: None)
    if prob.prepared:
        return prob
    bars = {}

    def inert_progress(name, t):
        b = bars.get(name)
        if b is not None:
            b.update(max(0.0, t * 1e3 - b.n))

    for e in prob.experiments:
        plan = e.inert_plan()
        if plan["cached"]:
            log(f"inert history of {e.name} ({e.cfg['scene']['name']}): cached")
            continue
        est = estimate_steps(plan["steps"], plan["particles"], plan["cloud_particles"])
        log(f"inert history of {e.name} ({e.cfg['scene']['name']}): {plan['particles']} gas + "
            f"{plan['cloud_particles']} cloud particles, about {plan['steps']} steps"
            + (f" of dt = {e.model.dt:.3g} s; " if e.model.dt_mode == "fixed" else " (adaptive, estimated from above); ")
            + f"estimated {human_seconds(est['wall_s'])} ({est['method']})")
        bars[e.name] = bar(round(plan["t_end_s"] * 1e3, 3), desc=f"inert {e.name}", unit="ms", progress=progress,
                           bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} ms [{elapsed}<{remaining}]")
    try:
        prob.prepare(progress=inert_progress)
    finally:
        for b in bars.values():
            b.close()
    return prob


class FitOutcome:
    """What :func:`run_fit` returns: ``report`` (the JSON dict), ``status`` ('ok' | 'nonfinite' |
    'interrupted'), ``exit_code``, the :class:`Problem`, the last ``result`` (FitResult) and
    ``uncertainty`` (or None)."""

    def __init__(self, report, status, problem, result, uncertainty, stage_results):
        self.report, self.status, self.problem = report, status, problem
        self.result, self.uncertainty, self.stage_results = result, uncertainty, stage_results

    @property
    def exit_code(self) -> int:
        return EXIT[self.status]


def run_fit(fc, *, out=None, resume=None, progress: bool = False, callback=None, curves=None,
            problem: Optional[Problem] = None, log=None) -> FitOutcome:
    """Run a fit (see the module docstring).  ``out``: result file (HDF5, atomic, rewritten every
    iteration); ``resume``: a result file of the same fit to continue; ``progress``: progress bars
    on stderr (TTY only); ``callback(IterInfo)``: called every iteration (return True to stop);
    ``log(text)``: status lines."""
    t_start = time.perf_counter()
    log = log or (lambda s: None)
    saved = None
    if resume is not None:
        saved = read_fit_file(resume)
        if saved["fingerprint"] != fingerprint(fc):
            raise ConfigError(f"--resume {resume}: the file was written by a different fit (parameters, bounds, "
                              "mode, experiments or window differ)")
    prob = problem or Problem(fc, curves=curves)
    fine = None
    if fc.model_error["method"] != "none" and prob.sigma_known and not prob.prepared and BACKGROUND:
        # the model-error term's comparison problem does not depend on the parameters up to its reactive
        # run: its inert history and that run's compilation go on a second thread, beside this problem's
        # inert run and first stage (BACKGROUND)
        fine = Background(functools.partial(_prepare_comparison, comparison_problem(prob, fc.model_error),
                                            _stages(fc.mode)[-1]))
    prepare_problem(prob, progress=progress, log=log)
    space = prob.space
    stages = _stages(fc.mode)
    stage_results, stage_reports = {}, {}
    dict(stage=None, report=None)
    header = dict(created=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"))

    def write(status, stage, info=None, final_report=None, unc=None):
        if out is None:
            return
        write_fit_file(out, fc=fc, prob=prob, status=status, stage_reports=stage_reports, stage_results=stage_results,
                       running=(stage, info), report=final_report, uncertainty=unc, header=header,
                       start_curves=start_curves, start_stage=stages[0])

    def live(stage, info):
        write("running", stage, info)

    z = space.z0()
    status = "ok"
    res = None
    model_error = None
    starts, start_rep = [z], None
    if fc.start["method"] == "grid" and not (saved or {}).get("stages"):
        g = grid_start(prob, fc.start, fc.start["mode"] or stages[0], log=log)
        starts, start_rep = g["starts"], g["report"]
    # the model at the start (first stage's fidelity, scale and baseline fitted): the fit file keeps it
    # beside the fitted curve, so a plot shows how far the fit moved
    start_curves = None
    try:
        r0 = _stage_residual(prob, fc, stages[0], 0)
        _r0, aux0 = (r0 if is_host(r0) else jax.jit(r0))(jnp.asarray(starts[0]), prob.data(stages[0]))
        start_curves = [np.asarray(c, float) for c in aux0["curves"]]
    except KeyboardInterrupt:
        raise
    except Exception:  # noqa: BLE001  (a start the model cannot evaluate: the fit itself will say so)
        start_curves = None
    for i, stage in enumerate(stages):
        s = _stage_settings(fc, i)
        method = s["method"]
        prev = (saved or {}).get("stages", {}).get(stage)
        resume_dict = None
        if prev is not None:
            if prev.get("done"):
                resume_dict = dict(prev["checkpoint"])
                log(f"stage {stage}: done in {resume}, re-evaluating its end point")
            else:
                resume_dict = dict(prev["checkpoint"])
                log(f"stage {stage}: resuming at iteration {resume_dict['iterations']}")
        if i == len(stages) - 1 and fc.model_error["method"] != "none":
            # the model's resolution error as noise, at the point the final stage starts from
            z_m = starts[0] if i == 0 else z
            theta_m = np.asarray(from_unconstrained(space, jnp.asarray(z_m)))
            values = np.stack([np.asarray(space.select(theta_m, k)) for k in range(len(prob.experiments))])
            model_error = resolution_error(prob, values, fc.model_error, mode=stage, log=log, z=z_m, fine=fine)
            log(describe_model_error(model_error))
        r_fn = _stage_residual(prob, fc, stage, i)
        data = prob.data(stage)
        if stage == "coupled":
            log(coupled_estimate(prob, s, len(space.names)))
        pbar = ProgressBar(s["max_iter"], names=space.names, progress=progress, desc=f"{stage} fit")
        cb = _Checkpointer(live if out is not None else None, stage, space.names, pbar, callback)
        max_iter = s["max_iter"]
        if prev is not None and prev.get("done"):
            max_iter = int(resume_dict["iterations"])  # nothing new: evaluate and report
        t0 = time.perf_counter()
        kw = {} if resume_dict is None else {"resume": resume_dict}
        jac = prob.jac_arg(stage, s["jac"], s["fd_step"]) if method in ("lm",) else "fwd"
        if method == "optx-lm" and s["jac"] != "fwd":
            raise ConfigError(f"{'optimizer' if i == 0 else 'polish'}.method = \"optx-lm\" supports only jac = \"fwd\"")
        opts = _options(method, s, prob, stage)
        try:
            if i == 0 and len(starts) > 1:
                # multistart from the start grid's basins: each run silently, the lowest end point is the stage
                runs = [minimize(method, r_fn, z0, max_iter=max_iter, tol=s["tol"], gtol=s["gtol"], jac=jac,
                                 has_aux=True, args=data, space=space, options=opts) for z0 in starts]
                best = min(range(len(runs)), key=lambda k: runs[k].loss if math.isfinite(runs[k].loss) else math.inf)
                start_rep["runs"] = [dict(start_loss=float(start_rep["start_losses"][k]), loss=float(r.loss),
                                          reason=r.reason, forward_evals=int(r.forward_evals),
                                          params={n: float(v) for n, v in zip(space.names, r.theta)})
                                     for k, r in enumerate(runs)]
                start_rep["chosen"] = int(best)
                res = runs[best]
            else:
                z_i = starts[0] if i == 0 else z
                res = minimize(method, r_fn, z_i, max_iter=max_iter, tol=s["tol"], gtol=s["gtol"], callback=cb,
                               jac=jac, has_aux=True, args=data, space=space, options=opts, **kw)
        finally:
            cb.close()
        wall = time.perf_counter() - t0
        if prev is not None and prev.get("done"):
            res = _restore_reason(res, prev)
            wall += float(prev["report"].get("wall_s", 0.0))
        elif prev is not None:
            wall += float(prev.get("report", {}).get("wall_s", 0.0))
        stage_results[stage] = res
        stage_reports[stage] = _stage_dict(res, wall, space.names)
        stage_reports[stage]["done"] = res.reason not in ("interrupted", "nonfinite")
        log(f"stage {stage}: {res.summary(space.names)}")
        z = res.z
        if res.reason == "interrupted":
            status = "interrupted"
            break
        if res.reason == "nonfinite":
            status = "nonfinite"
            break
    final_stage = list(stage_results)[-1]
    unc = None
    if status == "ok":
        try:
            st = _stage_settings(fc, len(stage_results) - 1)
            unc = fit_uncertainty(res, r_fn, sigma_known=prob.sigma_known, space=space,
                                  n_linear=prob.n_linear, has_aux=True, args=prob.data(final_stage),
                                  jac=prob.jac_arg(final_stage, st["jac"], st["fd_step"]),
                                  kind=fc.uncertainty["kind"])
        except KeyboardInterrupt:
            status, unc = "interrupted", None
    wall_fit = time.perf_counter() - t_start
    prof, screen = None, None
    pmode = fc.uncertainty["profile"]
    if status == "ok" and unc is not None and pmode != "never":
        try:
            which = None
            if pmode == "auto":
                # profile only where the Gauss-Newton interval fails the screen (diffsph.fit.profile.gn_screen)
                screen = gn_screen(prob.loss_batch(final_stage), res.z, float(res.loss), unc.cov_z, float(unc.s2),
                                   prob.data(final_stage), fc.uncertainty["screen_factor"], list(space.names))
                which = [i for i, n in enumerate(space.names) if screen[n]["flagged"]]
            if which is None or which:
                prof = profile_intervals(r_fn, res.z, float(res.loss), unc.cov_z, space=space,
                                         args=prob.data(final_stage), delta=0.5 * float(unc.s2), which=which,
                                         jac="fd" if final_stage == "coupled" else "fwd",
                                         stat=StatTest(sigma_known=prob.sigma_known, n_linear=prob.n_linear))
        except KeyboardInterrupt:
            prof = None
    report = fit_report(fc, prob, res, final_stage, unc, stage_reports, status, wall_fit)
    if model_error is not None:
        # chi^2, errors and intervals above are with this term in sigma (diffsph.fit.model_error)
        report["model_error"] = model_error
    if start_rep is not None:
        report["start"] = start_rep
        report.setdefault("issues", []).extend(basin_issues(start_rep, report, fc.start["basin_dchi2"]))
    if screen is not None:
        add_screen(report, screen, fc.uncertainty["screen_factor"])
    if prof is not None:
        add_profile(report, prof)
    if screen is not None or prof is not None:
        report["profile_wall_s"] = time.perf_counter() - t_start - wall_fit
    add_inflation(report, fc.uncertainty["inflate"], fc.uncertainty["inflate_factor"], fc.fit["burn_model"],
                  final_stage, fc.model_error["method"])
    if fc.mode == "frozen+coupled" and status == "ok" and "coupled" in stage_results:
        report["frozen_vs_coupled"] = compare_modes(prob, stage_results)
    write(status, None, None, final_report=report, unc=unc)
    return FitOutcome(report, status, prob, res, unc, stage_results)


def _restore_reason(res, prev):
    rep = prev["report"]
    return dataclasses.replace(res, reason=rep["reason"], converged=bool(rep["converged"]),
                               convergence=rep.get("convergence", res.convergence))
