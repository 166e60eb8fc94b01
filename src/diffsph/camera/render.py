r"""``diffsph render``: a synthetic camera filming a reactive run's cloud through the window section.

Everything it writes is SYNTHETIC (rendered from a simulation) and says so: in the TIFF's
description, in ``truth.json`` and in the README of any shipped record.

Scene model
-----------
The 1-D run gives, per cloud parcel ``j`` (ordered by identity), its position ``x_j(t)`` [m], burn
rate ``r_j(t) = k_j m_j`` [kg/(m^2 s)] and temperature ``T_j(t)`` [K] (:func:`parcel_histories`).
A parcel is a slab across the tube: its light is spread uniformly over the tube's height ``h`` and
depth ``d`` (the 1-D model says nothing about the transverse distribution). Its emitted power is

.. math:: w_j = r_j \quad(\texttt{burn\_rate}), \qquad w_j = r_j\,W(T_j)\quad(\texttt{burn\_rate\_rad}),

``W`` the weight of :func:`diffsph.burn.observable.parcel_intensity` (the fitter's two observables, so that the sum of
the light over the frame is the fitter's model intensity).

Camera: a pinhole at distance ``Z0`` (``--camera-distance``) from the tube's mid-plane, looking along
the depth axis, centred on the field of view ``[X0, X1]`` (``--x-range``; default the last 110 mm of
the tube and 10 mm past the end wall, so blurred light is not cut off at the frame's edge). A point at
depth ``z`` (``|z| <= d/2``) is imaged with magnification ``M(z) = Z0 / (Z0 - z)`` relative to the
mid-plane (the cloud's depth spread: near parcels look larger and farther from the axis); ``n_z``
depth samples (``--depth-samples``, midpoint rule) integrate over ``z``. Columns ``c`` (x along the
tube) and rows ``r`` (the tube's height, row 0 on top) have pitch ``p = (X1 - X0) / W_px`` at the
mid-plane. With ``u = (x_c + (x - x_c) M - X0)/p`` the continuous column coordinate, a Gaussian
point-spread function of ``sigma_psf`` pixels (``--psf``), integrated over each pixel so that no
light is created or lost inside the frame:

.. math::

    C_c(u) = \Phi\Big(\frac{c + 1 - u}{\sigma}\Big) - \Phi\Big(\frac{c - u}{\sigma}\Big),\qquad
    R_r(a, b) = \frac{\sigma}{b - a}\big[G(\tfrac{b-r}{\sigma}) - G(\tfrac{b-r-1}{\sigma})
                - G(\tfrac{a-r}{\sigma}) + G(\tfrac{a-r-1}{\sigma})\big]

(``G(s) = s Phi(s) + phi(s)``, the antiderivative of the normal CDF ``Phi``; ``[a, b]`` the rows the
tube's height covers at depth ``z``). Frame ``i`` integrates the light over its exposure
``[t_i, t_i + e]``, ``t_i = t_first + i / fps``, with ``n_s`` sub-samples (``--subsamples``, midpoint
rule) of the histories, linearly interpolated in time:

.. math:: \mu_{i,rc} = \kappa \sum_{s, k, j} \frac{e}{n_s n_z}\, w_j(\tau_s)\, R_r(a_k, b_k)\, C_c(u_{jk}(\tau_s))
          + \mathrm{glow}_{rc}

``kappa`` [DN per kg/m^2] scales the brightest noiseless pixel of the record to ``--peak-dn`` above the
background (> full scale: saturated frames). The background glow (``--glow``, ``--glow-floor``) is a
constant Gaussian spot (a window reflection) plus a floor. The sensor (:mod:`.noise`) adds shot,
read and fixed-pattern noise, hot and dead pixels, and clips at the bit depth.

The truth (``truth.json``): the run, its burn parameters, every camera setting, the seed, and per
frame the exposure times, the noiseless frame intensity ``(1/e) int sum_j w_j dt`` [kg/(m^2 s)] (the
fitter's model curve for this frame), the share of it inside the frame, the run's own record
(``burn_rate``/``burn_rate_rad``) averaged over the exposure (the fitter's rule), and the number of
saturated pixels.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import shutil
import sys
import tempfile
from typing import Optional

import numpy as np

# diffsph-internal imports of this module (re-point these at merge)
from ..base.atomic import umask as _umask
from ..base.errors import DiffsphError
from ..base.text import dumps
from ..burn.observable import parcel_intensity
from ..io.export import export_sensors, write_csv
from ..io.runfile import read_result

from .noise import Sensor
from .readers import library_versions, require

__all__ = ["RenderSettings", "parcel_histories", "render", "OBSERVABLES", "SYNTHETIC_NOTE"]

OBSERVABLES = ("burn_rate", "burn_rate_rad")
SYNTHETIC_NOTE = ("SYNTHETIC camera record rendered by diffsph render from a simulation of the cloud; "
                  "not measured data")


@dataclasses.dataclass
class RenderSettings:
    """Every setting of ``diffsph render`` (the flags of the same names; see the module docstring)."""

    fps: float = 20_000.0
    exposure: float = 40e-6
    t_first: Optional[float] = None      # s on the simulation clock; default: reflection - t_before
    t_before: float = 1.5e-3             # default start: this long before the reflection
    n_frames: Optional[int] = None       # default: until the histories end
    x_range: Optional[tuple] = None      # (X0, X1) m; default (x_max - 0.110, x_max + 0.010)
    width: int = 120
    height: int = 96
    tube_height: float = 0.083           # m (83 x 83 mm tube, paper sec. 3)
    tube_depth: float = 0.083
    camera_distance: float = 1.0         # m
    depth_samples: int = 5
    psf: float = 1.0                     # px
    subsamples: Optional[int] = None     # default: one per history interval in an exposure (<= 64)
    observable: str = "burn_rate"
    peak_dn: Optional[float] = None      # default 0.8 x (full scale - black)
    glow: float = 40.0                   # DN, peak of the glow spot
    glow_floor: float = 5.0              # DN
    glow_width: float = 0.25             # of the frame width (Gaussian sigma)
    sensor: Sensor = dataclasses.field(default_factory=Sensor)
    seed: int = 0
    format: str = "tiff"                 # tiff | png
    compression: str = "none"            # tiff: none | zlib
    progress: bool = False


def parcel_histories(data: dict):
    """Per-parcel histories of a reactive run: ``(t (n,), x (n, M), rate (n, M), T (n, M))`` in
    s, m, kg/(m^2 s) (``k_j m_j``) and K, ordered by parcel identity.

    * Exact: the records ``parcel_x``, ``parcel_rate``, ``parcel_T`` (written by a run with
      ``run.parcel_records = true``) at the record times ``t``.
    * **APPROXIMATE fallback** (runs without those records), on the record times ``t``:

      - the cloud's *total* rate is the run's own record ``burn_rate`` (exact: the fitter's observable);
      - its *share per parcel* comes from the snapshots ``dust_m`` (re-ordered by ``dust_pid``; the
        stepper sorts the cloud along x): the mass a parcel lost between consecutive snapshots,
        ``(m_k - m_{k+1}) / (t_{k+1} - t_k)``, is its mean rate over that interval, placed at the
        interval's midpoint and interpolated linearly to the record times; ``share_j = rate_j /
        sum_l rate_l``, so ``rate_j(t) = burn_rate(t) share_j(t)`` sums to the record exactly;
      - ``x_j`` and ``T_j``: the snapshots, interpolated linearly to the record times.

      So the frames' summed light is the run's own curve; where the light sits (and the
      ``(T_d/1000 K)^4`` weighting of ``burn_rate_rad``, applied to these ``T_j``) is approximate,
      to second order in the snapshot spacing. Needs many snapshots (``--set run.n_snapshots=...``:
      a spacing well below the exposure). Without a ``burn_rate`` record the snapshot rates are used
      as they are (approximate totals as well).
    """
    rec, snap = data.get("records", {}), data.get("snapshots", {})
    if all(k in rec for k in ("parcel_x", "parcel_rate", "parcel_T")):
        return (np.asarray(rec["t"], float), np.asarray(rec["parcel_x"], float),
                np.asarray(rec["parcel_rate"], float), np.asarray(rec["parcel_T"], float))
    need = ("dust_x", "dust_m", "dust_T", "dust_pid")
    missing = [k for k in need if k not in snap]
    if missing:
        raise DiffsphError(f"{data.get('path')}: no parcel histories (no records parcel_x/parcel_rate/parcel_T and no "
                           f"snapshots {', '.join(missing)}): render needs a run with a particle cloud")
    ts = np.asarray(snap["t"], float)
    if len(ts) < 3:
        raise DiffsphError(f"{data.get('path')}: {len(ts)} snapshot(s); the fallback parcel histories need many "
                           "(--set run.n_snapshots=...)")
    order = np.argsort(np.asarray(snap["dust_pid"]), axis=1)
    x, m, T = (np.take_along_axis(np.asarray(snap[k], float), order, axis=1) for k in ("dust_x", "dust_m", "dust_T"))
    tm = 0.5 * (ts[1:] + ts[:-1])
    rate_mid = (m[:-1] - m[1:]) / np.diff(ts)[:, None]
    if "burn_rate" not in rec:
        return tm, 0.5 * (x[1:] + x[:-1]), rate_mid, 0.5 * (T[1:] + T[:-1])
    tr = np.asarray(rec["t"], float)
    sel = (tr >= tm[0]) & (tr <= tm[-1])
    t = tr[sel]

    def at(t_src, a):
        k, f = _interp_rows(t_src, t)
        return a[k] * (1 - f) + a[k + 1] * f

    r = np.clip(at(tm, rate_mid), 0.0, None)
    tot = r.sum(axis=1, keepdims=True)
    share = np.divide(r, tot, out=np.zeros_like(r), where=tot > 0)
    rate = share * np.asarray(rec["burn_rate"], float)[sel][:, None]
    return t, at(ts, x), rate, at(ts, T)


def _row_profiles(s: RenderSettings, pitch, z):
    """(n_z, H) pixel-integrated profile of the tube's height band at each depth sample."""
    from jax.scipy.special import ndtr
    import jax.numpy as jnp

    def G(v):
        v = jnp.asarray(v)
        return v * ndtr(v) + jnp.exp(-0.5 * v * v) / math.sqrt(2 * math.pi)

    M = s.camera_distance / (s.camera_distance - z)
    top = 0.5 * s.height * pitch
    a = (top - 0.5 * s.tube_height * M) / pitch
    b = (top + 0.5 * s.tube_height * M) / pitch
    r = np.arange(s.height)[None, :]
    sg = s.psf
    A, Bv = a[:, None], b[:, None]
    prof = sg / (Bv - A) * (G((Bv - r) / sg) - G((Bv - r - 1) / sg) - G((A - r) / sg) + G((A - r - 1) / sg))
    return np.asarray(prof)


class _Columns:
    """Column profiles ``sum_j w_j C_c(u_j)``: the points are deposited on a grid of ``1/F`` pixel
    (``F = 16``: a position error <= 1/32 pixel) reaching ``ceil(6 sigma) + 2`` pixels past both edges,
    then multiplied by the pixel-integrated Gaussian of every grid cell (one matrix, computed once).
    Light from farther outside the frame is not seen (``captured_fraction`` < 1 in the truth)."""

    F = 16

    def __init__(self, W, sigma):
        from jax.scipy.special import ndtr

        self.pad = int(math.ceil(6 * sigma)) + 2
        self.n = (W + 2 * self.pad) * self.F
        uq = -self.pad + (np.arange(self.n) + 0.5) / self.F
        c = np.arange(W)[:, None]
        self.K = np.asarray(ndtr((c + 1 - uq[None, :]) / sigma) - ndtr((c - uq[None, :]) / sigma))  # (W, n)

    def __call__(self, u, w):
        """u, w: (n_s, M, n_z) -> (n_z, W)."""
        nz = u.shape[-1]
        q = np.floor((u + self.pad) * self.F).astype(np.int64)
        ok = (q >= 0) & (q < self.n) & (w != 0)
        flat = q + (np.arange(nz) * self.n)[None, None, :]
        hist = np.bincount(flat[ok], weights=w[ok], minlength=nz * self.n).reshape(nz, self.n)
        return hist @ self.K.T


def _interp_rows(th, t):
    """Indices and weights to interpolate history rows linearly at times ``t``."""
    k = np.clip(np.searchsorted(th, t, side="right") - 1, 0, len(th) - 2)
    f = (t - th[k]) / (th[k + 1] - th[k])
    return k, np.clip(f, 0.0, 1.0)[:, None]


def _exposure_mean(t_rec, I, lo, hi):
    """Mean of the piecewise-linear record over ``[lo, hi]`` (the fitter's exposure rule,
    :func:`diffsph.fit.experiment.sample_curve`: cumulative trapezoid, differenced)."""
    C = np.concatenate([[0.0], np.cumsum(0.5 * (I[1:] + I[:-1]) * np.diff(t_rec))])
    return (np.interp(hi, t_rec, C) - np.interp(lo, t_rec, C)) / (hi - lo)


def _sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _prepare_out(out):
    out = os.path.abspath(os.fspath(out))
    parent = os.path.dirname(out)
    if not os.path.isdir(parent):
        raise DiffsphError(f"--out {out}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise DiffsphError(f"--out {out}: directory {parent} is not writable")
    if os.path.exists(out) and (not os.path.isdir(out) or os.listdir(out)):
        raise DiffsphError(f"--out {out}: exists and is not an empty directory")
    return out


def render(run_path, out, s: RenderSettings) -> dict:
    """Render ``run_path`` (a reactive run file) into the directory ``out`` (created atomically: a
    temporary directory beside it, renamed at the end; nothing is left on failure). Returns the truth."""
    from .. import __version__

    if s.observable not in OBSERVABLES:
        raise DiffsphError(f"--observable must be one of {', '.join(OBSERVABLES)}, got {s.observable!r}")
    if s.format not in ("tiff", "png"):
        raise DiffsphError(f"--format must be tiff or png, got {s.format!r}")
    if s.compression not in ("none", "zlib"):
        raise DiffsphError(f"--compression must be none or zlib, got {s.compression!r}")
    for name in ("fps", "exposure", "tube_height", "tube_depth", "camera_distance", "psf"):
        if not getattr(s, name) > 0:
            raise DiffsphError(f"--{name.replace('_', '-')} must be > 0, got {getattr(s, name)}")
    for name in ("width", "height", "depth_samples", "subsamples"):
        if getattr(s, name) is not None and int(getattr(s, name)) < 1:
            raise DiffsphError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(s, name)}")
    if s.exposure > 1.0 / s.fps * (1 + 1e-9):
        raise DiffsphError(f"--exposure {s.exposure:g} s is longer than the frame interval 1/fps = {1 / s.fps:g} s")
    if not 1 <= s.sensor.bit_depth <= 16:
        raise DiffsphError(f"--bit-depth must be 1..16, got {s.sensor.bit_depth}")
    if s.camera_distance <= 0.5 * s.tube_depth:
        raise DiffsphError("--camera-distance must exceed half the tube depth")
    out = _prepare_out(out)
    tifffile = require("tifffile", "writing TIFF stacks") if s.format == "tiff" else None
    iio = require("imageio.v3", "writing PNG images") if s.format == "png" else None

    data = read_result(run_path)
    cfg, summ = data["config"], data["summary"]
    th, xh, rh, Th = parcel_histories(data)
    exact = "parcel_rate" in data["records"]
    dt_h = float(np.max(np.diff(th)))
    dt_snap = float(np.max(np.diff(np.asarray(data["snapshots"]["t"], float)))) if not exact else dt_h
    if not exact and dt_snap > s.exposure:
        n_need = int(math.ceil(float(summ.get("t_end_s", th[-1])) / (0.25 * s.exposure)))
        raise DiffsphError(f"{run_path}: snapshots every {dt_snap:.3g} s, longer than the exposure {s.exposure:g} s: the "
                           f"approximate per-parcel histories need more (rerun with --set run.n_snapshots={n_need})")
    if not np.any(rh > 0):
        raise DiffsphError(f"{run_path}: the cloud never burns (all parcel burn rates are 0): nothing to film; "
                           "render a reactive run")
    t_ref = summ.get("t_reflection_s")
    if s.t_first is not None:
        t_first = float(s.t_first)
    elif t_ref is not None:
        t_first = float(t_ref) - s.t_before
    else:
        t_first = float(th[0])
    n_max = int(math.floor((th[-1] - t_first - s.exposure) * s.fps + 1e-9)) + 1
    n = int(s.n_frames) if s.n_frames is not None else n_max
    if t_first < th[0] or n < 1 or n > n_max:
        raise DiffsphError(f"frames from {t_first:.6g} s for {n} frames lie outside the run's parcel histories "
                           f"[{th[0]:.6g}, {th[-1]:.6g}] s (at most {max(n_max, 0)} frames from there)")
    x_max = float(cfg["domain"]["x_max"])
    X0, X1 = s.x_range if s.x_range is not None else (x_max - 0.110, x_max + 0.010)
    if not X0 < X1:
        raise DiffsphError(f"--x-range needs X0 < X1, got {X0}:{X1}")
    W, H = int(s.width), int(s.height)
    pitch = (X1 - X0) / W
    xc = 0.5 * (X0 + X1)
    nz = int(s.depth_samples)
    z = (np.arange(nz) + 0.5) / nz * s.tube_depth - 0.5 * s.tube_depth
    Mz = s.camera_distance / (s.camera_distance - z)
    rows = _row_profiles(s, pitch, z)                       # (nz, H)
    cols = _Columns(W, s.psf)
    ns = int(s.subsamples) if s.subsamples is not None else int(min(64, max(4, math.ceil(s.exposure / dt_h))))
    e = float(s.exposure)

    def light(i):
        """Noiseless light of frame i before kappa: (H, W) [kg/m^2], and (1/e) int sum w dt."""
        tau = t_first + i / s.fps + (np.arange(ns) + 0.5) / ns * e
        k, f = _interp_rows(th, tau)
        xs = xh[k] * (1 - f) + xh[k + 1] * f
        rs = rh[k] * (1 - f) + rh[k + 1] * f
        if s.observable != "burn_rate":
            Ts = Th[k] * (1 - f) + Th[k + 1] * f
            rs = parcel_intensity(rs, Ts, s.observable)
        w = rs * (e / ns)                                   # (ns, M) kg/m^2 per sub-sample
        u = (xc + (xs[..., None] - xc) * Mz[None, None, :] - X0) / pitch    # (ns, M, nz)
        ww = np.broadcast_to(w[..., None] / nz, u.shape).copy()
        C = cols(u, ww)                                     # (nz, W)
        img = np.einsum("zr,zc->rc", rows, C)
        return img, float(np.sum(w) / e)

    # pass 1: noiseless, for kappa (brightest pixel) and the truth
    true_I = np.empty(n)
    captured = np.empty(n)
    peak = 0.0
    from tqdm import tqdm

    for i in tqdm(range(n), desc="diffsph render (scale)", unit="frame", file=sys.stderr, disable=not s.progress,
                  leave=False):
        img, Ii = light(i)
        true_I[i] = Ii
        captured[i] = float(img.sum() / (Ii * e)) if Ii > 0 else 1.0
        peak = max(peak, float(img.max()))
    if not peak > 0:
        raise DiffsphError(f"{run_path}: no light in the rendered frames (the cloud does not burn between "
                           f"{t_first:.6g} and {t_first + n / s.fps:.6g} s, or burns outside --x-range {X0}:{X1})")
    sensor = s.sensor
    peak_dn = s.peak_dn if s.peak_dn is not None else 0.8 * (sensor.full_scale - sensor.black)
    kappa = float(peak_dn / peak)
    cc, rr = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    glow = s.glow_floor + s.glow * np.exp(-((cc - 0.3 * W) ** 2 + (rr - 0.5 * H) ** 2) / (2 * (s.glow_width * W) ** 2))
    rng = np.random.default_rng(s.seed)
    pattern = sensor.pattern((H, W), rng)

    t_start = t_first + np.arange(n) / s.fps
    rec = data["records"]
    rec_name = s.observable
    rec_I = (_exposure_mean(np.asarray(rec["t"], float), np.asarray(rec[rec_name], float), t_start, t_start + e)
             if rec_name in rec else None)

    parent = os.path.dirname(out)
    tmp = tempfile.mkdtemp(prefix=f".{os.path.basename(out)}.", dir=parent)
    nsat = np.zeros(n, int)
    try:
        files = []
        desc = json.dumps(dict(SYNTHETIC=SYNTHETIC_NOTE, generator="diffsph render", fps=s.fps, exposure_s=e,
                               bit_depth=sensor.bit_depth, t_first_s=t_first))
        bar = tqdm(total=n, desc="diffsph render", unit="frame", file=sys.stderr, disable=not s.progress, leave=False)
        if s.format == "tiff":
            path = os.path.join(tmp, "frames.tif")
            files.append("frames.tif")
            with tifffile.TiffWriter(path) as tw:
                for i in range(n):
                    img, _ = light(i)
                    fr = sensor.expose(glow + kappa * img, pattern, rng)
                    nsat[i] = int(np.sum((fr >= sensor.full_scale) & ~pattern.hot))
                    tw.write(fr, contiguous=s.compression == "none", description=desc if i == 0 else None, metadata=None,
                             compression=None if s.compression == "none" else "zlib")
                    bar.update(1)
        else:
            for i in range(n):
                img, _ = light(i)
                fr = sensor.expose(glow + kappa * img, pattern, rng)
                nsat[i] = int(np.sum((fr >= sensor.full_scale) & ~pattern.hot))
                name = f"frame_{i:05d}.png"
                iio.imwrite(os.path.join(tmp, name), fr)
                files.append(name)
                bar.update(1)
        bar.close()
        # the pressure record on the same (simulation) clock, for the reflection time
        header, columns = export_sensors(data, None)
        with open(os.path.join(tmp, "sensors.csv"), "w", encoding="utf-8") as fh:
            write_csv(fh, header, columns)  # exactly what `diffsph export RUN.h5 --sensors` writes
        burn = cfg.get("burn", {})
        truth = dict(
            SYNTHETIC=SYNTHETIC_NOTE, synthetic=True, generator="diffsph render", diffsph_version=__version__,
            libraries=library_versions(),
            run=dict(path=os.fspath(run_path), sha256=_sha256(run_path), scene=cfg["scene"]["name"],
                     t_reflection_s=t_ref, burn=burn),
            true_parameters={k: burn.get(k) for k in ("model", "K", "c2", "Ea2", "T_ign", "Ea1", "Z_hyb", "ignition",
                                                      "width")},
            parcel_histories="records (exact)" if exact else
            f"APPROXIMATE fallback: total rate from the burn_rate record, its share per parcel, x and T from snapshots "
            f"every {dt_snap:.3g} s",
            subsamples=ns,
            observable=s.observable, seed=s.seed,
            camera={**{k: v for k, v in dataclasses.asdict(s).items() if k not in ("sensor", "progress")},
                    "x_range": [X0, X1], "pixel_pitch_m": pitch, "t_first_s": t_first, "n_frames": n,
                    "peak_dn": peak_dn, "kappa_DN_per_kg_m2": kappa, "sensor": dataclasses.asdict(sensor)},
            files=files, sensors_csv="sensors.csv",
            frames=dict(
                exposure_start_s=t_start, exposure_centre_s=t_start + e / 2,
                exposure_centre_from_reflection_s=(t_start + e / 2 - t_ref) if t_ref is not None else None,
                intensity_true=true_I, captured_fraction=captured,
                noiseless_sum_DN=kappa * e * true_I * captured,
                intensity_records=rec_I, saturated_pixels=nsat),
            hot_pixels=int(pattern.hot.sum()), dead_pixels=int(pattern.dead.sum()),
            units=dict(intensity_true="kg/(m^2 s), weighted by (T_d/1000 K)^4 for burn_rate_rad: the exposure mean of "
                       "the cloud's summed emission", noiseless_sum_DN="DN above background"),
        )
        with open(os.path.join(tmp, "truth.json"), "w", encoding="utf-8") as fh:
            fh.write(dumps(truth, indent=1) + "\n")
        os.chmod(tmp, 0o777 & ~_umask())
        if os.path.isdir(out):
            os.rmdir(out)
        os.replace(tmp, out)
    except OSError as e:
        shutil.rmtree(tmp, ignore_errors=True)
        raise DiffsphError(f"cannot write {out}: {e}") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return truth
