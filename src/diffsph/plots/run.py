"""Figures from a run file (the dict that :func:`diffsph.io.runfile.read_result` returns), as PNG, PDF
or SVG (:data:`FORMATS`; the file suffix picks it).

- ``sensors``: pressure against time, one panel per sensor (like Fig. 3 of the paper), with the ideal
  shock-tube p2 and p5 (:func:`diffsph.exact.shocktube.ideal_shock_tube`, the summary's ``ideal``) as
  dashed lines on the driven-section sensors;
- ``xt``: x-t diagram, shock (black dots) and contact (red) trajectories, sensors as horizontal
  lines labelled outside the axes (labels of close sensors spread apart) with their simulated shock
  arrivals (like Fig. 2);
- ``profiles``: rho, v, p, T against x at the last snapshot (or the one nearest ``--time``), the exact
  Riemann solution overlaid for ``riemann`` scenes (dimensionless: the fourth panel is p/rho, which is
  R T in any units, not a temperature), particle velocity/temperature overlaid when a cloud is present;
- two-phase runs: ``temperatures.png`` (max gas and particle temperature, Fig. 4), ``relative.png``
  (max relative velocity and temperature, Fig. 5), ``burn.png`` (scaled burn intensity, Figs. 6-7,
  and the scaled particle mass, Fig. 8) for whichever of those records exist.

Each figure function takes ``(data, path)`` and returns the path, or None when the file lacks its
data; :data:`FIGURES` lists them in order.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from . import pyplot

from ..exact.riemann import sample

#: the figure formats every plot command writes (``--format``)
FORMATS = ("png", "pdf", "svg")


def _is_tube(data) -> bool:
    return data.get("kind") in ("tube",) or data["config"].get("scene", {}).get("kind") == "tube"


def _time_axis(data, t):
    """Milliseconds for the (SI) tube scenes, the raw time otherwise."""
    if _is_tube(data):
        return np.asarray(t) * 1e3, "t [ms]"
    return np.asarray(t), "t"


def _pressure_axis(data, p):
    if _is_tube(data):
        return np.asarray(p) * 1e-6, "p [MPa]"
    return np.asarray(p), "p"


def _title(data, what):
    return f"{data.get('scene') or 'run'}: {what}"


def _save(fig, path):
    fig.savefig(path, dpi=110)
    pyplot().close(fig)
    return path


def _ignition_time(data):
    """First record time at which the maximum particle temperature reaches burn.T_ign (None if never)."""
    rec = data["records"]
    cloud = data["config"].get("cloud", {})
    if "max_Td" not in rec or not cloud.get("enabled"):
        return None
    T_ign = data["config"].get("burn", {}).get("T_ign")
    if T_ign is None:
        return None
    hit = np.nonzero(np.asarray(rec["max_Td"]) >= T_ign)[0]
    return float(rec["t"][hit[0]]) if len(hit) else None


def _mark_ignition(ax, data, t_scale):
    ti = _ignition_time(data)
    if ti is not None:
        ax.axvline(ti * t_scale, color="r", ls=":", lw=1.2, label="max T_d reaches T_ign")


# --------------------------------------------------------------------------------------------- figures


def plot_sensors(data, path):
    names = data["sensors"]["names"]
    rec = data["records"]
    if not names or "p_sensors" not in rec:
        return None
    plt = pyplot()
    n = len(names)
    ncols = 2 if n > 4 else 1
    nrows = -(-n // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(6.0 * ncols, 1.9 * nrows + 0.8), sharex=True, squeeze=False)
    t, tl = _time_axis(data, rec["t"])
    pos = data["sensors"]["positions"]
    ideal = (data.get("summary") or {}).get("ideal") or {}
    dom = data["config"].get("domain", {})
    xm, xw = dom.get("x_membrane"), dom.get("x_max")
    driven = [k for k in range(n) if _is_tube(data) and xm is not None and xw is not None and xm < pos[k] <= xw]
    for j, name in enumerate(names):
        ax = axes[j % nrows, j // nrows]
        p, pl = _pressure_axis(data, rec["p_sensors"][:, j])
        ax.plot(t, p, color="r", lw=1.0, label="SPH")
        if j in driven:
            for key, ls, lab in (("p2_Pa", "--", "ideal p2"), ("p5_Pa", ":", "ideal p5")):
                if ideal.get(key) is not None:
                    ax.axhline(_pressure_axis(data, ideal[key])[0], color="k", ls=ls, lw=0.8, label=lab)
            if j == driven[0]:
                ax.legend(fontsize=7, loc="center right")
        ax.set_ylabel(pl)
        ax.text(0.02, 0.85, f"{name} (x = {pos[j]:.3g} m)" if _is_tube(data) else f"{name} (x = {pos[j]:.3g})",
                transform=ax.transAxes, fontsize=9, va="top")
        ax.grid(alpha=0.3)
    for k in range(n, nrows * ncols):
        axes[k % nrows, k // nrows].set_visible(False)
    for c in range(ncols):
        axes[nrows - 1, c].set_xlabel(tl)
        axes[nrows - 1, c].xaxis.set_tick_params(labelbottom=True)
    fig.suptitle(_title(data, "sensor pressure histories"))
    fig.tight_layout()
    return _save(fig, path)


def plot_xt(data, path):
    rec = data["records"]
    if "shock_x" not in rec and "contact_x" not in rec:
        return None
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    t, tl = _time_axis(data, rec["t"])
    scale = t[-1] / rec["t"][-1] if len(t) and rec["t"][-1] else 1.0
    dom = data["config"].get("domain", {})
    for x in (dom.get("x_min"), dom.get("x_max")):
        if x is not None:
            ax.axhline(x, color="0.3", lw=1.5)
    lab_y = []  # (y, text, colour) of the labels written outside the axes, right of it
    if dom.get("x_membrane") is not None:
        ax.axhline(dom["x_membrane"], color="0.6", lw=0.8, ls="--")
        lab_y.append((dom["x_membrane"], "membrane", "0.4"))
    for name, x in zip(data["sensors"]["names"], data["sensors"]["positions"]):
        ax.axhline(x, color="tab:green", lw=0.6, alpha=0.6)
        lab_y.append((x, name, "tab:green"))
    if "shock_x" in rec:
        ax.plot(t, rec["shock_x"], "k.", ms=2.0, label="shock (steepest pressure jump)")
    if "contact_x" in rec:
        ax.plot(t, rec["contact_x"], "r-", lw=1.5, label="contact surface")
    arr = (data.get("summary") or {}).get("arrivals_s") or {}
    idx = {n: i for i, n in enumerate(data["sensors"]["names"])}
    pts = [(ta, data["sensors"]["positions"][idx[n]]) for n, ta in arr.items() if ta is not None and n in idx]
    if pts:
        ta, xa = zip(*pts)
        ax.plot(np.asarray(ta) * scale, xa, "o", mfc="none", mec="tab:green", ms=7, label="shock arrival at sensor")
    ax.set_xlabel(tl)
    ax.set_ylabel("x [m]" if _is_tube(data) else "x")
    ax.set_xlim(t[0], t[-1])
    lo = min([dom.get("x_min", 0.0)] + [y for y, _, _ in lab_y])
    hi = max([dom.get("x_max", 1.0)] + [y for y, _, _ in lab_y])
    pad = 0.02 * (hi - lo or 1.0)
    ax.set_ylim(lo - pad, hi + pad)
    _side_labels(ax, lab_y, lo - pad, hi + pad)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(_title(data, "x-t diagram"))
    fig.tight_layout()
    return _save(fig, path)


def _spread(ys, gap):
    """Positions as close to ``ys`` (sorted) as possible with at least ``gap`` between neighbours."""
    out = list(ys)
    for k in range(1, len(out)):
        out[k] = max(out[k], out[k - 1] + gap)
    if out:
        out[-1] = min(out[-1], max(1.0, ys[-1]))  # pushed past the top: push the stack back down
    for k in range(len(out) - 2, -1, -1):
        out[k] = min(out[k], out[k + 1] - gap)
    return out


def _side_labels(ax, labels, y0, y1, gap=0.045):
    """Labels at their heights (data y) just right of the axes, spread to ``gap`` (axes fraction) so that
    close lines (S6, S7, S8 of the tube) keep readable labels, each joined to its line by a tick."""
    if not labels:
        return
    labels = sorted(labels, key=lambda q: q[0])
    frac = [(y - y0) / (y1 - y0) for y, _, _ in labels]
    pos = _spread(frac, gap)
    for (y, text, col), f, q in zip(labels, frac, pos):
        ax.annotate(text, xy=(1.0, f), xycoords="axes fraction", xytext=(1.03, q), textcoords="axes fraction",
                    fontsize=8, color=col, va="center", ha="left", annotation_clip=False,
                    arrowprops=dict(arrowstyle="-", color=col, lw=0.5, shrinkA=0, shrinkB=0))


def _exact_riemann(data, t, x):
    c = data["config"]
    L, R, g = c["left"], c["right"], c["gas"]
    rho, u, p = sample(x, t, c["domain"]["x_membrane"], (L["rho"], L["u"], L["p"]), (R["rho"], R["u"], R["p"]),
                       g["gamma"])
    with np.errstate(divide="ignore", invalid="ignore"):
        T = np.where(rho > 0, p / (np.where(rho > 0, rho, 1.0) * g["R"]), np.nan)
    return dict(rho=rho, v=u, p=p, T=T)


def plot_profiles(data, path, index: int | None = None):
    s = data["snapshots"]
    if not all(k in s for k in ("x", "rho", "v", "p", "T")):
        return None
    plt = pyplot()
    i = len(s["t"]) - 1 if index is None else index
    t = float(s["t"][i])
    x = s["x"][i]
    tube = _is_tube(data)
    labels = {"rho": "rho [kg/m^3]", "v": "v [m/s]", "p": "p [MPa]", "T": "T [K]"} if tube else \
        {"rho": "rho", "v": "v", "p": "p", "T": "p / rho  (= R T)"}
    # a dimensionless scene has no temperature: its T = p/(rho R) divides by R = 287 J/(kg K) of air;
    # p/rho is the quantity in any units
    exact = None
    if data.get("kind") == "riemann" and t > 0:
        dom = data["config"]["domain"]
        xe = np.linspace(dom["x_min"], dom["x_max"], 2000)
        exact = (xe, _exact_riemann(data, t, xe))
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True)
    for ax, k in zip(axes.ravel(), ("rho", "v", "p", "T")):
        if exact is not None:
            ye = exact[1][k] if k != "T" else exact[1]["p"] / exact[1]["rho"]
            ax.plot(exact[0], ye, "k-", lw=1.0, label="exact Riemann")
        scale = 1e-6 if (tube and k == "p") else 1.0
        y = s[k][i] * scale if (tube or k != "T") else s["p"][i] / s["rho"][i]
        ax.plot(x, y, ".", color="tab:blue", ms=2.5, label="SPH gas")
        dk = {"v": "dust_v", "T": "dust_T"}.get(k)
        if dk and dk in s and "dust_x" in s and (tube or k != "T"):
            ax.plot(s["dust_x"][i], s[dk][i], ".", color="tab:green", ms=2.5, label="particles")
        ax.set_ylabel(labels[k])
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("x [m]" if tube else "x")
    axes[0, 0].legend(fontsize=8, loc="best")
    tt = f"t = {t * 1e3:.4g} ms" if tube else f"t = {t:.4g}"
    fig.suptitle(_title(data, f"profiles at {tt}"))
    fig.tight_layout()
    return _save(fig, path)


def plot_temperatures(data, path):
    rec = data["records"]
    if "max_Td" not in rec or "max_Tg" not in rec:
        return None
    plt = pyplot()
    t, tl = _time_axis(data, rec["t"])
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    ax.plot(t, rec["max_Tg"], "k-", lw=1.2, label="max gas temperature")
    ax.plot(t, rec["max_Td"], "-", color="tab:green", lw=1.2, label="max particle temperature")
    T_ign = data["config"].get("burn", {}).get("T_ign")
    if T_ign is not None and data["config"].get("cloud", {}).get("enabled"):
        ax.axhline(T_ign, color="0.5", ls="--", lw=0.8, label=f"T_ign = {T_ign:.4g} K")
    _mark_ignition(ax, data, t[-1] / rec["t"][-1] if rec["t"][-1] else 1.0)
    ax.set_xlabel(tl)
    ax.set_ylabel("T [K]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(_title(data, "maximum temperatures"))
    fig.tight_layout()
    return _save(fig, path)


def plot_relative(data, path):
    rec = data["records"]
    keys = [k for k in ("max_dv", "max_dT") if k in rec]
    if not keys:
        return None
    plt = pyplot()
    t, tl = _time_axis(data, rec["t"])
    fig, axes = plt.subplots(len(keys), 1, figsize=(7.5, 3.0 * len(keys) + 0.6), sharex=True, squeeze=False)
    lab = {"max_dv": "max |v_g - v_d| [m/s]", "max_dT": "max |T_g - T_d| [K]"}
    for ax, k in zip(axes[:, 0], keys):
        ax.plot(t, rec[k], "k-", lw=1.1)
        _mark_ignition(ax, data, t[-1] / rec["t"][-1] if rec["t"][-1] else 1.0)
        ax.set_ylabel(lab[k])
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel(tl)
    fig.suptitle(_title(data, "maximum relative velocity and temperature"))
    fig.tight_layout()
    return _save(fig, path)


def _scaled(a):
    a = np.asarray(a, dtype=float)
    m = np.nanmax(np.abs(a)) if a.size else 0.0
    return a / m if m > 0 else a


def plot_burn(data, path):
    rec = data["records"]
    curves = [k for k in ("burn_rate", "burn_rate_rad") if k in rec]
    mass = "dust_mass" in rec and curves
    if not curves:
        return None
    plt = pyplot()
    t, tl = _time_axis(data, rec["t"])
    n = 2 if mass else 1
    fig, axes = plt.subplots(n, 1, figsize=(7.5, 3.2 * n + 0.6), sharex=True, squeeze=False)
    ax = axes[0, 0]
    lab = {"burn_rate": "burn rate", "burn_rate_rad": "burn rate x T_d^4 (radiation-weighted)"}
    for k, c in zip(curves, ("tab:green", "tab:red")):
        ax.plot(t, _scaled(rec[k]), "-", color=c, lw=1.2, label=lab[k])
    ax.set_ylabel("scaled intensity")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    if mass:
        ax = axes[1, 0]
        m = np.asarray(rec["dust_mass"], dtype=float)
        ax.plot(t, m / m[0] if m[0] else m, "k-", lw=1.2)
        ax.set_ylabel("particle mass / initial")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel(tl)
    fig.suptitle(_title(data, "burning"))
    fig.tight_layout()
    return _save(fig, path)


FIGURES = {
    "sensors": plot_sensors,
    "xt": plot_xt,
    "profiles": plot_profiles,
    "temperatures": plot_temperatures,
    "relative": plot_relative,
    "burn": plot_burn,
}


def plot_all(data: dict, outdir, fmt: str = "png", snapshot: int | None = None) -> list[Path]:
    """Write every figure the file has data for into ``outdir`` (created) as ``fmt`` (:data:`FORMATS`);
    ``snapshot``: the profiles' snapshot index (default the last). Returns the paths."""
    if fmt not in FORMATS:
        raise ValueError(f"figure format {fmt!r} is not one of {', '.join(FORMATS)}")
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, fn in FIGURES.items():
        kw = {"index": snapshot} if name == "profiles" else {}
        p = fn(data, outdir / f"{name}.{fmt}", **kw)
        if p is not None:
            written.append(Path(p))
    return written
