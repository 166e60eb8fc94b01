"""The report of a finished fit (the JSON of ``diffsph fit --json`` and the fit file): fitted values,
standard errors, correlation, identifiability issues, per-stage counts, per-experiment scale, baseline
and burn time at the cloud, profile intervals, and the frozen-vs-coupled difference."""
from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from ..burn.rates import R_MOL
from .experiment import burn_params
from .profile import profile_issues
from .uncertainty import COVERAGE_ONE, COVERAGE_TWO, measured_coverage, measured_inflation, widen_interval

__all__ = ["fit_report", "add_profile", "add_screen", "add_inflation", "compare_modes", "basin_issues"]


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


def fit_report(fc, prob, res, stage, unc, stage_reports, status, wall) -> dict:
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
        convergence=dict(res.convergence or {}, converged=bool(res.converged and status == "ok"), stage=stage),
        stages=stage_reports,
        n_points=prob.n_points,
        sigma_known=prob.sigma_known,
        burn_model=fc.fit["burn_model"],
    )
    if unc is not None:
        # the reported 1-sigma intervals: theta +- Gauss-Newton error, replaced by the profile-likelihood
        # interval where one is computed (add_profile)
        rep["intervals"] = {n: dict(lower=float(v - e), upper=float(v + e), kind="gauss-newton")
                            for n, v, e in zip(names, res.theta, unc.stderr)}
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
                 dt_s=e.mean_dt(), dt_mode=e.model.dt_mode, gas_particles=int(e.setup.meta["particles"]),
                 inert_wall_s=float(e.history.wall_s), inert_cached=bool(e.history.cached))
        if "scale" in aux:
            d["scale"] = float(np.asarray(aux["scale"])[k])
            d["baseline"] = float(np.asarray(aux["baseline"])[k])
        d.update(taus[k])
        exps[e.name] = d
    rep["experiments"] = exps
    return rep


def add_profile(report, prof) -> None:
    """Profile-likelihood intervals into the report (``profile``, ``stderr_profile``, issues; the
    reported ``intervals`` of those parameters become the profile ones)."""
    report["profile"] = {n: {k: v for k, v in d.items() if k != "points"} | {"points": [list(q) for q in d["points"]]}
                         for n, d in prof.items()}
    report["stderr_profile"] = {n: d["half_width"] for n, d in prof.items()}
    report.setdefault("issues", []).extend(profile_issues(prof, report["stderr"]))
    for n, d in prof.items():
        report.setdefault("intervals", {})[n] = dict(lower=d["lower"], upper=d["upper"], kind="profile likelihood")


def add_inflation(report, setting: str, factor: float, burn_model: str, stage: str,
                  model_error: str = "none") -> None:
    """Widen the reported 1-sigma ``intervals`` (Gauss-Newton or profile) about the fitted values by a factor:
    ``setting = "measured"`` the twin-ensemble factor of (``burn_model``, ``stage``)
    (:data:`diffsph.fit.uncertainty.COVERAGE_INFLATION`), ``"factor"`` the given ``factor``, ``"none"``
    nothing. The intervals as computed stay in ``intervals_statistical``; ``interval_inflation`` says which
    factor, from where, the coverage measured without a widening (:data:`~diffsph.fit.uncertainty.COVERAGE_MEASURED`,
    by ``model_error``, the config's ``model_error.method``), or that it was not measured. ``stderr`` is never
    changed (it is the Gauss-Newton error)."""
    if "intervals" not in report or setting == "none":
        return
    if setting == "factor":
        k, source = float(factor), "uncertainty.inflate_factor (set by the config)"
    else:
        m = measured_inflation(burn_model, stage)
        if m is None:
            cov = measured_coverage(burn_model, stage, model_error)
            if cov is not None:
                fr, n, src = cov
                report["interval_inflation"] = dict(factor=1.0, source=src, measured=True, message=(
                    f"the coverage of {stage}-mode {burn_model} intervals with model_error = {model_error} was "
                    f"measured on {n} converged twin records ({src}): truth inside 1 / 2 sigma on "
                    + ", ".join(f"{k} {a:.0%} / {b:.0%}" for k, (a, b) in fr.items())
                    + "; the intervals are as computed"
                    + (" (they over-cover: no widening applies)" if any(a > COVERAGE_ONE[1] for a, _ in fr.values())
                       else "")))
                return
            report["interval_inflation"] = dict(factor=1.0, source=None, measured=False, message=(
                f"the coverage of {stage}-mode {burn_model} intervals has not been measured on a twin ensemble: "
                "the intervals are as computed (statistical only)"))
            return
        k, source = m
    report["intervals_statistical"] = {n: dict(d) for n, d in report["intervals"].items()}
    for n, d in report["intervals"].items():
        lo, up = widen_interval(report["params"][n], d["lower"], d["upper"], k)
        report["intervals"][n] = dict(lower=lo, upper=up, kind=f"{d['kind']}, widened x{k:g}")
    report["interval_inflation"] = dict(factor=k, source=source, measured=setting == "measured", message=(
        f"widened x{k:g}" + (f" (the smallest widening that puts the truth of >= {COVERAGE_TWO:.0%} of the twin "
                             f"records of {source} inside 2 sigma)" if setting == "measured" else " (set by the config)")))


def add_screen(report, screen, factor) -> None:
    """The Gauss--Newton screen (:func:`diffsph.fit.profile.gn_screen`) into the report, with a
    ``gn_nonlinear`` issue for every parameter it flags."""
    report["profile_screen"] = screen
    for n, d in screen.items():
        if d["flagged"]:
            report.setdefault("issues", []).append(dict(
                kind="gn_nonlinear", params=[n],
                message=f"{n}: at the ends of its Gauss-Newton 1-sigma interval the loss rises "
                        f"{d['rho_lower']:.3g} / {d['rho_upper']:.3g} times the linear prediction (outside "
                        f"[{factor ** -2:.3g}, {factor ** 2:.3g}]): the Gauss-Newton error is not to be trusted; "
                        f"the profile-likelihood interval is computed"))


def compare_modes(prob, stage_results) -> dict:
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


def basin_issues(start_rep, report, dchi2) -> list:
    """``other_basin`` issues: basins of the start grid (:mod:`diffsph.fit.start`) other than the one nearest
    the fitted point whose grid loss is within ``dchi2`` of chi^2 (units of s^2; the residual variance when
    the curves carry no sigma) of the best grid point. Grid losses are coarse: a basin's own minimum lies
    at or below its grid value."""
    rows = start_rep.get("basins") or []
    if len(rows) < 2:
        return []
    s2 = float(report.get("reduced_chi2", 1.0)) if not report.get("sigma_known", True) else 1.0
    final = report["params"]

    def dist(row):
        d = 0.0
        for n, v in row["params"].items():
            f = final.get(n)
            if f is None or not (v > 0 and f > 0):
                continue
            ax = start_rep["axes"][n]
            span = math.log(ax["hi"] / ax["lo"]) if ax["log"] else ax["hi"] - ax["lo"]
            d += ((math.log(v / f) if ax["log"] else v - f) / max(span, 1e-300)) ** 2
        return d

    home = min(range(len(rows)), key=lambda k: dist(rows[k]))
    best = rows[0]["loss"]
    out = []
    for k, row in enumerate(rows):
        gap = 2.0 * (row["loss"] - best) / s2
        if k != home and gap <= dchi2:
            where = ", ".join(f"{n}={v:.4g}" for n, v in row["params"].items())
            out.append(dict(kind="other_basin", params=list(row["params"]),
                            message=f"the start grid has another basin at {where} (grid loss {row['loss']:.6g}, "
                                    f"chi^2 {gap:+.3g} from the best grid point): the data admit it; refit from "
                                    f"there (params.NAME.init, or start.starts > 1) and compare the losses"))
    return out
