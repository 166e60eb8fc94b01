r"""The fit driver behind ``diffsph fit``: config -> experiments -> stages -> result file.

:func:`run_fit` does, for a validated :class:`~diffsph.fit.fitconfig.FitConfig`:

1. builds every experiment (scene + curve; bad input fails here, before anything runs or is
   written) and runs or loads its inert history (:mod:`diffsph.fit.frozen`);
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

import datetime as _dt
import json
import math
import sys
import time
from pathlib import Path
from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import ConfigError, DiffsphError
from .experiment import Experiment, burn_params
from .loss import scaled_fit, weights_from_sigma
from .optimize import CONVERGED_REASONS, minimize
from .transforms import dtheta_dz, from_unconstrained
from ..atomic import atomic_path

__all__ = ["Problem", "FitOutcome", "run_fit", "write_fit_file", "read_fit_file", "FIT_FORMAT", "EXIT"]

FIT_FORMAT = "diffsph-fit"
FIT_FORMAT_VERSION = 1
EXIT = {"ok": 0, "nonfinite": 3, "interrupted": 130}
R_MOL = 8.314462618


# ----------------------------------------------------------------------------------------------
# the least-squares problem
# ----------------------------------------------------------------------------------------------

class Problem:
    """Experiments + parameter space + residual functions of both modes.

    ``curves``: optional list of pre-loaded :class:`~diffsph.fit.data.Curve` (one per experiment)
    to use instead of the files named in the config (notebooks, tests, synthetic twins).
    """

    def __init__(self, fc, curves=None):
        self.fc = fc
        self.space = fc.param_space()
        self.names = fc.names
        f = fc.fit
        self.experiments = [
            Experiment(spec, fc.scene_overrides(), f["window"], history_dt=f["history_dt"],
                       observable=f["observable"], chunk_dt=f["chunk_dt"], use_cache=f["cache"],
                       curve=None if curves is None else curves[k])
            for k, spec in enumerate(fc.experiments)]
        self.fit_baseline = bool(f["fit_baseline"])
        self.sigma_known = all(e.curve.sigma is not None for e in self.experiments)
        self.n_linear = len(self.experiments) * (2 if self.fit_baseline else 1)
        # data weights: sigma when every curve has one, else unit weights on max-normalised curves
        self.ynorm = [1.0 if self.sigma_known else float(np.max(np.abs(e.curve.y))) or 1.0
                      for e in self.experiments]
        self._res = {}
        self.prepared = False

    def prepare(self, progress=None) -> "Problem":
        T_low = self.fc.T_low()
        for e in self.experiments:
            cb = None if progress is None else (lambda t, n=e.name: progress(n, t))
            e.prepare(T_low, progress=cb)
        self.prepared = True
        return self

    @property
    def n_points(self) -> int:
        return sum(e.curve.n for e in self.experiments)

    def data(self, mode: str):
        return tuple(e.data(mode) for e in self.experiments)

    def _targets(self):
        """Per experiment: the measured curve divided by its norm, and its weights (1/sigma or 1)."""
        ys = [jnp.asarray(e.curve.y / n) for e, n in zip(self.experiments, self.ynorm)]
        return ys, [weights_from_sigma(e.curve.sigma) for e in self.experiments]

    def model_fns(self, mode: str, remat: str = "step"):
        return [e.curve_fn(mode, self.names, remat) for e in self.experiments]

    def residual_fn(self, mode: str, remat: Optional[str] = None):
        """``(z, data) -> (r, aux)``; aux: degenerate, scale, baseline (data units), curves."""
        remat = remat or self.fc.fit["remat"]
        key = (mode, remat)
        if key in self._res:
            return self._res[key]
        fns = self.model_fns(mode, remat)
        space, base = self.space, self.fit_baseline
        ys, ws = self._targets()
        norms = jnp.asarray(self.ynorm)

        def residual(z, data):
            theta = from_unconstrained(space, z)
            fits, curves = [], []
            for k, fn in enumerate(fns):
                s = fn(space.select(theta, k), data[k])
                fit = scaled_fit(s, ys[k], ws[k], base)
                fits.append(fit)
                curves.append((fit.scale * s + fit.baseline) * norms[k])
            return jnp.concatenate([ft.residuals for ft in fits]), {
                "degenerate": jnp.any(jnp.stack([ft.degenerate for ft in fits])),
                "scale": jnp.stack([ft.scale for ft in fits]) * norms,
                "baseline": jnp.stack([ft.baseline for ft in fits]) * norms,
                "curves": tuple(curves),
            }

        self._res[key] = residual
        return residual

    def residual_parts(self, mode: str, remat: Optional[str] = None):
        """Per-experiment residuals ``[r_k(z, data_k) -> (n_k,)]`` (the blocks of :meth:`residual_fn`)."""
        remat = remat or self.fc.fit["remat"]
        key = ("parts", mode, remat)
        if key in self._res:
            return self._res[key]
        fns = self.model_fns(mode, remat)
        space, base = self.space, self.fit_baseline
        ys, ws = self._targets()

        def part(k):
            def r(z, d):
                theta = from_unconstrained(space, z)
                return scaled_fit(fns[k](space.select(theta, k), d), ys[k], ws[k], base).residuals
            return r

        out = [part(k) for k in range(len(fns))]
        self._res[key] = out
        return out

    def jac_arg(self, mode: str, kind: str, fd_step: float = 1e-3):
        """What ``minimize(jac=...)`` gets for a Jacobian ``kind``: "fwd"/"rev" as they are; "jvp" and
        "fd" as jitted callables ``(z, data) -> J`` (cached, so their compiled code is reused).

        Both use the block structure of a joint fit: experiment k's residuals depend only on the shared
        coordinates and its own, so only those columns are computed.

        * ``jvp``: one ``jax.jvp`` per relevant parameter in one jitted call, each with its own primal
          pass (an alternative to ``fwd``, whose ``vmap``-batched tangents share one primal pass and,
          since the stepper's fusion boundaries (:mod:`diffsph.materialise`), cost less:
          docs/fitting.md);
        * ``fd``: central differences with step ``fd_step * |theta_i|`` in each physical parameter
          (mapped to z through the transform), the 2 p_k perturbed runs of experiment k as one
          ``vmap`` batch.  The step sets the scale of the slope: the coupled loss is piecewise smooth
          with structure below ~1e-4 relative in T_ign (docs/fitting.md), which a 1e-3 step averages.
        """
        if kind in ("fwd", "rev"):
            return kind
        key = ("jac", mode, kind, float(fd_step))
        if key in self._res:
            return self._res[key]
        if kind not in ("jvp", "fd"):
            raise ConfigError(f"unknown Jacobian kind {kind!r} (fwd, jvp, rev, fd)")
        parts = self.residual_parts(mode, "none")
        space = self.space
        p = space.size
        cols = [np.nonzero((space.experiment < 0) | (space.experiment == k))[0] for k in range(len(parts))]

        def J(z, data):
            blocks = []
            if kind == "fd":
                theta = from_unconstrained(space, z)
                D = dtheta_dz(space, z)
                h_all = fd_step * jnp.maximum(jnp.abs(theta), 1e-300) / jnp.where(D > 0, D, 1.0)
            for k, r in enumerate(parts):
                c = cols[k]
                eye = jnp.eye(p, dtype=z.dtype)[c]
                if kind == "jvp":
                    jc = [jax.jvp(lambda zz: r(zz, data[k]), (z,), (eye[i],))[1] for i in range(len(c))]
                    Jk = jnp.stack(jc, axis=1)
                else:
                    h = h_all[c]
                    E = eye * h[:, None]
                    Z = jnp.concatenate([z[None, :] + E, z[None, :] - E])
                    R = jax.vmap(lambda zz: r(zz, data[k]))(Z)
                    Jk = ((R[: len(c)] - R[len(c):]) / (2.0 * h[:, None])).T
                blocks.append(jnp.zeros((Jk.shape[0], p), z.dtype).at[:, c].set(Jk))
            return jnp.concatenate(blocks, axis=0)

        f = jax.jit(J)
        self._res[key] = f
        return f

    def theta_loss_fn(self, mode: str, names=None, remat: Optional[str] = None):
        """``(values (len(names),) per experiment stacked (n_exp, len(names)), data) -> (loss, curves)``
        in *physical* parameters (no transform) -- the grid evaluator."""
        names = tuple(names or self.names)
        remat = remat or self.fc.fit["remat"]
        fns = [e.curve_fn(mode, names, remat) for e in self.experiments]
        ys, ws = self._targets()
        base, norms = self.fit_baseline, self.ynorm

        def f(values, data):
            L, curves = 0.0, []
            for k, fn in enumerate(fns):
                s = fn(values[k], data[k])
                ft = scaled_fit(s, ys[k], ws[k], base)
                L = L + ft.loss
                curves.append((ft.scale * s + ft.baseline) * norms[k])
            return L, tuple(curves)

        return f


# ----------------------------------------------------------------------------------------------
# stages
# ----------------------------------------------------------------------------------------------

def _stages(mode: str):
    return {"frozen": ["frozen"], "coupled": ["coupled"], "frozen+coupled": ["frozen", "coupled"]}[mode]


def _stage_settings(fc, stage_index: int) -> dict:
    return fc.optimizer if stage_index == 0 else fc.polish


def _options(method, s):
    if method == "adam":
        return {"learning_rate": s["learning_rate"]}
    if method == "lm":
        return {"lambda0": s["lambda0"], "speculate": s["speculate"], "broyden": s["broyden"]}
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


def _stage_dict(res, wall, names) -> dict:
    return dict(method=res.method, reason=res.reason, converged=bool(res.converged), loss=float(res.loss),
                iterations=int(res.iterations), forward_evals=int(res.forward_evals), n_residual=int(res.n_residual),
                n_jacobian=int(res.n_jacobian), n_gradient=int(res.n_gradient), wall_s=float(wall),
                params={n: float(v) for n, v in zip(names, res.theta)},
                history=[float(h) for h in res.history], eval_history=[int(e) for e in res.eval_history])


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


def _fingerprint(fc) -> str:
    d = dict(names=list(fc.names), params=[(p.name, p.lo, p.hi, p.scale, p.shared) for p in fc.params],
             mode=fc.mode, experiments=[e.name for e in fc.experiments], window=list(fc.fit["window"]),
             burn_model=fc.fit["burn_model"])
    return json.dumps(d, sort_keys=True)


def run_fit(fc, *, out=None, resume=None, progress: bool = False, callback=None, curves=None,
            problem: Optional[Problem] = None, log=None) -> FitOutcome:
    """Run a fit (see the module docstring).  ``out``: result file (HDF5, atomic, rewritten every
    iteration); ``resume``: a result file of the same fit to continue; ``progress``: progress bars
    on stderr (TTY only); ``callback(IterInfo)``: called every iteration (return True to stop);
    ``log(text)``: status lines."""
    from .progress import ProgressBar
    from .uncertainty import fit_uncertainty

    t_start = time.perf_counter()
    log = log or (lambda s: None)
    saved = None
    if resume is not None:
        saved = read_fit_file(resume)
        if saved["fingerprint"] != _fingerprint(fc):
            raise ConfigError(f"--resume {resume}: the file was written by a different fit (parameters, bounds, "
                              "mode, experiments or window differ)")
    prob = problem or Problem(fc, curves=curves)
    if not prob.prepared:
        def inert_progress(name, t):
            if progress and sys.stderr.isatty():
                sys.stderr.write(f"\r  inert run {name}: t = {t * 1e3:.2f} ms")
                sys.stderr.flush()
        for e in prob.experiments:
            log(f"inert history of {e.name} ({e.cfg['scene']['name']}, dt = {e.model.dt:.3g} s)")
        prob.prepare(progress=inert_progress)
        if progress and sys.stderr.isatty():
            sys.stderr.write("\n")
    space = prob.space
    stages = _stages(fc.mode)
    stage_results, stage_reports = {}, {}
    state = dict(stage=None, report=None)
    header = dict(created=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"))

    def write(status, stage, info=None, final_report=None, unc=None):
        if out is None:
            return
        write_fit_file(out, fc=fc, prob=prob, status=status, stage_reports=stage_reports, stage_results=stage_results,
                       running=(stage, info), report=final_report, uncertainty=unc, header=header)

    def live(stage, info):
        write("running", stage, info)

    z = space.z0()
    status = "ok"
    res = None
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
        r_fn = prob.residual_fn(stage)
        data = prob.data(stage)
        bar = ProgressBar(s["max_iter"], names=space.names) if progress else None
        cb = _Checkpointer(live if out is not None else None, stage, space.names, bar, callback)
        max_iter = s["max_iter"]
        if prev is not None and prev.get("done"):
            max_iter = int(resume_dict["iterations"])  # nothing new: evaluate and report
        t0 = time.perf_counter()
        kw = {} if resume_dict is None else {"resume": resume_dict}
        jac = prob.jac_arg(stage, s["jac"], s["fd_step"]) if method in ("lm",) else "fwd"
        if method == "optx-lm" and s["jac"] != "fwd":
            raise ConfigError(f"{'optimizer' if i == 0 else 'polish'}.method = \"optx-lm\" supports only jac = \"fwd\"")
        res = minimize(method, r_fn, z, max_iter=max_iter, tol=s["tol"], gtol=s["gtol"], callback=cb,
                       jac=jac, has_aux=True, args=data, space=space, options=_options(method, s), **kw)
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
            unc = fit_uncertainty(res, prob.residual_fn(final_stage), sigma_known=prob.sigma_known, space=space,
                                  n_linear=prob.n_linear, has_aux=True, args=prob.data(final_stage),
                                  jac=prob.jac_arg(final_stage, st["jac"], st["fd_step"]),
                                  kind=fc.uncertainty["kind"])
        except KeyboardInterrupt:
            status, unc = "interrupted", None
    wall_fit = time.perf_counter() - t_start
    prof = None
    if status == "ok" and unc is not None and fc.uncertainty["profile"]:
        from .profile import profile_intervals

        try:
            prof = profile_intervals(prob.residual_fn(final_stage), res.z, float(res.loss), unc.cov_z, space=space,
                                     args=prob.data(final_stage), delta=0.5 * float(unc.s2),
                                     jac="fd" if final_stage == "coupled" else "fwd")
        except KeyboardInterrupt:
            prof = None
    report = _report(fc, prob, res, final_stage, unc, stage_reports, status, wall_fit)
    if prof is not None:
        _add_profile(report, prof)
        report["profile_wall_s"] = time.perf_counter() - t_start - wall_fit
    if fc.mode == "frozen+coupled" and status == "ok" and "coupled" in stage_results:
        report["frozen_vs_coupled"] = _compare_modes(prob, stage_results)
    write(status, None, None, final_report=report, unc=unc)
    return FitOutcome(report, status, prob, res, unc, stage_results)


def _restore_reason(res, prev):
    import dataclasses

    rep = prev["report"]
    return dataclasses.replace(res, reason=rep["reason"], converged=bool(rep["converged"]))


def _tau_cloud(prob, theta, names) -> list:
    out = []
    for k, e in enumerate(prob.experiments):
        vals = np.asarray(prob.space.select(jnp.asarray(theta), k))
        p = burn_params(e.base_params, names, vals)
        entry = {}
        try:
            Tc = e.cloud_temperature(vals, names)
        except Exception:  # no burning at all: nothing to quote
            Tc = math.nan
        entry["T_cloud_K"] = Tc
        if e.settings.model == "diff_oh" and math.isfinite(Tc):
            entry["tau_b2_cloud_s"] = float(p.c2) * math.exp(float(p.Ea2) / (R_MOL * Tc))
        if e.settings.model in ("diff_kv", "tot"):
            entry["tau_b1_d0_s"] = float(p.K) * e.model.dust.d0 ** 2
        out.append(entry)
    return out


def _report(fc, prob, res, stage, unc, stage_reports, status, wall) -> dict:
    names = prob.space.names
    rep = dict(
        mode=fc.mode,
        final_stage=stage,
        status=status,
        params={n: float(v) for n, v in zip(names, res.theta)},
        stderr={n: (float(v) if unc is not None else None) for n, v in
                zip(names, unc.stderr if unc is not None else [math.nan] * len(names))},
        names=list(names),
        correlation=(unc.corr.tolist() if unc is not None else None),
        loss=float(res.loss),
        iterations=int(sum(s["iterations"] for s in stage_reports.values())),
        forward_evals=int(sum(s["forward_evals"] for s in stage_reports.values())),
        wall_s=float(wall),
        converged=bool(res.converged and status == "ok"),
        reason=res.reason,
        stages=stage_reports,
        n_points=prob.n_points,
        sigma_known=prob.sigma_known,
        burn_model=fc.fit["burn_model"],
    )
    if unc is not None:
        rep["reduced_chi2"] = float(unc.reduced_chi2)
        rep["dof"] = int(unc.dof)
        rep["issues"] = [dict(kind=i.kind, params=list(i.params), message=i.message) for i in unc.issues]
        rep["identifiable"] = {n: bool(v) for n, v in zip(names, unc.identifiable)}
    exps = {}
    taus = _tau_cloud(prob, res.theta, prob.names) if status == "ok" else [{} for _ in prob.experiments]
    aux = res.aux or {}
    for k, e in enumerate(prob.experiments):
        d = dict(scene=e.cfg["scene"]["name"], curve=e.curve.source, n_points=e.curve.n,
                 t_reflection_s=float(e.history.t_reflection), t_start_s=float(e.t0),
                 dt_s=float(e.model.dt), gas_particles=int(e.setup.meta["particles"]),
                 inert_wall_s=float(e.history.wall_s), inert_cached=bool(e.history.cached))
        if "scale" in aux:
            d["scale"] = float(np.asarray(aux["scale"])[k])
            d["baseline"] = float(np.asarray(aux["baseline"])[k])
        d.update(taus[k])
        exps[e.name] = d
    rep["experiments"] = exps
    return rep


def _add_profile(report, prof) -> None:
    """Profile-likelihood intervals into the report (``profile``, ``stderr_profile``, issues)."""
    from .profile import profile_issues

    report["profile"] = {n: {k: v for k, v in d.items() if k != "points"} | {"points": [list(q) for q in d["points"]]}
                         for n, d in prof.items()}
    report["stderr_profile"] = {n: d["half_width"] for n, d in prof.items()}
    report.setdefault("issues", []).extend(profile_issues(prof, report["stderr"]))


def _compare_modes(prob, stage_results) -> dict:
    """Frozen vs coupled at the final (coupled) parameters and between the two optima."""
    rc, rf = stage_results["coupled"], stage_results["frozen"]
    names = prob.space.names
    out = dict(params_frozen={n: float(v) for n, v in zip(names, rf.theta)},
               params_coupled={n: float(v) for n, v in zip(names, rc.theta)},
               loss_frozen_stage=float(rf.loss), loss_coupled_stage=float(rc.loss))
    # loss of the frozen model at the coupled optimum, and the model curves' difference there
    fr = prob.residual_fn("frozen")
    r, aux = jax.jit(fr)(jnp.asarray(rc.z), prob.data("frozen"))
    out["loss_frozen_model_at_coupled_optimum"] = float(0.5 * jnp.sum(r * r))
    diffs = {}
    for k, e in enumerate(prob.experiments):
        cc = np.asarray(rc.aux["curves"][k]) - float(np.asarray(rc.aux["baseline"])[k])
        cf = np.asarray(aux["curves"][k]) - float(np.asarray(aux["baseline"])[k])
        diffs[e.name] = float(np.linalg.norm(cf - cc) / max(np.linalg.norm(cc), 1e-300))
    out["curve_rel_l2_difference"] = diffs
    return out


# ----------------------------------------------------------------------------------------------
# the result file
# ----------------------------------------------------------------------------------------------

def _atomic_h5(path, fill) -> None:
    import h5py

    path = Path(path)
    d = path.parent if str(path.parent) else Path(".")
    with atomic_path(path, ".h5") as tmp, h5py.File(tmp, "w") as f:
        fill(f)


def _jsonable(obj):
    from ..io import jsonable

    return jsonable(obj)


def write_fit_file(path, *, fc, prob, status, stage_reports, stage_results, running=(None, None), report=None,
                   uncertainty=None, header=None) -> None:
    """Write the fit result file (HDF5, atomically).  Layout::

        /            attrs: format="diffsph-fit", format_version, diffsph_version, created, status, mode,
                            fingerprint, config_toml (the fit config text), report (JSON, when finished)
        /result      names, theta, stderr, correlation (when finished)
        /stages/<s>  attrs: report (JSON), done; checkpoint: z, iterations, history, eval_history,
                     n_residual, n_jacobian, n_gradient, forward_evals, method, state__* (LM damping)
        /experiments/<name>  time_s (data clock), intensity, [sigma], model (fitted curve, data units, when
                     finished), grid_time_s + grid_intensity (raw model curve on the record grid);
                     attrs: scene, curve, t_reflection_s, t_start_s
    """
    from .. import __version__

    stage_now, info = running

    def fill(f):
        f.attrs["format"] = FIT_FORMAT
        f.attrs["format_version"] = FIT_FORMAT_VERSION
        f.attrs["diffsph_version"] = __version__
        f.attrs["created"] = (header or {}).get("created", "")
        f.attrs["status"] = status
        f.attrs["mode"] = fc.mode
        f.attrs["fingerprint"] = _fingerprint(fc)
        f.attrs["config_toml"] = fc.text
        f.attrs["config_json"] = json.dumps(_jsonable(fc.to_dict()))
        if report is not None:
            f.attrs["report"] = json.dumps(_jsonable(report))
        st = f.create_group("stages")
        for name, rep in stage_reports.items():
            g = st.create_group(name)
            g.attrs["report"] = json.dumps(_jsonable(rep))
            g.attrs["done"] = bool(rep.get("done", False))
            _put_checkpoint(g.create_group("checkpoint"), stage_results[name])
        if stage_now is not None and info is not None and stage_now not in stage_reports:
            g = st.create_group(stage_now)
            g.attrs["report"] = json.dumps({"wall_s": 0.0})
            g.attrs["done"] = False
            c = g.create_group("checkpoint")
            c["z"] = np.asarray(info.z, float)
            c["iterations"] = int(info.iteration)
            c["forward_evals"] = int(info.forward_evals)
            c["method"] = str(info.method)
            if "lambda" in info.extra:
                c["state__lambda"] = float(info.extra["lambda"])
        if uncertainty is not None or report is not None:
            r = f.create_group("result")
            names = list(prob.space.names)
            r["names"] = np.asarray(names, dtype="S")
            final = stage_results[list(stage_results)[-1]]
            r["theta"] = np.asarray(final.theta, float)
            if uncertainty is not None:
                r["stderr"] = np.asarray(uncertainty.stderr, float)
                r["correlation"] = np.asarray(uncertainty.corr, float)
                r["cov"] = np.asarray(uncertainty.cov, float)
        ex = f.create_group("experiments")
        final = stage_results[list(stage_results)[-1]] if stage_results else None
        for k, e in enumerate(prob.experiments):
            g = ex.create_group(e.name)
            g.attrs["scene"] = e.cfg["scene"]["name"]
            g.attrs["curve"] = e.curve.source
            g["time_s"] = e.curve.t
            g["intensity"] = e.curve.y
            if e.curve.sigma is not None:
                g["sigma"] = e.curve.sigma
            if e.history is not None:
                g.attrs["t_reflection_s"] = float(e.history.t_reflection)
                g.attrs["t_start_s"] = float(e.t0)
            if final is not None and final.aux is not None and "curves" in final.aux:
                g["model"] = np.asarray(final.aux["curves"][k], float)

    _atomic_h5(path, fill)


def _put_checkpoint(g, res) -> None:
    g["z"] = np.asarray(res.z, float)
    g["iterations"] = int(res.iterations)
    g["history"] = np.asarray(res.history, float)
    g["eval_history"] = np.asarray(res.eval_history, np.int64)
    for k in ("n_residual", "n_jacobian", "n_gradient", "forward_evals"):
        g[k] = int(getattr(res, k))
    g["method"] = res.method
    for k, v in (res.state or {}).items():
        g[f"state__{k}"] = np.asarray(v, float)


def read_fit_file(path) -> dict:
    """Read a fit result file: ``{status, mode, fingerprint, report, stages: {name: {done, report,
    checkpoint}}, experiments: {...}}``; :class:`DiffsphError` if it is not one."""
    import h5py

    p = Path(path)
    if not p.is_file():
        raise DiffsphError(f"{path}: no such file")
    try:
        f = h5py.File(p, "r")
    except OSError as e:
        raise DiffsphError(f"{path}: not an HDF5 file ({e})") from None
    with f:
        if f.attrs.get("format") != FIT_FORMAT:
            raise DiffsphError(f"{path}: not a diffsph fit file (format {f.attrs.get('format')!r})")
        out = dict(status=str(f.attrs["status"]), mode=str(f.attrs["mode"]), fingerprint=str(f.attrs["fingerprint"]),
                   config_toml=str(f.attrs["config_toml"]),
                   report=json.loads(f.attrs["report"]) if "report" in f.attrs else None, stages={}, experiments={})
        for name, g in f.get("stages", {}).items():
            c = g["checkpoint"]
            ck = {}
            for k, v in c.items():
                a = v[()]
                if k.startswith("state__"):
                    ck.setdefault("state", {})[k[len("state__"):]] = float(a) if np.ndim(a) == 0 else np.asarray(a)
                elif isinstance(a, bytes):
                    ck[k] = a.decode()
                elif np.ndim(a) == 0:
                    ck[k] = a.item()
                else:
                    ck[k] = np.asarray(a)
            ck.setdefault("state", {})
            out["stages"][name] = dict(done=bool(g.attrs["done"]), report=json.loads(g.attrs["report"]), checkpoint=ck)
        for name, g in f.get("experiments", {}).items():
            out["experiments"][name] = {k: np.asarray(v) for k, v in g.items()} | dict(g.attrs)
        if "result" in f:
            out["result"] = {k: np.asarray(v) for k, v in f["result"].items()}
    return out
