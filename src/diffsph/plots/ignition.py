"""The ignition figure of ``diffsph ignition`` (the paper's Figs. 4 and 5 in one): an inert run's
maximum gas and particle temperatures (top), its maximum relative velocity (middle) and maximum relative
temperature (bottom) against time on the rupture clock (the paper's Fig. 4 clock), with the three
ignition-temperature estimates of :func:`diffsph.host.ignition.estimate` marked: the second
relative-velocity peak, the fourth rise of the maximum gas temperature, and the observed ignition
time when one is given (placed after the incident shock's reflection at the end wall, which is marked
too). The figure is written atomically (:func:`diffsph.base.atomic.atomic_path`)."""
from __future__ import annotations

import numpy as np

from ..base.atomic import atomic_path
from . import pyplot

__all__ = ["plot_ignition"]

_MARKS = (("from_slip_peak", "t", "tab:blue", "--", "second slip peak"),
          ("from_steps", "t_mid", "tab:orange", "-.", "fourth max T_g step"),
          ("from_observation", "t_abs_s", "r", ":", "observed ignition time"))


def plot_ignition(records, est: dict, path, title: str = "") -> str:
    """Draw the figure for the records of an inert run and their estimate ``est``; returns ``path``."""
    plt = pyplot()
    t = np.asarray(records["t"], float) * 1e3
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 8.5), sharex=True)
    a0, a1, a2 = axes
    a0.plot(t, records["max_Tg"], "k-", lw=1.0, label="max T_g")
    a0.plot(t, records["max_Td"], "g-", lw=1.2, label="max T_d")
    a1.plot(t, records["max_dv"], "k-", lw=1.0, label="max |v_g - v_d|")
    if "max_dT" in records:
        a2.plot(t, records["max_dT"], "k-", lw=1.0, label="max |T_g - T_d|")
    for pk in est.get("slip_peaks", []):
        a1.plot(pk["t"] * 1e3, pk["dv_m_s"], "o", mfc="none", mec="tab:blue", ms=6)
    if est.get("t_reflection_s") is not None:
        for ax in axes:
            ax.axvline(est["t_reflection_s"] * 1e3, color="0.6", lw=0.8)
        a0.annotate("reflection at the end wall", (est["t_reflection_s"] * 1e3, a0.get_ylim()[0]), fontsize=7,
                    color="0.4", rotation=90, va="bottom", ha="right")
    for key, tkey, color, ls, label in _MARKS:
        e = est.get(key)
        if not e:
            continue
        tm = e[tkey] * 1e3
        for ax in axes:
            ax.axvline(tm, color=color, ls=ls, lw=1.2)
        a0.plot(tm, e["T_ign_K"], "o", color=color, ms=6, label=f"{label}: T_d = {e['T_ign_K']:.0f} K")
    if est.get("particle_above_gas_s") is not None:
        ta = est["particle_above_gas_s"] * 1e3
        a0.plot(ta, np.interp(ta, t, records["max_Td"]), "s", mfc="none", mec="g", ms=7,
                label=f"max T_d above max T_g from {ta:.1f} ms")
    a0.set_ylabel("T [K]")
    a1.set_ylabel("relative velocity [m/s]")
    a2.set_ylabel("relative temperature [K]")
    a2.set_xlabel("t after membrane rupture [ms]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=7)
    a0.set_title(title or "inert run: ignition-temperature estimates")
    fig.tight_layout()
    with atomic_path(path, ".png") as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return str(path)
