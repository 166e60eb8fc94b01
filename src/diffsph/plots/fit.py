r"""The figure of a fit file (``diffsph plot FIT.h5``): what was fitted, how well, and to what values.

For each experiment (one column each, a joint fit has several) two panels sharing the time axis:

- the data with error bars (``sigma`` when the curve has it), the fitted model curve and the model at
  the start values (both with their scale and background fitted in closed form);
- the residuals normalised by sigma, :math:`(y_i - m_i)/\sigma_i` (dimensionless; +-1 and +-2 drawn),
  or, for a curve without sigma, divided by their root mean square :math:`s` (then marked so);

and one panel with the parameter box: each fitted value with its unit (:data:`diffsph.burn.rates.PARAM_UNITS`),
its Gauss-Newton standard error and relative error, the profile-likelihood interval where the fit has one,
the loss, the reduced :math:`\chi^2` and the identifiability warnings of the report.
"""
from __future__ import annotations

import math

import numpy as np

from ..burn.rates import PARAM_UNITS
from ..fit.data import synthetic_truth
from . import pyplot

__all__ = ["plot_fit", "param_unit", "param_lines"]


def param_unit(name: str) -> str:
    """The unit of a fitted parameter name (``T_ign[1]`` -> K)."""
    return PARAM_UNITS.get(name.split("[")[0], "")


def param_lines(report: dict) -> list[str]:
    """One line per parameter: ``c2 = 1.23e-05 s +- 2.1e-07 (1.7 %)  [profile 1-sigma: lo, hi]``."""
    lines = []
    prof = report.get("profile") or {}
    for n, v in report["params"].items():
        u = param_unit(n)
        e = (report.get("stderr") or {}).get(n)
        txt = f"{n} = {v:.5g} {u}".rstrip()
        if e is not None:
            txt += f" +- {e:.2g}" + (f" ({abs(e / v):.1%})" if v else "")
        pr = prof.get(n)
        if pr:
            f = lambda q: "open" if q is None else f"{q:.4g}"  # noqa: E731
            txt += f"\n    profile 1-sigma [{f(pr.get('lower'))}, {f(pr.get('upper'))}] {u}".rstrip()
        lines.append(txt)
    return lines


def _time_label(fit: dict) -> str:
    ref = ((fit.get("config") or {}).get("fit") or {}).get("time_reference", "reflection")
    return "t after the shock reflection [ms]" if ref == "reflection" else "t after the membrane rupture [ms]"


def plot_fit(fit: dict, path, title: str = "") -> str:
    """Write the figure of a fit (``fit``: :func:`diffsph.fit.fitfile.read_fit_file`'s dict) to ``path``
    (the suffix picks PNG, PDF or SVG); returns the path."""
    plt = pyplot()
    rep = fit.get("report") or {}
    exps = fit["experiments"]
    names = list(exps)
    n = max(1, len(names))
    fig = plt.figure(figsize=(4.6 * n + 3.6, 5.8))
    gs = fig.add_gridspec(2, n + 1, height_ratios=[2.2, 1.0], width_ratios=[1.0] * n + [0.85])
    for k, name in enumerate(names):
        e = exps[name]
        t = np.asarray(e["time_s"]) * 1e3
        y = np.asarray(e["intensity"])
        sig = np.asarray(e["sigma"]) if "sigma" in e else None
        ax = fig.add_subplot(gs[0, k])
        axr = fig.add_subplot(gs[1, k], sharex=ax)
        if sig is not None:
            ax.errorbar(t, y, yerr=sig, fmt=".", ms=3, color="k", ecolor="0.6", elinewidth=0.7, label="data +- sigma")
        else:
            ax.plot(t, y, ".", ms=3, color="k", label="data")
        if "start_model" in e:
            ax.plot(t, np.asarray(e["start_model"]), "--", color="tab:blue", lw=1.1,
                    label=f"start ({e.get('start_stage', '')})".replace(" ()", ""))
        if "model" in e:
            m = np.asarray(e["model"])
            ax.plot(t, m, "-", color="tab:red", lw=1.4, label=f"fit ({fit.get('mode', '')})")
            r = y - m
            if sig is not None:
                z, lab = r / sig, "(data - fit) / sigma [1]"
            else:
                s = float(np.sqrt(np.mean(r * r))) or 1.0
                z, lab = r / s, "(data - fit) / rms [1] (no sigma)"
            axr.axhspan(-1, 1, color="0.9")
            axr.axhline(0, color="k", lw=0.6)
            for q in (-2, 2):
                axr.axhline(q, color="0.6", lw=0.6, ls=":")
            axr.plot(t, z, ".", ms=3, color="tab:red")
            axr.set_ylabel(lab)
        else:
            axr.text(0.5, 0.5, f"no fitted curve (status {fit.get('status')})", transform=axr.transAxes,
                     ha="center", va="center")
            axr.set_ylabel("(data - fit) / sigma [1]")
        ax.set_ylabel("intensity [camera units]")
        ax.set_title(f"{name} ({e.get('scene', '')})", fontsize=10)
        ax.legend(fontsize=7, loc="best")
        ax.grid(alpha=0.3)
        axr.grid(alpha=0.3)
        axr.set_xlabel(_time_label(fit))
        ax.tick_params(labelbottom=False)
    box = fig.add_subplot(gs[:, n])
    box.set_axis_off()
    lines = [f"{rep.get('burn_model', '')} burn model, {fit.get('mode', '')} mode"]
    if rep:
        lines += param_lines(rep)
        lines.append("")
        lines.append(f"loss {rep.get('loss', math.nan):.5g}")
        if rep.get("reduced_chi2") is not None:
            lines.append(f"reduced chi^2 {rep['reduced_chi2']:.3g} ({rep.get('dof', '?')} dof)")
        lines.append(f"{rep.get('reason', '')}, {rep.get('iterations', '?')} iterations")
        for i in rep.get("issues", []):
            lines.append(f"! {i['kind']}: {', '.join(i.get('params', []))}")
        if rep.get("final_stage") == "frozen":
            lines.append("! frozen mode: the burn's feedback on")
            lines.append("  the flow is neglected (a bias the")
            lines.append("  intervals do not include)")
    for name in names:
        truth = synthetic_truth(exps[name].get("curve", ""))
        if truth:
            lines.append("")
            lines.append(f"SYNTHETIC data ({name}), made with")
            lines += [f"  {k} = {v:.5g} {param_unit(k)}".rstrip() for k, v in truth.items()]
    if not rep:
        lines.append(f"(unfinished: status {fit.get('status')})")
    box.text(0.0, 1.0, "\n".join(lines), va="top", ha="left", family="monospace", fontsize=7.5,
             transform=box.transAxes, wrap=True)
    fig.suptitle(title or "fit to SYNTHETIC data" if _synthetic(fit) else (title or "fit"), fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def _synthetic(fit) -> bool:
    return any("synthetic" in str(e.get("curve", "")).lower() for e in fit["experiments"].values())
