"""Measured intensity curves: loading, validation, windowing and writing.

A *curve* is the camera's scaled pixel intensity ``y_i`` sampled at times
``t_i`` (seconds, strictly increasing), optionally with a one-standard-deviation
uncertainty ``sigma_i > 0`` per sample.  The fitting code compares a simulated
curve ``s(t_i; theta)`` with it (see :mod:`diffsph.fit.loss`).

File formats
------------
CSV
    One header row naming the columns, then one row per sample::

        # comment lines and blank lines are ignored anywhere
        time_s,intensity,sigma
        0.0e+00,0.013,0.002
        ...

    Allowed column names are ``time_s`` and ``intensity`` (both required) and
    ``sigma`` (optional), in any order.  Any other column name is an error
    (a typo such as ``sigma_`` must not silently drop the uncertainties).
HDF5
    1-D datasets ``time_s``, ``intensity`` and optionally ``sigma`` of equal
    length, at the file root or in a group addressed as ``file.h5:/group``.
    Other *datasets* in that group are an error for the same reason; sub-groups
    and attributes are ignored.

Every problem a user can cause raises :class:`CurveError` (a ``ValueError``)
whose message starts with ``<file>:<line>:`` for CSV (1-based physical line)
or ``<file>:<dataset>[<row>]:`` for HDF5 (0-based row), so editors and
terminals can jump to it.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path
from typing import NamedTuple, Optional

import h5py
import numpy as np

from ..base.errors import DiffsphError
from ..base.atomic import atomic_path

__all__ = [
    "CurveError",
    "Curve",
    "N_MIN",
    "load_curve",
    "window",
    "write_curve_csv",
]

#: Minimum number of samples a curve (or a window of it) must keep.
N_MIN = 5

_REQUIRED = ("time_s", "intensity")
_OPTIONAL = ("sigma",)
_KNOWN = _REQUIRED + _OPTIONAL
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_HDF5_SUFFIX = re.compile(r"^(?P<file>.*\.(?:h5|hdf5|hdf|he5))(?::(?P<group>/.*))?$", re.I)


class CurveError(DiffsphError, ValueError):
    """A problem with a curve file or curve arguments.

    A ``ValueError`` and a :class:`diffsph.base.errors.DiffsphError` (so the CLI
    reports it as a one-line user error).

    Attributes
    ----------
    path:
        The file concerned (``str``) or ``None``.
    location:
        ``int`` line number (CSV, 1-based), a string such as ``"/g/sigma[3]"``
        (HDF5) or ``None`` when the problem concerns the whole file.
    reason:
        The message without the location prefix.
    """

    def __init__(self, reason: str, path=None, location=None):
        self.path = None if path is None else os.fspath(path)
        self.location = location
        self.reason = reason
        prefix = ""
        if self.path is not None:
            prefix = self.path
            if location is not None:
                prefix = f"{prefix}:{location}"
            prefix += ": "
        super().__init__(prefix + reason)

    @property
    def line(self) -> Optional[int]:
        """The CSV line number, or ``None``."""
        return self.location if isinstance(self.location, int) else None


class Curve(NamedTuple):
    """A measured curve.

    Fields
    ------
    t : ndarray (n,), float64
        Sample times in seconds, strictly increasing (after
        ``time_reference_shift`` has been added).
    y : ndarray (n,), float64
        Scaled pixel intensity (arbitrary units; only its shape matters to the
        scale-free loss).
    sigma : ndarray (n,) or None
        One-sigma uncertainty of ``y`` (> 0), or ``None`` if unknown.
    source : str
        Where the curve came from (path, with ``:/group`` for HDF5).
    """

    t: np.ndarray
    y: np.ndarray
    sigma: Optional[np.ndarray]
    source: str

    @property
    def n(self) -> int:
        return int(self.t.shape[0])


# ----------------------------------------------------------------------------
# validation shared by the readers and the writer
# ----------------------------------------------------------------------------

def _validate(t, y, sigma, path, where, whole=None):
    """Check finite values, strictly increasing t, sigma > 0 and n >= N_MIN.

    ``where(column, i)`` returns the location (line number or dataset[row]) of
    sample ``i``; ``whole`` is the location used for whole-file problems.
    """
    cols = [("time_s", t), ("intensity", y)]
    if sigma is not None:
        cols.append(("sigma", sigma))
    for name, arr in cols:
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            i = int(bad[0])
            raise CurveError(
                f"{name} is {float(arr[i])!r} (NaN and inf are not allowed)"
                + (f"; {bad.size} non-finite values in this column" if bad.size > 1 else ""),
                path, where(name, i))
    if t.shape[0] >= 2:
        dt = np.diff(t)
        bad = np.flatnonzero(~(dt > 0))
        if bad.size:
            i = int(bad[0]) + 1
            raise CurveError(
                f"time_s must be strictly increasing: {float(t[i])!r} follows {float(t[i - 1])!r}",
                path, where("time_s", i))
    if sigma is not None:
        bad = np.flatnonzero(~(sigma > 0))
        if bad.size:
            i = int(bad[0])
            kind = "zero" if sigma[i] == 0 else "negative"
            raise CurveError(
                f"sigma is {kind} ({float(sigma[i])!r}); uncertainties must be > 0 "
                "(leave the sigma column out if they are unknown)",
                path, where("sigma", i))
    if t.shape[0] < N_MIN:
        raise CurveError(
            f"only {t.shape[0]} data point(s); at least {N_MIN} are needed", path, whole)


# ----------------------------------------------------------------------------
# CSV
# ----------------------------------------------------------------------------

def _read_csv(path: str, shift: float) -> Curve:
    try:
        with open(path, "r", encoding="utf-8-sig", newline="") as fh:
            lines = fh.read().splitlines()
    except UnicodeDecodeError as exc:
        raise CurveError(f"not a UTF-8 text file ({exc.reason})", path) from None

    header = None
    header_line = None
    rows = []  # (line number, [cells])
    for lineno, raw in enumerate(lines, start=1):
        text = raw.strip()
        if not text or text.startswith("#"):
            continue
        cells = [c.strip() for c in text.split(",")]
        if header is None:
            header, header_line = cells, lineno
            _check_header(header, path, lineno)
            continue
        rows.append((lineno, cells))

    if header is None:
        raise CurveError(
            "missing header row: the file is empty; expected 'time_s,intensity[,sigma]'",
            path, 1)

    ncol = len(header)
    col = {name: k for k, name in enumerate(header)}
    data = np.empty((len(rows), ncol), dtype=np.float64)
    for r, (lineno, cells) in enumerate(rows):
        if len(cells) != ncol:
            raise CurveError(
                f"expected {ncol} comma-separated values ({','.join(header)}), got {len(cells)}",
                path, lineno)
        for k, cell in enumerate(cells):
            try:
                data[r, k] = float(cell)
            except ValueError:
                raise CurveError(
                    f"{header[k]} value {cell!r} is not a number", path, lineno) from None

    t = data[:, col["time_s"]] + shift
    y = data[:, col["intensity"]].copy()
    sigma = data[:, col["sigma"]].copy() if "sigma" in col else None
    line_of = [ln for ln, _ in rows]
    last = line_of[-1] if line_of else header_line

    def where(_name, i):
        return line_of[i]

    _validate(t, y, sigma, path, where, whole=last)
    return Curve(t, y, sigma, path)


def _check_header(cells, path, lineno):
    numeric = []
    for c in cells:
        try:
            float(c)
            numeric.append(True)
        except ValueError:
            numeric.append(False)
    if all(numeric):
        raise CurveError(
            "missing header row: the first non-comment line holds numbers; "
            "expected a header such as 'time_s,intensity[,sigma]'", path, lineno)
    seen = set()
    for c in cells:
        if c in seen:
            raise CurveError(f"column {c!r} appears twice in the header", path, lineno)
        seen.add(c)
    unknown = [c for c in cells if c not in _KNOWN]
    if unknown:
        raise CurveError(
            f"unknown column(s) {', '.join(repr(u) for u in unknown)} in the header; "
            f"allowed: {', '.join(_KNOWN)} (extra columns are refused so that a typo "
            "cannot silently drop data)", path, lineno)
    missing = [c for c in _REQUIRED if c not in cells]
    if missing:
        raise CurveError(
            f"header lacks required column(s) {', '.join(repr(m) for m in missing)}; "
            "expected 'time_s,intensity[,sigma]'", path, lineno)


# ----------------------------------------------------------------------------
# HDF5
# ----------------------------------------------------------------------------

def _read_hdf5(file: str, group: str, shift: float) -> Curve:
    source = f"{file}:{group}" if group != "/" else file
    try:
        fh = h5py.File(file, "r")
    except OSError as exc:
        raise CurveError(f"cannot open as HDF5 ({exc})", file) from None
    with fh:
        if group not in fh:
            raise CurveError(f"group {group!r} not found", file)
        g = fh[group]
        if not isinstance(g, h5py.Group):
            raise CurveError(f"{group!r} is a dataset, not a group", file)
        names = [k for k in g.keys() if isinstance(g[k], h5py.Dataset)]
        unknown = [k for k in names if k not in _KNOWN]
        base = group.rstrip("/")
        if unknown:
            raise CurveError(
                f"unknown dataset(s) {', '.join(repr(u) for u in unknown)} in group "
                f"{group!r}; allowed: {', '.join(_KNOWN)}", file, f"{base}/{unknown[0]}")
        missing = [k for k in _REQUIRED if k not in names]
        if missing:
            raise CurveError(
                f"group {group!r} lacks dataset(s) {', '.join(repr(m) for m in missing)}",
                file)
        arrays = {}
        for k in names:
            ds = g[k]
            loc = f"{base}/{k}"
            if ds.ndim != 1:
                raise CurveError(f"dataset must be 1-D, has shape {ds.shape}", file, loc)
            if ds.dtype.kind not in "fiu":
                raise CurveError(f"dataset is not numeric (dtype {ds.dtype})", file, loc)
            arrays[k] = np.asarray(ds[()], dtype=np.float64)
    n = arrays["time_s"].shape[0]
    for k, a in arrays.items():
        if a.shape[0] != n:
            raise CurveError(
                f"has {a.shape[0]} rows but time_s has {n}", file, f"{base}/{k}")

    def where(name, i):
        return f"{base}/{name}[{i}]"

    t = arrays["time_s"] + shift
    y = arrays["intensity"]
    sigma = arrays.get("sigma")
    _validate(t, y, sigma, file, where, whole=f"{base}/time_s")
    return Curve(t, y, sigma, source)


def _split_hdf5(path: str):
    """Return (file, group) when ``path`` names an HDF5 file, else None."""
    if os.path.isfile(path):
        with open(path, "rb") as fh:
            if fh.read(8) == _HDF5_SIGNATURE:
                return path, "/"
        m = _HDF5_SUFFIX.match(path)
        return (path, "/") if m and m.group("group") is None else None
    m = _HDF5_SUFFIX.match(path)
    if m:
        return m.group("file"), m.group("group") or "/"
    # generic "file:/group" with an unusual suffix
    if ":/" in path:
        file, group = path.rsplit(":/", 1)
        if os.path.isfile(file):
            return file, "/" + group
    return None


def load_curve(path, *, time_reference_shift: float = 0.0) -> Curve:
    """Load and validate a measured curve from CSV or HDF5.

    Parameters
    ----------
    path:
        ``data.csv``, ``data.h5`` or ``data.h5:/group/subgroup``.  HDF5 is
        recognised by its signature or by a ``.h5/.hdf5/.hdf/.he5`` suffix;
        anything else is read as CSV.
    time_reference_shift:
        Seconds *added* to every time stamp, ``t = t_file + shift``, e.g. to
        move the camera's trigger time onto the simulation clock.

    Returns
    -------
    Curve

    Raises
    ------
    CurveError
        missing/unknown/duplicate header column, non-numeric cell, wrong
        number of cells, NaN/inf, non-increasing time, sigma <= 0, fewer than
        :data:`N_MIN` points, missing file/group.  The message names the file
        and line (CSV) or dataset row (HDF5).
    """
    path = os.fspath(path)
    try:
        shift = float(time_reference_shift)
    except (TypeError, ValueError):
        raise CurveError(
            f"time_reference_shift must be a number, got {time_reference_shift!r}", path) from None
    if not math.isfinite(shift):
        raise CurveError(f"time_reference_shift must be finite, got {shift!r}", path)
    h5 = _split_hdf5(path)
    if h5 is not None:
        file, group = h5
        if not os.path.isfile(file):
            raise CurveError("file not found", file)
        return _read_hdf5(file, group, shift)
    if not os.path.isfile(path):
        raise CurveError("file not found", path)
    return _read_csv(path, shift)


def window(curve: Curve, t0: float, t1: float) -> Curve:
    """Restrict a curve to samples with ``t0 <= t <= t1``.

    The window may extend past the ends of the data (it is then clipped), but
    it must overlap the data and keep at least :data:`N_MIN` samples;
    otherwise :class:`CurveError` names the source file and the data range.
    """
    t0 = float(t0)
    t1 = float(t1)
    lo, hi = float(curve.t[0]), float(curve.t[-1])
    span = f"data cover [{lo:.6g}, {hi:.6g}] s"
    if math.isnan(t0) or math.isnan(t1):
        raise CurveError(f"window bounds must be numbers, got [{t0}, {t1}]", curve.source)
    if not t0 < t1:
        raise CurveError(f"empty window [{t0:.6g}, {t1:.6g}] s: need t0 < t1", curve.source)
    if t1 < lo or t0 > hi:
        raise CurveError(
            f"window [{t0:.6g}, {t1:.6g}] s lies outside the data ({span}); "
            "are the units seconds and is time_reference_shift right?", curve.source)
    keep = (curve.t >= t0) & (curve.t <= t1)
    n = int(np.count_nonzero(keep))
    if n < N_MIN:
        raise CurveError(
            f"window [{t0:.6g}, {t1:.6g}] s keeps only {n} point(s) ({span}); "
            f"at least {N_MIN} are needed", curve.source)
    sig = None if curve.sigma is None else curve.sigma[keep]
    return Curve(curve.t[keep], curve.y[keep], sig, curve.source)


def write_curve_csv(path, t, y, sigma=None, comments=()) -> None:
    """Write a curve as CSV (``time_s,intensity[,sigma]``), atomically.

    The data are validated exactly as :func:`load_curve` would (errors name the
    target file and the line the offending sample would have had), written to a
    temporary file in the target directory with 17 significant digits (exact
    float64 round trip), flushed and fsynced, then moved into place with
    :func:`os.replace`, so a reader never sees a half-written file.

    ``comments``: lines written before the header as ``# <line>`` (provenance;
    :func:`load_curve` skips them). A line may not contain a line break.
    """
    path = os.fspath(path)
    comments = [str(c) for c in comments]
    for c in comments:
        if "\n" in c or "\r" in c:
            raise CurveError(f"comment line {c[:40]!r}... contains a line break", path)
    arrs = []
    for name, a in (("time_s", t), ("intensity", y), ("sigma", sigma)):
        if a is None:
            arrs.append(None)
            continue
        a = np.asarray(a, dtype=np.float64)
        if a.ndim != 1:
            raise CurveError(f"{name} must be 1-D, has shape {a.shape}", path)
        arrs.append(a)
    t, y, sigma = arrs
    for name, a in (("intensity", y), ("sigma", sigma)):
        if a is not None and a.shape != t.shape:
            raise CurveError(
                f"{name} has {a.shape[0]} values but time_s has {t.shape[0]}", path)
    _validate(t, y, sigma, path, lambda _n, i: i + 2 + len(comments), whole=None)

    cols = ["time_s", "intensity"] + (["sigma"] if sigma is not None else [])
    data = np.column_stack([a for a in (t, y, sigma) if a is not None])
    with atomic_path(path, ".csv") as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as fh:
        for c in comments:
            fh.write(f"# {c}\n" if c else "#\n")
        fh.write(",".join(cols) + "\n")
        for row in data:
            fh.write(",".join(repr(float(v)) for v in row) + "\n")


def synthetic_truth(curve_path) -> Optional[dict]:
    """The true parameters of a SYNTHETIC curve: ``{name: value}`` from the sidecar ``<curve>.json`` that
    ``fitting/make_synthetic.py`` writes beside it (``"synthetic": true``, ``true_parameters``), or None
    (no sidecar, not synthetic, unreadable). Measured data have no truth: never invent one."""
    import json

    p = Path(str(curve_path).split(":/", 1)[0]).with_suffix(".json")
    try:
        d = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(d, dict) or d.get("synthetic") is not True or not isinstance(d.get("true_parameters"), dict):
        return None
    return {str(k): float(v) for k, v in d["true_parameters"].items() if isinstance(v, (int, float))}
