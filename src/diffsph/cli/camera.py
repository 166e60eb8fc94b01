"""The ``diffsph curve`` and ``diffsph render`` verbs (camera record <-> intensity curve).

    diffsph curve FRAMES... --out curve.csv [--roi x0:x1,y0:y1 | --mask M.png] [--background A:B]
                  [--dark D.tif] [--fps F --exposure E --frame0-time T0]
                  [--zero-frame N | --zero-time T | --reflection-from sensors.csv --sensor S8] ...
    diffsph render RUN.h5 --out frames/ [--fps F --exposure E --bit-depth B --seed S] ...

The work is in :mod:`diffsph.camera` (docstrings there carry the math); this module only maps flags
to settings. Errors are one line, exit 2, and no output file is left behind.
"""
from __future__ import annotations

import os
import sys

from ..base.errors import DiffsphError
from .common import UsageError, check_out


def _float_pair(text, flag):
    try:
        a, b = (float(v) for v in text.split(":"))
    except ValueError:
        raise UsageError(f"{flag} must be A:B (numbers), got {text!r}") from None
    return a, b


def _gain(text):
    if text == "auto":
        return "auto"
    try:
        return float(text)
    except ValueError:
        raise UsageError(f"--gain must be auto or a number (DN per electron), got {text!r}") from None


# ------------------------------------------------------------------------------------------- curve


def add_curve_arguments(p):
    p.add_argument("frames", nargs="+", metavar="FRAMES",
                   help="the record: a TIFF stack or sequence, PNG/JPEG files, a video, a Photron .cih/.mraw, "
                        "or a directory of image files")
    p.add_argument("--out", required=True, metavar="CURVE.csv", help="the curve (CSV; a sidecar .json beside it)")
    p.add_argument("--json", dest="json_out", metavar="FILE.json", help="sidecar JSON path (default: --out with .json)")
    g = p.add_argument_group("record")
    g.add_argument("--format", default="auto", choices=("auto", "tiff", "image", "video", "mraw"),
                   help="reader (default: by file extension)")
    g.add_argument("--channel", default="mean", choices=("mean", "red", "green", "blue"),
                   help="colour frames: grey as the mean of R, G, B or one channel (default mean)")
    g.add_argument("--bit-depth", type=int, help="significant bits per pixel (default: from the record); sets the "
                   "saturation level 2**bits - 1, e.g. 12 for 12-bit data in 16-bit files")
    g.add_argument("--saturation-level", type=float, metavar="DN", help="pixel value counted as saturated "
                   "(default 2**bit_depth - 1)")
    g = p.add_argument_group("region and corrections")
    g.add_argument("--roi", metavar="x0:x1,y0:y1", help="region of interest: columns x0..x1-1, rows y0..y1-1 "
                   "(0-based; default: the whole frame, or the mask's bounding box)")
    g.add_argument("--mask", metavar="MASK.png", help="mask image of the frame's size: pixels != 0 are counted")
    g.add_argument("--background", default="auto", metavar="A:B|auto",
                   help="pre-ignition frames A..B-1 for the background median and the noise floor (default auto: "
                        "the frames whose exposure ends before time zero)")
    g.add_argument("--background-max", type=int, default=32, metavar="N",
                   help="median over at most the last N background frames (memory; default 32)")
    g.add_argument("--ignition-fraction", type=float, default=0.02, metavar="F",
                   help="a background frame above the window's median by this share of the peak light (and by "
                        "--ignition-sigma robust scatter units) is an error (default 0.02)")
    g.add_argument("--ignition-sigma", type=float, default=5.0, metavar="K", help="see --ignition-fraction (default 5)")
    g.add_argument("--max-bad-fraction", type=float, default=0.05, metavar="F",
                   help="more bad pixels than this share of the ROI is an error (default 0.05)")
    g.add_argument("--dark", nargs="+", default=[], metavar="DARK", help="dark frame(s) (lens capped), averaged and "
                   "subtracted")
    g.add_argument("--hot-sigma", type=float, default=8.0, metavar="K", help="bad-pixel threshold in robust "
                   "standard deviations (default 8)")
    g.add_argument("--dead-ratio", type=float, default=0.1, metavar="R", help="a pixel whose temporal noise is below "
                   "R x the median is dead (default 0.1)")
    g.add_argument("--bin", type=int, default=1, metavar="B", help="sum B x B pixel blocks before the background "
                   "median (default 1: none)")
    g.add_argument("--saturated", default="inflate", choices=("inflate", "drop", "flag"),
                   help="frames with saturated pixels: raise their sigma (default), drop them, or only list them")
    g.add_argument("--saturation-inflation", type=float, default=1.0, metavar="C",
                   help="inflate: sigma^2 += (C x light the saturated pixels recorded above background)^2 (default 1)")
    g = p.add_argument_group("time axis (rows are exposure centres)")
    g.add_argument("--fps", type=float, help="frame rate [1/s] (default: from the record)")
    g.add_argument("--exposure", type=float, metavar="S", help="exposure [s] (default: from the record, else 1/fps)")
    g.add_argument("--frame0-time", type=float, metavar="S", help="start of frame 0's exposure on the record clock "
                   "(trigger/sensor clock) [s] (default: MRAW Start Frame / fps, else 0)")
    z = g.add_mutually_exclusive_group()
    z.add_argument("--zero-frame", type=float, metavar="N", help="time zero at frame N's exposure centre")
    z.add_argument("--zero-time", type=float, metavar="S", help="time zero at this record-clock time (default 0: "
                   "the trigger)")
    z.add_argument("--reflection-from", metavar="SENSORS.csv", help="time zero at the shock's arrival at --sensor in "
                   "this pressure CSV (diffsph export RUN.h5 --sensors), the fitter's half-rise rule")
    g.add_argument("--sensor", default="S8", help="sensor of --reflection-from (default S8, the end wall)")
    g.add_argument("--p-before", type=float, metavar="PA", help="pre-shock pressure for the half-rise rule "
                   "(default: the trace's first value)")
    g = p.add_argument_group("noise model (sigma)")
    g.add_argument("--gain", type=_gain, default="auto", metavar="G|auto",
                   help="camera gain [DN per photo-electron] for the shot noise; auto: photon-transfer fit over the "
                        "background frames (default)")
    g.add_argument("--read-noise", type=float, default=0.0, metavar="DN",
                   help="read noise per pixel [DN rms], a floor under the measured scatter (default 0)")
    g.add_argument("--no-sigma", action="store_true", help="write time_s,intensity only")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def run_curve(args) -> int:
    from ..camera.extract import CurveSettings, extract_curve, parse_roi, write_curve

    out = check_out(args.out)
    json_out = args.json_out or os.path.splitext(os.fspath(out))[0] + ".json"
    check_out(json_out, "--json")
    if os.path.abspath(json_out) == os.path.abspath(os.fspath(out)):
        raise UsageError("--json must differ from --out")
    s = CurveSettings(
        fmt=args.format, channel=args.channel, roi=parse_roi(args.roi) if args.roi else None, mask=args.mask,
        background=args.background, background_max=args.background_max, dark=tuple(args.dark),
        hot_sigma=args.hot_sigma, dead_ratio=args.dead_ratio, bin=args.bin, bit_depth=args.bit_depth,
        saturation_level=args.saturation_level, saturated=args.saturated,
        saturation_inflation=args.saturation_inflation, fps=args.fps, exposure=args.exposure,
        frame0_time=args.frame0_time, zero_frame=args.zero_frame, zero_time=args.zero_time,
        reflection_from=args.reflection_from, sensor=args.sensor, p_before=args.p_before, gain=args.gain,
        read_noise=args.read_noise, sigma=not args.no_sigma, ignition_sigma=args.ignition_sigma,
        ignition_fraction=args.ignition_fraction, max_bad_fraction=args.max_bad_fraction,
        progress=not args.no_progress and sys.stderr.isatty())
    res = extract_curve(args.frames, s)
    try:
        write_curve(out, res, json_out)
    except OSError as e:
        raise DiffsphError(f"cannot write {out}: {e}") from None
    p = res.provenance
    sat = len(p["saturation"]["frames"])
    sys.stdout.write(f"wrote {out} ({len(res.t)} rows from {p['frames_read']} frames; {sat} saturated"
                     f"{', dropped' if args.saturated == 'drop' and sat else ''}) and {json_out}\n")
    return 0


# ------------------------------------------------------------------------------------------ render


def add_render_arguments(p):
    p.add_argument("run", metavar="RUN.h5", help="a reactive run file (diffsph run ... --out RUN.h5) with parcel "
                   "histories (or many snapshots: --set run.n_snapshots=...)")
    p.add_argument("--out", required=True, metavar="DIR", help="new (or empty) directory for the frames, truth.json "
                   "and sensors.csv")
    g = p.add_argument_group("camera")
    g.add_argument("--fps", type=float, default=20_000.0, help="frame rate [1/s] (default 20000)")
    g.add_argument("--exposure", type=float, default=40e-6, metavar="S", help="exposure [s] (default 40e-6)")
    g.add_argument("--t-first", type=float, metavar="S", help="start of frame 0's exposure on the simulation clock "
                   "(default: the reflection minus --t-before)")
    g.add_argument("--t-before", type=float, default=1.5e-3, metavar="S", help="default start before the reflection "
                   "[s] (default 1.5e-3)")
    g.add_argument("--frames", dest="n_frames", type=int, metavar="N", help="number of frames (default: to the end "
                   "of the run)")
    g.add_argument("--bit-depth", type=int, default=12, help="bits per pixel (default 12; stored in 16-bit files)")
    g.add_argument("--peak-dn", type=float, metavar="DN", help="brightest noiseless pixel above background "
                   "(default 0.8 x (full scale - black); larger values saturate)")
    g.add_argument("--gain", type=float, default=0.25, metavar="G", help="DN per photo-electron (default 0.25)")
    g.add_argument("--read-noise", type=float, default=2.5, metavar="DN", help="read noise [DN rms] (default 2.5)")
    g.add_argument("--black", type=float, default=100.0, metavar="DN", help="black level (default 100)")
    g.add_argument("--prnu", type=float, default=0.01, help="pixel response non-uniformity, relative rms (default 0.01)")
    g.add_argument("--dsnu", type=float, default=1.5, metavar="DN", help="offset non-uniformity [DN rms] (default 1.5)")
    g.add_argument("--hot-fraction", type=float, default=1e-3, help="share of hot pixels (default 1e-3)")
    g.add_argument("--dead-fraction", type=float, default=2e-4, help="share of dead pixels (default 2e-4)")
    g.add_argument("--glow", type=float, default=40.0, metavar="DN", help="background glow spot peak [DN] (default 40)")
    g.add_argument("--glow-floor", type=float, default=5.0, metavar="DN", help="uniform background [DN] (default 5)")
    g.add_argument("--noiseless", action="store_true", help="no shot, read or fixed-pattern noise, no hot/dead pixels")
    g.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    g = p.add_argument_group("optics and scene")
    g.add_argument("--x-range", metavar="X0:X1", help="field of view along the tube [m] (default: x_max - 0.11 : "
                   "x_max + 0.01)")
    g.add_argument("--width", type=int, default=120, help="columns (default 120)")
    g.add_argument("--height", type=int, default=96, help="rows (default 96)")
    g.add_argument("--tube-height", type=float, default=0.083, metavar="M", help="tube height [m] (default 0.083)")
    g.add_argument("--tube-depth", type=float, default=0.083, metavar="M", help="tube depth [m] (default 0.083)")
    g.add_argument("--camera-distance", type=float, default=1.0, metavar="M", help="pinhole to mid-plane [m] "
                   "(default 1.0)")
    g.add_argument("--depth-samples", type=int, default=5, help="depth quadrature points (default 5)")
    g.add_argument("--psf", type=float, default=1.0, metavar="PX", help="Gaussian point-spread sigma [pixels] "
                   "(default 1.0)")
    g.add_argument("--subsamples", type=int, help="history samples per exposure (default: one per history interval, "
                   "4..64)")
    g.add_argument("--observable", default="burn_rate", choices=("burn_rate", "burn_rate_rad"),
                   help="parcel emission: burn rate, or burn rate x (T_d/1000 K)^4 (default burn_rate)")
    g = p.add_argument_group("output")
    g.add_argument("--format", default="tiff", choices=("tiff", "png"), help="TIFF stack (default) or PNG sequence")
    g.add_argument("--compression", default="none", choices=("none", "zlib"), help="TIFF compression (default none)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def run_render(args) -> int:
    from ..camera.noise import Sensor
    from ..camera.render import RenderSettings, render

    sensor = Sensor(bit_depth=args.bit_depth, gain=args.gain, read_noise=args.read_noise, black=args.black,
                    prnu=args.prnu, dsnu=args.dsnu, hot_fraction=args.hot_fraction,
                    dead_fraction=args.dead_fraction, noiseless=args.noiseless)
    for name in ("gain", "read_noise", "prnu", "dsnu", "hot_fraction", "dead_fraction", "black", "glow", "glow_floor"):
        if getattr(args, name) < 0:
            raise UsageError(f"--{name.replace('_', '-')} must be >= 0")
    if args.gain == 0 and not args.noiseless:
        raise UsageError("--gain must be > 0 (use --noiseless for a camera without noise)")
    s = RenderSettings(
        fps=args.fps, exposure=args.exposure, t_first=args.t_first, t_before=args.t_before, n_frames=args.n_frames,
        x_range=_float_pair(args.x_range, "--x-range") if args.x_range else None, width=args.width,
        height=args.height, tube_height=args.tube_height, tube_depth=args.tube_depth,
        camera_distance=args.camera_distance, depth_samples=args.depth_samples, psf=args.psf,
        subsamples=args.subsamples, observable=args.observable, peak_dn=args.peak_dn, glow=args.glow,
        glow_floor=args.glow_floor, sensor=sensor, seed=args.seed, format=args.format, compression=args.compression,
        progress=not args.no_progress and sys.stderr.isatty())
    truth = render(args.run, args.out, s)
    fr = truth["frames"]
    sys.stdout.write(f"wrote {args.out}: {len(fr['exposure_start_s'])} SYNTHETIC frames ({', '.join(truth['files'][:1])}"
                     f"{' ...' if len(truth['files']) > 1 else ''}), truth.json, sensors.csv; "
                     f"{int(sum(1 for v in fr['saturated_pixels'] if v))} frames with saturated pixels (hot pixels aside)\n")
    return 0
