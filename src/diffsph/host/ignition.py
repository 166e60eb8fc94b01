"""Ignition-temperature estimates from an inert two-phase run (Omang et al. 2023, section 4.2).

The paper estimates the particle ignition temperature from an *inert* simulation:

(a) with an observed ignition time (the experiments time it from the incident shock's reflection at
    the end wall): T_ign is the maximum particle temperature max_Td at that time
    (:func:`temperature_at_time`; exp 6: T_ign = 718 K);
(s) the *second relative-velocity peak*: the observed ignition time "coincides with this second
    relative velocity peak" (sec. 4.2, Fig. 5a; the first peak is the incident shock's arrival at the
    cloud, the second the reflected shock's interaction with the contact surface), so max_Td at the
    time of that peak stands in for (a) where no observation is given (:func:`relative_velocity_peaks`,
    :func:`temperature_at_slip_peak`);
(b) the maximum gas temperature max_Tg(t) rises in steps (shock formation, reflection at the end
    wall, then the reflected shock's interactions with the contact surface); ignition was found "at
    the fourth step", and T_ign is the particle temperature within that step
    (:func:`gas_temperature_steps`, :func:`temperature_at_step`).

Clocks: record times ``t`` run from the membrane's rupture (the paper's Fig. 4 clock); every time is
also given after the incident shock's reflection at the end wall (the experiments' clock,
``*_after_reflection``).

Slip-peak detection: max_dv (the largest |v_g - v_d| of a parcel) is resampled on a uniform grid,
smoothed with a Gaussian of width ``slip_smooth_s`` (the detection only; values are read from the
unsmoothed curve) and its peaks are found by prominence (``scipy.signal.find_peaks``): a peak counts
when it stands ``slip_prominence_fraction`` of the largest slip, and at least ``slip_min_prominence``
m/s, above the higher of its two bases. Each peak carries the extent where the smoothed curve is above
half its prominence (``t_start``, ``t_end``), the unsmoothed maximum within it and its time (``t``,
``dv_m_s``). T_d at a peak is max_Td at that time, with its range over the extent.

Step detection: max_Tg is resampled on a uniform time grid, smoothed with a Gaussian of width
``smooth_s`` and differentiated; a step is a contiguous interval where the smoothed rise rate exceeds
``rate_fraction`` of its largest value; rises closer than ``merge_s`` are one step (a wave and its
immediate echoes, e.g. the reflection and the wall's start-up bump), and a step must raise the
(unsmoothed) curve by at least ``min_rise_K`` and ``min_rise_fraction`` of the curve's range. Each step carries its start, end and the time of its
steepest rise (``t_mid``), all absolute and relative to the reflection. The particle temperature
"within the step" is reported at ``t_mid`` with the range over [start, end].

Everything here reads only ``records`` (t, max_Tg, max_Td, max_dv, p_sensors) and the config: cheap,
host-side NumPy (and SciPy's peak finder).
"""
from __future__ import annotations

import numpy as np

from .measure import reflection_time as _reflection_time

#: defaults of the step detector (chosen on exp 6 at dx = 4 mm: see docs/two_phase.md)
SMOOTH_S = 20e-6
RATE_FRACTION = 0.02
MIN_RISE_K = 10.0
MIN_RISE_FRACTION = 0.03
MERGE_S = 0.25e-3
STEP = 4  # the paper's ignition step
#: defaults of the slip-peak detector
SLIP_SMOOTH_S = 10e-6
SLIP_PROMINENCE_FRACTION = 0.1
SLIP_MIN_PROMINENCE = 10.0
SLIP_PEAK = 2  # the paper's: the second relative-velocity peak


def reflection_time(records, cfg) -> float | None:
    """Time the incident shock reflects at the right end wall [s]: the one rule of
    :func:`diffsph.host.measure.reflection_time` (end-wall sensor, else the records' shock position)."""
    return _reflection_time(records["t"], records["p_sensors"], cfg, shock_x=records.get("shock_x"))


def temperature_at_time(records, t_abs: float) -> float:
    """max_Td linearly interpolated at the absolute time t_abs [K]."""
    t = np.asarray(records["t"], float)
    if not t[0] <= t_abs <= t[-1]:
        raise ValueError(f"time {t_abs:.6g} s is outside the run [{t[0]:.6g}, {t[-1]:.6g}] s")
    return float(np.interp(t_abs, t, np.asarray(records["max_Td"], float)))


def _smooth(y, sigma_pts):
    if sigma_pts <= 0.5:
        return y.copy()
    r = int(np.ceil(4 * sigma_pts))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma_pts) ** 2)
    k /= k.sum()
    yp = np.concatenate([np.full(r, y[0]), y, np.full(r, y[-1])])
    return np.convolve(yp, k, mode="valid")


def gas_temperature_steps(t, T, smooth_s=SMOOTH_S, rate_fraction=RATE_FRACTION, min_rise_K=MIN_RISE_K,
                          merge_s=MERGE_S, min_rise_fraction=MIN_RISE_FRACTION):
    """The rises ("steps") of a maximum-temperature curve T(t), in time order.

    Returns a list of dicts ``t_start, t_mid, t_end`` [s] and ``T_before, T_after`` [K] (the unsmoothed
    curve at start and end; ``rise_K`` their difference)."""
    t, T = np.asarray(t, float), np.asarray(T, float)
    if len(t) < 3:
        return []
    dt = float(np.median(np.diff(t)))
    tu = np.arange(t[0], t[-1] + 0.5 * dt, dt)
    Tu = np.interp(tu, t, T)
    s = _smooth(Tu, smooth_s / dt)
    rate = np.gradient(s, dt)
    top = float(np.max(rate))
    if not top > 0:
        return []
    on = rate > rate_fraction * top
    edges = np.diff(np.concatenate([[0], on.astype(int), [0]]))
    starts, ends = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0] - 1
    runs = []
    for a, b in zip(starts, ends):
        if runs and tu[a] - tu[runs[-1][1]] < merge_s:
            runs[-1][1] = b
        else:
            runs.append([a, b])
    steps = []
    least = max(min_rise_K, min_rise_fraction * float(np.max(T) - np.min(T)))
    for a, b in runs:
        T0, T1 = float(np.interp(tu[a], t, T)), float(np.interp(tu[b], t, T))
        if T1 - T0 < least:
            continue
        m = a + int(np.argmax(rate[a : b + 1]))
        steps.append(dict(t_start=float(tu[a]), t_mid=float(tu[m]), t_end=float(tu[b]), T_before=T0, T_after=T1,
                          rise_K=T1 - T0))
    return steps


def temperature_at_step(records, steps, n=STEP) -> dict | None:
    """max_Td within the n-th step (1-based): at its steepest rise, and its range over the step."""
    if len(steps) < n:
        return None
    st = steps[n - 1]
    t = np.asarray(records["t"], float)
    Td = np.asarray(records["max_Td"], float)
    sel = (t >= st["t_start"]) & (t <= st["t_end"])
    lo = float(np.min(Td[sel])) if sel.any() else temperature_at_time(records, st["t_start"])
    hi = float(np.max(Td[sel])) if sel.any() else temperature_at_time(records, st["t_end"])
    return dict(step=n, T_ign_K=temperature_at_time(records, st["t_mid"]), T_range_K=[lo, hi], **st)


def relative_velocity_peaks(t, dv, slip_smooth_s=SLIP_SMOOTH_S, slip_prominence_fraction=SLIP_PROMINENCE_FRACTION,
                            slip_min_prominence=SLIP_MIN_PROMINENCE):
    """The peaks of a maximum-relative-velocity curve dv(t) [m/s], in time order (module docstring).

    Returns a list of dicts ``t`` (time of the unsmoothed maximum within the peak), ``dv_m_s`` (that
    maximum), ``prominence_m_s`` (of the smoothed curve), ``t_start``, ``t_end`` [s] (where the smoothed
    curve stands above half the prominence)."""
    from scipy.signal import find_peaks

    t, dv = np.asarray(t, float), np.asarray(dv, float)
    if len(t) < 3 or not np.all(np.isfinite(dv)):
        return []
    dt = float(np.median(np.diff(t)))
    tu = np.arange(t[0], t[-1] + 0.5 * dt, dt)
    s = _smooth(np.interp(tu, t, dv), slip_smooth_s / dt)
    least = max(slip_min_prominence, slip_prominence_fraction * float(np.max(dv)))
    lo = float(np.min(s))  # padding: a peak at either end of the run still counts
    idx, props = find_peaks(np.concatenate([[lo], s, [lo]]), prominence=least, width=0, rel_height=0.5)
    peaks = []
    for k, i in enumerate(idx - 1):
        a = tu[int(np.clip(np.floor(props["left_ips"][k] - 1), 0, len(tu) - 1))]
        b = tu[int(np.clip(np.ceil(props["right_ips"][k] - 1), 0, len(tu) - 1))]
        sel = (t >= a) & (t <= b)
        if not sel.any():
            sel = np.abs(t - tu[i]) == np.min(np.abs(t - tu[i]))
        j = np.nonzero(sel)[0][np.argmax(dv[sel])]
        peaks.append(dict(t=float(t[j]), dv_m_s=float(dv[j]), prominence_m_s=float(props["prominences"][k]),
                          t_start=float(a), t_end=float(b)))
    return peaks


def temperature_at_slip_peak(records, peaks, n=SLIP_PEAK) -> dict | None:
    """max_Td at the n-th relative-velocity peak (1-based; the paper's: the 2nd), with its range over the
    peak's extent, or None when there are fewer peaks."""
    if len(peaks) < n:
        return None
    pk = peaks[n - 1]
    t = np.asarray(records["t"], float)
    Td = np.asarray(records["max_Td"], float)
    sel = (t >= pk["t_start"]) & (t <= pk["t_end"])
    rng = [float(np.min(Td[sel])), float(np.max(Td[sel]))] if sel.any() else [temperature_at_time(records, pk["t"])] * 2
    return dict(peak=n, T_ign_K=temperature_at_time(records, pk["t"]), T_range_K=rng, **pk)


def particle_above_gas_time(records) -> float | None:
    """When max_Td rises above max_Tg for the remainder of the run (the paper's Fig. 4: 15.3 ms on the
    rupture clock): the start of the final interval with max_Td > max_Tg, linearly interpolated between
    records [s]; None when max_Td is not above max_Tg at the end."""
    t = np.asarray(records["t"], float)
    d = np.asarray(records["max_Td"], float) - np.asarray(records["max_Tg"], float)
    if not d[-1] > 0:
        return None
    below = np.nonzero(d <= 0)[0]
    if len(below) == 0:
        return float(t[0])
    i = int(below[-1])
    return float(t[i] + (t[i + 1] - t[i]) * (0.0 - d[i]) / (d[i + 1] - d[i]))


def estimate(records, cfg, observed_time_s=None, step=STEP, slip_peak=SLIP_PEAK, **detector) -> dict:
    """Both estimates of section 4.2 from an inert run's records.

    ``observed_time_s``: observed ignition time relative to the reflection [s] (None: only (b)).
    Returns ``t_reflection_s``, ``steps`` (with times relative to the reflection added), ``from_steps``
    (estimate (b), or None if fewer than ``step`` steps were found), ``slip_peaks`` and
    ``from_slip_peak`` (estimate (s), None without the ``slip_peak``-th peak or a ``max_dv`` record),
    ``particle_above_gas_s`` (:func:`particle_above_gas_time`) and ``from_observation`` (a). The
    detectors' settings: ``smooth_s``, ``rate_fraction``, ... (steps) and ``slip_smooth_s``,
    ``slip_prominence_fraction``, ``slip_min_prominence`` (slip peaks)."""
    slip_keys = ("slip_smooth_s", "slip_prominence_fraction", "slip_min_prominence")
    slip_kw = {k: detector.pop(k) for k in slip_keys if k in detector}
    t_ref = reflection_time(records, cfg)
    steps = gas_temperature_steps(records["t"], records["max_Tg"], **detector)
    rel = lambda v: None if t_ref is None else v - t_ref  # noqa: E731
    for st in steps:
        for k in ("t_start", "t_mid", "t_end"):
            st[k + "_after_reflection"] = rel(st[k])
    peaks = relative_velocity_peaks(records["t"], records["max_dv"], **slip_kw) if "max_dv" in records else []
    for pk in peaks:
        pk["t_after_reflection"] = rel(pk["t"])
    above = particle_above_gas_time(records) if "max_Td" in records else None
    out = dict(t_reflection_s=t_ref, steps=steps, from_steps=temperature_at_step(records, steps, step),
               slip_peaks=peaks, from_slip_peak=temperature_at_slip_peak(records, peaks, slip_peak),
               particle_above_gas_s=above, particle_above_gas_after_reflection_s=None if above is None else rel(above),
               from_observation=None)
    if observed_time_s is not None:
        if t_ref is None:
            raise ValueError("the run has no shock reflection at the end wall: an observed ignition time "
                             "relative to it cannot be placed")
        t_abs = t_ref + observed_time_s
        out["from_observation"] = dict(observed_time_s=observed_time_s, t_abs_s=t_abs,
                                       T_ign_K=temperature_at_time(records, t_abs))
    return out


def summary_entry(records, cfg) -> dict | None:
    """The ``ignition_estimate`` entry of an inert tube run's summary (None when not applicable):
    estimate (b), and (a) when ``burn.t_ign_observed`` > 0."""
    if cfg["scene"]["kind"] != "tube" or "max_Td" not in records or cfg["burn"]["model"] != "none":
        return None
    obs = cfg["burn"].get("t_ign_observed", 0.0) or None
    try:
        e = estimate(records, cfg, observed_time_s=obs)
    except ValueError:
        e = estimate(records, cfg)
    fs, fo, fp = e["from_steps"], e["from_observation"], e["from_slip_peak"]
    return dict(t_reflection_s=e["t_reflection_s"], n_steps=len(e["steps"]),
                step_times_after_reflection_s=[s["t_mid_after_reflection"] for s in e["steps"]],
                T_ign_from_steps_K=None if fs is None else fs["T_ign_K"],
                T_ign_step_range_K=None if fs is None else fs["T_range_K"],
                slip_peaks_m_s=[p["dv_m_s"] for p in e["slip_peaks"]],
                slip_peak_times_s=[p["t"] for p in e["slip_peaks"]],
                T_ign_from_slip_peak_K=None if fp is None else fp["T_ign_K"],
                particle_above_gas_s=e["particle_above_gas_s"],
                T_ign_from_observation_K=None if fo is None else fo["T_ign_K"])
