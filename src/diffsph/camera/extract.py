r"""``diffsph curve``: a camera record -> the fitter's intensity curve (``time_s,intensity,sigma``).

Procedure (each step a setting; the reasons are in ``docs/camera.md``)
-------------------------------------------------------------------------
Frames ``F_i`` (H x W, raw digital numbers, DN) are read one at a time (:mod:`.readers`). For each:

1. **crop** to the region of interest ``R`` (``--roi x0:x1,y0:y1``: columns ``x0 <= x < x1``, rows
   ``y0 <= y < y1``, 0-based, half-open; and/or ``--mask`` image: pixels != 0 are in ``R``);
2. **saturation**: pixel ``p`` of frame ``i`` is saturated when ``F_ip >= L`` (``L = 2**bit_depth - 1``
   from the record or ``--bit-depth``, or ``--saturation-level``), counted over the good pixels of ``R``:
   ``n_sat,i``; the light those pixels recorded above the background,
   ``delta_i = sum_{p sat} (L - D_p - B_p)``, is the scale of what the clipping may have lost;
3. **dark frame**: ``f = F - D`` with ``D`` the mean of the ``--dark`` frames (0 without);
4. **bad pixels**: hot, noisy, dead or stuck pixels (found once, in the background frames, below)
   are replaced by the median of their good neighbours (3 x 3, or 5 x 5 where fewer than two of the
   eight are good), so a stuck pixel neither adds light nor hides it;
5. pixels outside the mask are zeroed; optional ``--bin b``: sums of b x b blocks (zero padding at
   the far edges);
6. **background**: ``B`` = the per-pixel (per-bin) median over the background frames (below),
   processed by steps 1-5; the frame's **intensity** is

   .. math:: I_i = \sum_{p \in R} \big(f_{ip} - B_p\big) \quad [\mathrm{DN}].

**Background frames** (``--background``): ``auto`` = the frames whose exposure ends before time zero
(pre-ignition when time zero is the shock's reflection: ignition comes later), or a frame range
``A:B``. At least 3 are needed ("no pre-ignition frames" otherwise). The median uses the last
``--background-max`` of them (memory: that many cropped frames); the scatter below uses all. A window
with light in it is an error: a frame above the window's median by more than ``--ignition-fraction``
(2 %) of the record's peak light *and* by more than ``--ignition-sigma`` (5) robust scatter units
(1.4826 MAD of consecutive differences / sqrt 2; it guards records whose noise exceeds 2 % of the peak).

**Bad pixels** from the median frames' per-pixel temporal median ``m_p`` and standard deviation
``s_p``: *hot* ``m_p - med3x3(m)_p > k r_m`` (``r_m`` = 1.4826 MAD of ``m - med3x3(m)``, at least one
DN: the digitisation step), *noisy* ``s_p > med(s) + k 1.4826 MAD(s)``, *dead* ``s_p < --dead-ratio
x med(s)`` (no temporal noise: it does not respond), *stuck* saturated in more than half of the
background frames; ``k = --hot-sigma``. The noise tests need at least 5 median frames.
More than ``--max-bad-fraction`` (5 %) bad pixels in the ROI is an error (a setting gone wrong, not a
camera), and so is an all-saturated record (most ROI pixels saturated in the background frames), or
saturated pixels in every frame after the background window.

Time axis
---------
Frame ``i``'s exposure starts at ``t0_rec + i / fps`` on the *record clock* (the clock of the trigger
and the pressure sensors): ``t0_rec = --frame0-time`` (default: the MRAW header's ``Start Frame / fps``,
else 0). Each row's time is the exposure's centre, the fitter's convention (its model curve is
averaged over ``[t - e/2, t + e/2]``), minus the time zero ``t_zero``:

.. math:: t_i = t0_\mathrm{rec} + i/\mathrm{fps} + e/2 - t_\mathrm{zero}

``t_zero`` is one of: ``--zero-frame N`` (frame N's exposure centre), ``--zero-time T`` (a time on
the record clock, e.g. 0 for the trigger; the default), or ``--reflection-from sensors.csv
--sensor S8``: the incident shock's arrival at that sensor by the fitter's own rule,
:func:`diffsph.host.measure.arrival_time` (half-rise crossing) with ``p_before`` = the trace's first value
or ``--p-before``.

Noise model (the ``sigma`` column)
----------------------------------
.. math::

    \sigma_i^2 = \max\!\big(s_\mathrm{pre}^2,\ N_R\,\sigma_r^2\big) + g\,\max(I_i, 0)
                 + [\,i\ \mathrm{saturated}\,]\,(c\,\delta_i)^2

* ``s_pre^2 = sum_{j} (I_j - I_{j-1})^2 / (2 (n - 1))`` over consecutive background frames: the measured
  frame-to-frame scatter of the intensity with no light from the cloud. It holds everything that does
  not scale with the cloud's light: read noise, shot noise of the background glow and the dark current,
  digitisation, flicker. Differences of consecutive frames cancel ``B`` (and any slow drift), so the
  estimate is not biased by the background being estimated from the same frames.
* ``N_R sigma_r^2``: ``--read-noise sigma_r`` [DN rms per pixel] over the ``N_R`` pixels of the ROI, a
  floor under ``s_pre^2`` (which is noisy when few background frames exist); 0 by default.
* ``g max(I_i, 0)``: photon shot noise of the cloud's light. With ``n_e`` photo-electrons a pixel reads
  ``g n_e`` DN, Poisson: ``Var = g^2 n_e = g I``; summed over independent pixels, ``Var(I) = g I``.
  ``g`` = ``--gain`` [DN per electron], or ``auto``: the photon-transfer slope over the ROI's good
  pixels in the background frames, ``Var_t(F_p) = g (mean_t(F_p) - o) + sigma_r^2`` fitted by least
  squares across pixels (it needs light that varies across the frame, e.g. a background glow; an
  offset non-uniformity biases it low by ``Var(DSNU)/Var(mean)``: a dark frame removes that).
  When the slope is not determined (relative standard error > 0.2, or <= 0) the command fails and
  asks for ``--gain``.
* saturated frames (``--saturated inflate``): ``(c delta_i)^2`` with ``c = --saturation-inflation``
  (default 1: the clipped light is taken as uncertain by as much as the light the saturated pixels
  recorded above background). ``drop`` removes saturated frames; ``flag`` only lists them. All three
  list them in the CSV's ``#`` comments.
* Not in ``sigma``: the background estimate's own error (a constant offset common to every frame:
  the fit's ``fit_baseline`` absorbs it) and the camera's unknown overall gain (the fit's scale).

With the ``sigma`` column the fitter's chi^2 uses these uncertainties (``reduced_chi2`` near 1 when
the model describes the light); ``--no-sigma`` writes ``time_s,intensity`` only.

Memory: the background median frames, one frame and a few numbers per frame (time, intensity,
saturation count): bounded by ``--background-max`` and the ROI, independent of the record's length.
"""
from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import sys
from typing import Optional

import numpy as np

# diffsph-internal imports of this module (re-point these at merge)
from ..base.atomic import atomic_path
from ..base.errors import DiffsphError
from ..base.text import dumps
from ..fit.data import write_curve_csv
from ..host.measure import arrival_time

from .readers import library_versions, open_record

__all__ = ["CurveSettings", "CurveResult", "parse_roi", "parse_range", "extract_curve", "write_curve",
           "read_sensor_csv", "SATURATED"]

SATURATED = ("inflate", "drop", "flag")


@dataclasses.dataclass
class CurveSettings:
    """Every setting of ``diffsph curve`` (the flags of the same names; see the module docstring)."""

    fmt: str = "auto"
    channel: str = "mean"
    roi: Optional[tuple] = None          # (x0, x1, y0, y1), half-open pixel ranges
    mask: Optional[str] = None
    background: str = "auto"             # "auto" or "A:B"
    background_max: int = 32
    dark: tuple = ()
    hot_sigma: float = 8.0
    dead_ratio: float = 0.1
    bin: int = 1
    bit_depth: Optional[int] = None
    saturation_level: Optional[float] = None
    saturated: str = "inflate"
    saturation_inflation: float = 1.0
    fps: Optional[float] = None
    exposure: Optional[float] = None
    frame0_time: Optional[float] = None
    zero_frame: Optional[float] = None
    zero_time: Optional[float] = None
    reflection_from: Optional[str] = None
    sensor: str = "S8"
    p_before: Optional[float] = None
    gain: object = "auto"                # "auto" or DN per electron
    read_noise: float = 0.0
    sigma: bool = True
    ignition_sigma: float = 5.0
    ignition_fraction: float = 0.02
    max_bad_fraction: float = 0.05
    progress: bool = False


@dataclasses.dataclass
class CurveResult:
    t: np.ndarray                # (n,) s, on the data clock
    y: np.ndarray                # (n,) DN
    sigma: Optional[np.ndarray]  # (n,) DN or None
    frames: np.ndarray           # (n,) frame index of each row
    comments: list               # '#' lines (without the '# ')
    provenance: dict             # the sidecar JSON


def parse_range(text: str, what: str):
    """``"A:B"`` -> (A, B) ints (half-open)."""
    try:
        a, b = text.split(":")
        a, b = int(a), int(b)
    except ValueError:
        raise DiffsphError(f"{what} must be A:B (integers, half-open), got {text!r}") from None
    if not a < b:
        raise DiffsphError(f"{what} {text!r}: needs A < B")
    return a, b


def parse_roi(text: str):
    """``"x0:x1,y0:y1"`` -> (x0, x1, y0, y1)."""
    try:
        xs, ys = text.split(",")
    except ValueError:
        raise DiffsphError(f"--roi must be x0:x1,y0:y1 (pixel columns, rows), got {text!r}") from None
    x0, x1 = parse_range(xs, "--roi columns")
    y0, y1 = parse_range(ys, "--roi rows")
    return x0, x1, y0, y1


def _sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def read_sensor_csv(path, sensor: str):
    """``(t [s], p [Pa])`` of one sensor from a ``diffsph export RUN.h5 --sensors`` CSV
    (``time_s,S1_Pa,...``; ``#`` lines skipped)."""
    if not os.path.isfile(path):
        raise DiffsphError(f"--reflection-from {path}: no such file")
    with open(path, encoding="utf-8-sig") as fh:
        lines = [ln.strip() for ln in fh if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise DiffsphError(f"{path}: empty sensor file")
    head = [c.strip() for c in lines[0].split(",")]
    if "time_s" not in head:
        raise DiffsphError(f"{path}: no time_s column (expected the header of `diffsph export --sensors`)")
    col = f"{sensor}_Pa" if f"{sensor}_Pa" in head else sensor
    if col not in head:
        names = [h[:-3] for h in head if h.endswith("_Pa")]
        raise DiffsphError(f"{path}: no sensor {sensor!r} (the file has {', '.join(names) or 'none'})")
    it, ip = head.index("time_s"), head.index(col)
    try:
        rows = np.array([[float(c) for c in ln.split(",")] for ln in lines[1:]])
    except ValueError as e:
        raise DiffsphError(f"{path}: non-numeric value ({e})") from None
    if rows.ndim != 2 or rows.shape[0] < 3 or rows.shape[1] != len(head):
        raise DiffsphError(f"{path}: expected rows of {len(head)} numbers, at least 3")
    return rows[:, it], rows[:, ip]


def _median3(a):
    """3 x 3 median filter with edge replication (numpy's sliding windows)."""
    p = np.pad(a, 1, mode="edge")
    w = np.lib.stride_tricks.sliding_window_view(p, (3, 3))
    return np.median(w.reshape(a.shape + (9,)), axis=-1)


def _mad(a):
    a = np.asarray(a, float)
    return 1.4826 * float(np.median(np.abs(a - np.median(a)))) if a.size else 0.0


class _BadPixels:
    """Replacement of bad pixels by the median of their good neighbours."""

    def __init__(self, bad):
        self.bad = bad
        h, w = bad.shape
        ys, xs = np.nonzero(bad)
        self.idx = (ys, xs)
        rows = []
        for y, x in zip(ys, xs):
            for r in (1, 2):
                yy, xx = np.mgrid[y - r:y + r + 1, x - r:x + r + 1]
                ok = (yy >= 0) & (yy < h) & (xx >= 0) & (xx < w)
                yy, xx = yy[ok], xx[ok]
                good = ~bad[yy, xx]
                if good.sum() >= 2 or r == 2:
                    rows.append((yy[good], xx[good]))
                    break
        n = max((len(r[0]) for r in rows), default=0)
        self.ny = np.zeros((len(rows), max(n, 1)), int)
        self.nx = np.zeros_like(self.ny)
        self.valid = np.zeros(self.ny.shape, bool)
        for k, (yy, xx) in enumerate(rows):
            self.ny[k, :len(yy)], self.nx[k, :len(xx)], self.valid[k, :len(yy)] = yy, xx, True
        self.orphans = int(np.sum(~self.valid.any(axis=1))) if rows else 0

    def fix(self, f):
        if not len(self.idx[0]):
            return f
        v = np.where(self.valid, f[self.ny, self.nx], np.nan)
        with np.errstate(all="ignore"):
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                rep = np.nanmedian(v, axis=1)
        f[self.idx] = np.where(np.isfinite(rep), rep, 0.0)
        return f


def _bin(f, b):
    if b == 1:
        return f
    h, w = f.shape
    H, W = -(-h // b) * b, -(-w // b) * b
    if (H, W) != (h, w):
        f = np.pad(f, ((0, H - h), (0, W - w)))
    return f.reshape(H // b, b, W // b, b).sum(axis=(1, 3))


def _progress(total, desc, enabled):
    from tqdm import tqdm

    return tqdm(total=total or None, desc=desc, unit="frame", file=sys.stderr, disable=not enabled,
                leave=False, dynamic_ncols=True)


def _time_axis(s: CurveSettings, rec):
    fps = s.fps if s.fps is not None else rec.fps
    if fps is None:
        raise DiffsphError("the frame rate is unknown (the record does not say): give --fps")
    if not (fps > 0 and math.isfinite(fps)):
        raise DiffsphError(f"--fps must be > 0, got {fps}")
    if s.exposure is not None:
        e, e_src = float(s.exposure), "--exposure"
    elif rec.exposure_s:
        e, e_src = float(rec.exposure_s), "record header"
    else:
        e, e_src = 1.0 / fps, "assumed 1/fps (no --exposure, the record does not say)"
    if not 0 < e <= 1.0 / fps * (1 + 1e-9):
        raise DiffsphError(f"--exposure {e:g} s must be > 0 and at most the frame interval 1/fps = {1 / fps:g} s")
    if s.frame0_time is not None:
        t0rec, t0_src = float(s.frame0_time), "--frame0-time"
    elif rec.trigger_frame is not None:
        t0rec, t0_src = rec.trigger_frame / fps, "record header Start Frame / fps"
    else:
        t0rec, t0_src = 0.0, "default 0 (frame 0 starts at the record clock's zero)"
    chosen = [k for k, v in (("--zero-frame", s.zero_frame), ("--zero-time", s.zero_time),
                             ("--reflection-from", s.reflection_from)) if v is not None]
    if len(chosen) > 1:
        raise DiffsphError(f"give one time zero, not {' and '.join(chosen)}")
    zero = dict(rule="zero-time", value=0.0)
    if s.zero_frame is not None:
        tz = t0rec + float(s.zero_frame) / fps + e / 2
        zero = dict(rule="zero-frame", frame=float(s.zero_frame))
    elif s.reflection_from is not None:
        ts, ps = read_sensor_csv(s.reflection_from, s.sensor)
        pb = float(s.p_before) if s.p_before is not None else float(ps[0])
        ta = arrival_time(ts, ps, pb)
        if ta is None:
            raise DiffsphError(f"{s.reflection_from}: sensor {s.sensor} never rises above 1.2 x p_before = "
                               f"{1.2 * pb:.6g} Pa: no shock arrival to take as time zero")
        tz = float(ta)
        zero = dict(rule="reflection", sensors_csv=s.reflection_from, sensor=s.sensor, p_before_Pa=pb,
                    sha256=_sha256(s.reflection_from), definition="diffsph.host.measure.arrival_time (half-rise)")
    else:
        tz = float(s.zero_time) if s.zero_time is not None else 0.0
        zero = dict(rule="zero-time", value=tz)
    zero["t_zero_record_clock_s"] = tz
    return fps, e, e_src, t0rec, t0_src, tz, zero


def extract_curve(inputs, s: CurveSettings) -> CurveResult:
    """Read a record and build its curve (see the module docstring); nothing is written."""
    from .. import __version__

    if s.saturated not in SATURATED:
        raise DiffsphError(f"--saturated must be one of {', '.join(SATURATED)}, got {s.saturated!r}")
    if s.bin < 1:
        raise DiffsphError(f"--bin must be >= 1, got {s.bin}")
    if s.background_max < 3:
        raise DiffsphError(f"--background-max must be >= 3, got {s.background_max}")
    rec = open_record(inputs, s.fmt, s.channel)
    H, W = rec.shape
    fps, e, e_src, t0rec, t0_src, tz, zero = _time_axis(s, rec)

    # ---- region of interest
    mask_full = None
    if s.mask is not None:
        with open_record([s.mask], "auto", "mean") as mr:
            if mr.shape != (H, W):
                raise DiffsphError(f"--mask {s.mask}: {mr.shape[1]}x{mr.shape[0]} pixels, the frames are {W}x{H}")
            mask_full = next(mr.frames(0, 1))[1] != 0
        if not mask_full.any():
            raise DiffsphError(f"--mask {s.mask}: no pixel is set (pixels != 0 are the region of interest)")
    if s.roi is not None:
        x0, x1, y0, y1 = s.roi
        if not (0 <= x0 < x1 <= W and 0 <= y0 < y1 <= H):
            raise DiffsphError(f"--roi {x0}:{x1},{y0}:{y1} lies outside the {W}x{H} frame "
                               f"(columns 0:{W}, rows 0:{H})")
    elif mask_full is not None:
        ys, xs = np.nonzero(mask_full)
        x0, x1, y0, y1 = int(xs.min()), int(xs.max()) + 1, int(ys.min()), int(ys.max()) + 1
    else:
        x0, x1, y0, y1 = 0, W, 0, H
    mask = np.ones((y1 - y0, x1 - x0), bool) if mask_full is None else mask_full[y0:y1, x0:x1].copy()
    if not mask.any():
        raise DiffsphError("the --roi and --mask have no pixel in common")

    def crop(a):
        return a[y0:y1, x0:x1]

    # ---- saturation level
    if s.saturation_level is not None:
        L, L_src = float(s.saturation_level), "--saturation-level"
    elif s.bit_depth is not None:
        L, L_src = float(2 ** int(s.bit_depth) - 1), f"--bit-depth {s.bit_depth}"
    elif rec.saturation is not None:
        L, L_src = float(rec.saturation), f"record ({rec.bit_depth}-bit)"
    else:
        L, L_src = math.inf, "none (floating-point frames)"

    # ---- background window
    n = rec.n_frames
    if s.background == "auto":
        # frames whose exposure ends before time zero: t0rec + i/fps + e <= tz
        b_end = int(math.floor((tz - t0rec - e) * fps + 1e-9)) + 1
        b0, b1 = 0, max(0, min(b_end, n))
        bg_src = "auto: frames whose exposure ends before time zero"
    else:
        b0, b1 = parse_range(s.background, "--background")
        bg_src = f"--background {s.background}"
        if b0 < 0 or (rec.n_frames_exact and b1 > n):
            raise DiffsphError(f"--background {s.background} lies outside the record (frames 0:{n})")
    if b1 - b0 < 3:
        raise DiffsphError(f"no pre-ignition frames: the background window ({bg_src}) holds {max(0, b1 - b0)} "
                           f"frame(s), at least 3 are needed (time zero at {tz:.6g} s on the record clock, frame 0 "
                           f"starts at {t0rec:.6g} s); choose --background A:B or another time zero")
    m0 = max(b0, b1 - s.background_max)

    # ---- dark frame
    dark = 0.0
    dark_info = None
    if s.dark:
        with open_record(list(s.dark), "auto", s.channel) as dr:
            if dr.shape != (H, W):
                raise DiffsphError(f"--dark: {dr.shape[1]}x{dr.shape[0]} pixels, the frames are {W}x{H}")
            acc, k = None, 0
            for _, a in dr.frames():
                a = crop(a).astype(np.float64)
                acc = a if acc is None else acc + a
                k += 1
            dark = acc / k
            dark_info = dict(files=[dict(path=p, sha256=_sha256(p)) for p in dr.files], frames=k)

    def prep(a):
        return crop(a).astype(np.float64) - dark

    # ---- pass 1: background median frames -> bad pixels, background, gain
    stack, sat_stack = [], []
    for _, a in rec.frames(m0, b1):
        c = crop(a)
        sat_stack.append(c >= L)
        stack.append(prep(a).astype(np.float32))
    if len(stack) < min(3, b1 - m0):
        raise DiffsphError(f"no pre-ignition frames: the record ends before the background window {b0}:{b1}")
    stack = np.stack(stack)
    n_med = stack.shape[0]
    med = np.median(stack, axis=0)
    resid = med - _median3(med)
    r_m = max(_mad(resid[mask]), 1.0)
    hot = resid > s.hot_sigma * r_m
    noisy = np.zeros_like(hot)
    dead = np.zeros_like(hot)
    if n_med >= 5:
        sd = stack.std(axis=0, ddof=1)
        msd = float(np.median(sd[mask]))
        noisy = sd > msd + s.hot_sigma * max(_mad(sd[mask]), 1e-12)
        if msd > 0:
            dead = sd < s.dead_ratio * msd
    stuck = np.mean(np.stack(sat_stack), axis=0) > 0.5
    bad = (hot | noisy | dead | stuck) & mask
    if (stuck & mask).sum() > 0.5 * mask.sum():
        raise DiffsphError(f"all-saturated record: {int((stuck & mask).sum())} of the region of interest's {int(mask.sum())} "
                           f"pixels are saturated (>= {L:g} DN, {L_src}) in most background frames")
    if bad.sum() > s.max_bad_fraction * mask.sum():
        raise DiffsphError(f"{int(bad.sum())} of the region of interest's {int(mask.sum())} pixels look bad (hot "
                           f"{int((hot & mask).sum())}, noisy {int((noisy & mask).sum())}, dead {int((dead & mask).sum())}, "
                           f"stuck {int((stuck & mask).sum())}), more than --max-bad-fraction {s.max_bad_fraction:g}"
                           + (": most are noisy, as pixels lit during the background window would be (is the window "
                              "pre-ignition?)" if (noisy & mask).sum() > 0.5 * bad.sum() else
                              ": check --hot-sigma, --dead-ratio and the background window"))
    fixer = _BadPixels(bad)
    good = mask & ~bad
    for k in range(n_med):
        fixer.fix(stack[k])
    B_pix = np.median(stack, axis=0)  # per pixel, for the saturation deficit
    B = np.median(np.stack([_bin(np.where(mask, f, 0.0), s.bin) for f in stack]), axis=0)

    gain_info = dict(setting=s.gain)
    if not s.sigma:
        g = None
    elif s.gain == "auto":
        if n_med < 5:
            raise DiffsphError(f"--gain auto needs at least 5 background frames for the photon-transfer fit, "
                               f"the window has {n_med}: give --gain DN_PER_ELECTRON")
        mu = stack.mean(axis=0)[good].astype(np.float64)
        var = stack.var(axis=0, ddof=1)[good].astype(np.float64)
        X = np.column_stack([mu, np.ones_like(mu)])
        coef, *_ = np.linalg.lstsq(X, var, rcond=None)
        res = var - X @ coef
        dof = max(len(mu) - 2, 1)
        cov = (res @ res / dof) * np.linalg.pinv(X.T @ X)
        g, g_se = float(coef[0]), float(math.sqrt(max(cov[0, 0], 0.0)))
        gain_info.update(value=g, stderr=g_se, pixels=int(len(mu)), mean_range_DN=[float(mu.min()), float(mu.max())],
                         intercept_DN2=float(coef[1]), method="photon transfer over the background frames")
        if not (g > 0 and g_se < 0.2 * g):
            raise DiffsphError(f"cannot determine the camera gain from the background frames (photon-transfer slope "
                               f"{g:.3g} +- {g_se:.2g} DN/e-: the background light does not vary enough across the "
                               "frame); give --gain DN_PER_ELECTRON (camera data sheet), or --gain 0 to neglect "
                               "shot noise")
    else:
        g = float(s.gain)
        if g < 0:
            raise DiffsphError(f"--gain must be >= 0 or auto, got {g}")
        gain_info.update(value=g, method="--gain")
    del stack, sat_stack

    # ---- pass 2: every frame
    I, nsat, defi, idx = [], [], [], []
    sat_ref = (L - dark - B_pix) if math.isfinite(L) else None
    bar = _progress(rec.n_frames, "diffsph curve", s.progress)
    try:
        for i, a in rec.frames(0, None):
            c = crop(a)
            if sat_ref is not None:
                sm = (c >= L) & good
                ns = int(sm.sum())
                nsat.append(ns)
                defi.append(float(np.sum(np.where(sm, sat_ref, 0.0))) if ns else 0.0)
            else:
                nsat.append(0)
                defi.append(0.0)
            f = fixer.fix(prep(a))
            f = np.where(mask, f, 0.0)
            I.append(float(np.sum(_bin(f, s.bin) - B)))
            idx.append(i)
            bar.update(1)
    finally:
        bar.close()
    I, nsat, defi, idx = np.asarray(I), np.asarray(nsat), np.asarray(defi), np.asarray(idx)
    nF = len(I)
    if nF < b1:
        raise DiffsphError(f"the record has {nF} frames, fewer than the background window {b0}:{b1} needs")
    t = t0rec + idx / fps + e / 2 - tz

    # ---- noise model
    Ib = I[b0:b1]
    s_pre2 = float(np.sum(np.diff(Ib) ** 2) / (2 * (len(Ib) - 1)))
    N_R = int(mask.sum())
    floor2 = max(s_pre2, N_R * float(s.read_noise) ** 2)
    # light in the background window: a frame above the window's median by more than a share of the
    # record's peak light and by more than K robust scatter units (1.4826 MAD of consecutive differences / sqrt 2)
    dI = np.diff(Ib)
    s_rob = 1.4826 * float(np.median(np.abs(dI - np.median(dI)))) / math.sqrt(2)
    exc = Ib - np.median(Ib)
    k = int(np.argmax(exc))
    peak = float(np.max(I) - np.median(Ib))
    if peak > 0 and exc[k] > s.ignition_fraction * peak and exc[k] > s.ignition_sigma * s_rob:
        raise DiffsphError(f"the background window {b0}:{b1} is not all pre-ignition: frame {k + b0} is "
                           f"{exc[k] / peak:.1%} of the record's peak light above the window's median (more than "
                           f"--ignition-fraction {s.ignition_fraction:g} and than --ignition-sigma {s.ignition_sigma:g} "
                           "robust scatter units); choose an earlier --background A:B")
    flagged = nsat > 0
    after = flagged[b1:]
    if flagged.all() or (after.size and after.all()):
        what = f"all {nF} frames" if flagged.all() else f"all {after.size} frames after the background window"
        raise DiffsphError(f"{what} have saturated pixels (level {L:g} DN, {L_src}) in the region of interest: "
                           "nothing unclipped to fit (lower the exposure or gain, or change --roi)")
    sigma = None
    if s.sigma:
        var = floor2 + (g or 0.0) * np.maximum(I, 0.0)
        if s.saturated == "inflate":
            var = var + np.where(flagged, (s.saturation_inflation * defi) ** 2, 0.0)
        if not np.all(var > 0):
            raise DiffsphError("the noise model gives sigma = 0 (a noiseless record: no scatter in the background "
                               "frames, no --read-noise, no gain); write no sigma column (--no-sigma) or give "
                               "--read-noise")
        sigma = np.sqrt(var)
    keep = ~flagged if s.saturated == "drop" else np.ones(nF, bool)

    # ---- provenance
    files = [dict(path=p, bytes=os.path.getsize(p), sha256=_sha256(p)) for p in rec.files]
    desc = rec.describe()
    synthetic = bool(rec.meta.get("synthetic")) or any(
        "SYNTHETIC" in str(v) for v in rec.meta.values() if isinstance(v, str))
    noise = dict(formula="sigma^2 = max(s_pre^2, N_R read_noise^2) + gain max(I, 0) + [sat] (c delta)^2",
                 s_pre_DN=math.sqrt(s_pre2), background_frames_for_scatter=int(b1 - b0), N_R=N_R,
                 read_noise_DN=float(s.read_noise), floor_DN=math.sqrt(floor2), gain=gain_info,
                 saturation_inflation=s.saturation_inflation if s.saturated == "inflate" else None) \
        if s.sigma else None
    prov = dict(
        generator="diffsph curve", diffsph_version=__version__, libraries=library_versions(),
        synthetic_input=synthetic, inputs=files, record=desc,
        roi=dict(x0=x0, x1=x1, y0=y0, y1=y1, mask=None if s.mask is None else dict(path=s.mask, sha256=_sha256(s.mask)),
                 pixels=N_R),
        dark=dark_info, bin=s.bin,
        background=dict(source=bg_src, frames=[int(b0), int(b1)], median_frames=[int(m0), int(b1)]),
        bad_pixels=dict(total=int(bad.sum()), hot=int((hot & mask).sum()), noisy=int((noisy & mask).sum()),
                        dead=int((dead & mask).sum()), stuck_saturated=int((stuck & mask).sum()),
                        hot_sigma=s.hot_sigma, dead_ratio=s.dead_ratio, unreplaced=fixer.orphans),
        saturation=dict(level_DN=L if math.isfinite(L) else None, source=L_src, handling=s.saturated,
                        frames=[dict(frame=int(i), t_s=float(t[i]), pixels=int(nsat[i]), deficit_scale_DN=float(defi[i]))
                                for i in np.flatnonzero(flagged)]),
        time=dict(fps=fps, exposure_s=e, exposure_source=e_src, frame0_time_s=t0rec, frame0_source=t0_src,
                  stamp="exposure centre", zero=zero),
        noise_model=noise,
        settings={k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(s).items()},
        rows=int(keep.sum()), frames_read=int(nF),
        columns=dict(time_s="s from the time zero (exposure centre)", intensity="DN summed over the ROI",
                     sigma="DN, one standard deviation (noise model)" if s.sigma else None),
    )
    com = []
    if synthetic:
        com.append("SYNTHETIC input: the camera record says it was rendered from a simulation (not measured data).")
    com += [f"pixel-intensity curve written by diffsph curve {__version__} from a {rec.kind} record",
            "libraries: " + ", ".join(f"{k} {v}" for k, v in prov["libraries"].items())]
    if len(files) <= 8:
        com += [f"input {f['path']} ({f['bytes']} bytes) sha256 {f['sha256']}" for f in files]
    else:
        hh = hashlib.sha256("".join(f["sha256"] for f in files).encode()).hexdigest()
        com.append(f"input: {len(files)} files {files[0]['path']} ... {files[-1]['path']}, sha256 of their sha256s "
                   f"{hh} (each file's hash in the sidecar JSON)")
    com += [f"record: {nF} frames of {W}x{H} pixels, {desc['dtype']}, saturation level {L:g} DN ({L_src})",
            f"time: fps {fps:g}, exposure {e:g} s ({e_src}), frame 0 starts at {t0rec:.9g} s ({t0_src}); "
            f"time_s = exposure centre - t_zero, t_zero = {tz:.9g} s ({zero['rule']}"
            + (f" of sensor {s.sensor} in {s.reflection_from}, half-rise arrival" if zero["rule"] == "reflection" else "")
            + ")",
            f"roi: columns {x0}:{x1}, rows {y0}:{y1}" + (f", mask {s.mask}" if s.mask else "") + f", {N_R} pixels, "
            f"bin {s.bin}",
            f"background: median of frames {m0}:{b1} ({bg_src}); dark frame: "
            + (f"{dark_info['frames']} frame(s) from {', '.join(d['path'] for d in dark_info['files'])}" if dark_info else "none"),
            f"bad pixels replaced: {int(bad.sum())} (hot {prov['bad_pixels']['hot']}, noisy {prov['bad_pixels']['noisy']}, "
            f"dead {prov['bad_pixels']['dead']}, stuck {prov['bad_pixels']['stuck_saturated']})",
            "intensity: DN summed over the ROI after dark, bad-pixel and background correction"]
    if s.sigma:
        com.append(f"sigma^2 = max(s_pre^2, N_R read_noise^2) + gain max(I,0) + [saturated] (c delta)^2: s_pre "
                   f"{math.sqrt(s_pre2):.6g} DN from {b1 - b0} background frames, N_R {N_R}, read noise "
                   f"{s.read_noise:g} DN, gain {g:.6g} DN/e- ({gain_info['method']})"
                   + (f", c {s.saturation_inflation:g}" if s.saturated == "inflate" else ""))
    nflag = int(flagged.sum())
    com.append(f"saturated frames: {nflag} (handling: {s.saturated}"
               + (", dropped from the rows" if s.saturated == "drop" else
                  ", sigma raised" if s.saturated == "inflate" and s.sigma else ", listed only") + ")")
    for i in np.flatnonzero(flagged):
        com.append(f"saturated frame {int(i)} t_s {t[i]:.9g}: {int(nsat[i])} pixels, deficit scale {defi[i]:.6g} DN")
    sig = None if sigma is None else sigma[keep]
    return CurveResult(t[keep], I[keep], sig, idx[keep], com, prov)


def write_curve(out, res: CurveResult, json_out=None) -> tuple[str, str]:
    """Write the CSV (with the ``#`` provenance lines) and the sidecar JSON, both atomically: on any
    failure neither is left behind."""
    out = os.fspath(out)
    json_out = json_out or (os.path.splitext(out)[0] + ".json")

    with atomic_path(json_out, ".json") as tj:
        with open(tj, "w", encoding="utf-8") as fh:
            fh.write(dumps(res.provenance, indent=1) + "\n")
        write_curve_csv(out, res.t, res.y, res.sigma, comments=res.comments)
    return out, json_out
