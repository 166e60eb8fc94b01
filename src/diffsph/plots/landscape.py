r"""The loss-landscape figure of ``diffsph grid`` and ``diffsph plot G.h5``: the loss along one axis, or
log10 of the loss over the first two axes (minimised over the others), the axes labelled with the
parameters' units (:data:`diffsph.burn.rates.PARAM_UNITS`).

Optional overlays on a two-axis landscape:

- ``fit``: a fit's optimum and its Gauss--Newton 1- and 2-sigma ellipses, :math:`\Delta\chi^2 = 2.30`
  and :math:`6.18` for two parameters, :math:`(\theta - \hat\theta)^T C^{-1} (\theta - \hat\theta) = \Delta\chi^2`
  with :math:`C` the fit's covariance restricted to the two axes; on a log axis the ellipse is drawn in
  :math:`\ln\theta` (:math:`C_{\ln} = J C J`, :math:`J = \mathrm{diag}(1/\theta)` for the log axes);
- ``truth``: the parameters the synthetic data were made with (a marker; the data are SYNTHETIC);
- when the data carry sigma (the loss is :math:`\chi^2/2`), the contours loss - min = 1.15 and 3.09,
  the same two confidence levels read off the landscape itself.
"""
from __future__ import annotations

import math

import numpy as np

from ..burn.rates import PARAM_UNITS
from ..fit.grid import GridResult
from . import pyplot

__all__ = ["plot_landscape", "axis_label", "ellipse", "DCHI2_2D"]

#: Delta chi^2 of the 68.3 % and 95.4 % regions of two parameters
DCHI2_2D = (2.30, 6.18)


def axis_label(name: str) -> str:
    """``c2 [s]``, ``T_ign[1] [K]``: a grid axis with its unit."""
    u = PARAM_UNITS.get(name.split("[")[0])
    return f"{name} [{u}]" if u else name


def ellipse(fit, xname, yname, logx, logy, k):
    """(x, y) of the ellipse (x - c)^T C^-1 (x - c) = k of a fit's ``{names, params, cov}`` in the plane of
    two of its parameters (in ln theta on a log axis; module docstring); None if they are not both fitted."""
    names = list(fit["names"])
    if xname not in names or yname not in names:
        return None
    i, j = names.index(xname), names.index(yname)
    C = np.asarray(fit["cov"], float)[np.ix_([i, j], [i, j])]
    c = np.array([fit["params"][xname], fit["params"][yname]], float)
    J = np.diag([1.0 / c[0] if logx else 1.0, 1.0 / c[1] if logy else 1.0])
    Cl = J @ C @ J
    w, V = np.linalg.eigh(Cl)
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        return None
    t = np.linspace(0, 2 * np.pi, 200)
    e = (V @ (np.sqrt(w)[:, None] * np.stack([np.cos(t), np.sin(t)]))) * math.sqrt(k)
    x = c[0] * np.exp(e[0]) if logx else c[0] + e[0]
    y = c[1] * np.exp(e[1]) if logy else c[1] + e[1]
    return x, y


def plot_landscape(result, path, title: str = "", fit: dict | None = None, truth: dict | None = None,
                   sigma_known: bool | None = None) -> str:
    """The landscape (``result``: a GridResult or the dict of :func:`read_grid_file`) written to ``path``
    (PNG/PDF/SVG by suffix). ``fit``: ``{names, params, cov}`` of a fit (e.g. from a fit file);
    ``truth``: ``{name: value}``; ``sigma_known``: draw the loss - min contours (default: whether the
    grid file's experiments carry sigma)."""
    plt = pyplot()

    if isinstance(result, GridResult):
        order = [a.name for a in result.axes]
        vals = {a.name: a.values for a in result.axes}
        logs = {a.name: a.log for a in result.axes}
        L, mode = result.loss, result.mode
    else:
        order, vals, logs, L, mode = result["axis_order"], result["axes"], result["log"], result["loss"], result["mode"]
        if sigma_known is None:
            sigma_known = all("sigma" in e for e in result.get("experiments", {}).values()) and bool(
                result.get("experiments"))
    fig, ax = plt.subplots(figsize=(7.0, 5.0), dpi=110)
    if len(order) == 1:
        x = vals[order[0]]
        ax.plot(x, L, "o-", ms=3)
        ax.set_xlabel(axis_label(order[0]))
        ax.set_ylabel("loss [1]")
        ax.set_yscale("log")
        if logs[order[0]]:
            ax.set_xscale("log")
        i = int(np.nanargmin(L))
        ax.axvline(x[i], color="k", lw=0.8, ls=":", label="grid minimum")
        if truth and order[0] in truth:
            ax.axvline(truth[order[0]], color="m", lw=1.0, ls="--", label="synthetic truth")
        if fit and order[0] in fit.get("params", {}):
            ax.axvline(fit["params"][order[0]], color="r", lw=1.0, label="fit")
        ax.legend(fontsize=8)
    else:
        Z = L
        if L.ndim > 2:
            Z = np.nanmin(L.reshape(L.shape[0], L.shape[1], -1), axis=2)
        x, y = vals[order[0]], vals[order[1]]
        lz = np.log10(np.where(np.isfinite(Z) & (Z > 0), Z, np.nan))
        pc = ax.pcolormesh(x, y, lz.T, shading="nearest", cmap="viridis")
        ax.contour(x, y, lz.T, levels=12, colors="w", linewidths=0.4, alpha=0.6)
        fig.colorbar(pc, ax=ax, label="log10 loss" + (" (min over other axes)" if L.ndim > 2 else ""))
        if sigma_known:
            ax.contour(x, y, (Z - np.nanmin(Z)).T, levels=[d / 2 for d in DCHI2_2D], colors=["w", "w"],
                       linestyles=["-", "--"], linewidths=1.2)
            ax.plot([], [], "w-", label="loss - min = 1.15, 3.09 (1, 2 sigma)")
        i, j = np.unravel_index(int(np.nanargmin(Z)), Z.shape)
        ax.plot(x[i], y[j], "w*", ms=11, mec="k", label="grid minimum")
        if fit:
            for k, ls, lab in ((DCHI2_2D[0], "-", "fit 1 sigma"), (DCHI2_2D[1], "--", "fit 2 sigma")):
                el = ellipse(fit, order[0], order[1], logs[order[0]], logs[order[1]], k)
                if el is not None:
                    ax.plot(el[0], el[1], color="r", ls=ls, lw=1.2, label=lab)
            if order[0] in fit["params"] and order[1] in fit["params"]:
                ax.plot(fit["params"][order[0]], fit["params"][order[1]], "r+", ms=12, mew=2, label="fit")
        if truth and order[0] in truth and order[1] in truth:
            ax.plot(truth[order[0]], truth[order[1]], "mx", ms=11, mew=2.2, label="synthetic truth")
        ax.set_xlabel(axis_label(order[0]))
        ax.set_ylabel(axis_label(order[1]))
        if logs[order[0]]:
            ax.set_xscale("log")
        if logs[order[1]]:
            ax.set_yscale("log")
        ax.legend(fontsize=7, loc="best", framealpha=0.7)
    ax.set_title(title or f"loss landscape ({mode} mode)", fontsize=10, wrap=True)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return str(path)
