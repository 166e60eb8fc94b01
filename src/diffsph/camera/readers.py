r"""Camera records, read by well-kept libraries and streamed frame by frame.

A *record* is an ordered sequence of 2-D frames of equal shape ``(H, W)`` (rows = image height,
columns = image width), read one at a time (or a small block at a time), so memory does not grow
with the record's length:

=====================  =============================================  ==============================
input                  library                                        frames
=====================  =============================================  ==============================
``*.tif``/``*.tiff``   ``tifffile`` (+ ``imagecodecs`` for packed     every page, in file order   
                       12-bit and compressed pages)                   of each file, files in order
``*.png``/``*.jpg``    ``imageio`` (Pillow plugin)                    one frame per file
``*.mp4``/``*.avi``... ``imageio`` with ``imageio-ffmpeg``            every decoded video frame
``*.cih``/``*.cihx``   ``pyMRAW`` (its CIH parser, its memory map of  the ``.mraw`` beside it
(or the ``.mraw``)     8/16-bit data, its packed 12-bit decoder
                       applied block by block)
a directory            its image files (the types above), natural     as above
                       order (``frame_2`` before ``frame_10``)
=====================  =============================================  ==============================

Several files are one record, in natural order of their names (``frame_2.png`` before
``frame_10.png``). Colour frames (RGB/RGBA) become grey by a channel rule (``mean`` of R, G, B;
or one channel); alpha is dropped.

What a record knows about itself (``None`` where the format does not say): ``fps`` (MRAW
``Record Rate(fps)``, the video's frame rate), ``exposure_s`` (MRAW ``Shutter Speed(s)``),
``bit_depth`` (the significant bits: MRAW ``EffectiveBit Depth``, TIFF ``BitsPerSample``, 8 for
video, the sample type otherwise), ``saturation`` (the largest value a pixel can record,
``2**bit_depth - 1``, shifted for MRAW data stored in the high bits), ``trigger_frame`` (MRAW
``Start Frame``: the first stored frame's number counted from the trigger).

Every problem a user can cause raises :class:`~diffsph.base.errors.DiffsphError` with a one-line
message naming the file: an empty, corrupt or truncated file, frames of different sizes, an
unknown format, a missing reader library (``pip install "diffsph[camera]"``).
"""
from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Iterator, Optional

import numpy as np

from ..base.errors import DiffsphError
from ..base.extras import import_from_extra

__all__ = ["Record", "open_record", "expand_inputs", "require", "KINDS", "library_versions"]


TIFF_EXT = (".tif", ".tiff")
IMAGE_EXT = (".png", ".jpg", ".jpeg", ".bmp", ".gif", ".webp")
VIDEO_EXT = (".mp4", ".avi", ".mov", ".mkv", ".m4v", ".webm", ".wmv")
MRAW_EXT = (".cih", ".cihx", ".mraw")
KINDS = {"tiff": TIFF_EXT, "image": IMAGE_EXT, "video": VIDEO_EXT, "mraw": MRAW_EXT}
CHANNELS = ("mean", "red", "green", "blue")


def require(module: str, what: str):
    """Import ``module`` (of the extra ``diffsph[camera]``) or fail with one line naming the extra."""
    return import_from_extra(module, "camera", what)


def library_versions() -> dict:
    """Versions of the reader libraries that are installed (provenance)."""
    from importlib import metadata

    out = {}
    for dist in ("numpy", "tifffile", "imagecodecs", "imageio", "imageio-ffmpeg", "pyMRAW", "Pillow", "tqdm"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            pass
    return out


def _natural_key(p: str):
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", os.path.basename(p))] + [p]


def _kind_of(path: str) -> Optional[str]:
    ext = os.path.splitext(path)[1].lower()
    for k, exts in KINDS.items():
        if ext in exts:
            return k
    return None


def expand_inputs(inputs) -> list[str]:
    """Files of a record: each input is a file or a directory (its image files); natural order."""
    files = []
    for raw in inputs:
        p = os.fspath(raw)
        if os.path.isdir(p):
            inner = [os.path.join(p, n) for n in os.listdir(p)
                     if _kind_of(n) in ("tiff", "image", "mraw") and os.path.isfile(os.path.join(p, n))
                     and not n.lower().endswith(".mraw")]
            if not inner:
                raise DiffsphError(f"{p}: directory holds no image files ({', '.join(TIFF_EXT + IMAGE_EXT)}, .cih)")
            files.extend(inner)
        elif os.path.isfile(p):
            files.append(p)
        else:
            raise DiffsphError(f"{p}: no such file or directory")
    files = sorted(dict.fromkeys(files), key=_natural_key)
    if not files:
        raise DiffsphError("no input frames given")
    return files


def _to_gray(a: np.ndarray, channel: str, where: str) -> np.ndarray:
    """(H, W) from (H, W), (H, W, 1), (H, W, 3|4): mean of R, G, B or one channel; alpha dropped."""
    if a.ndim == 2:
        return a
    if a.ndim == 3 and a.shape[2] == 1:
        return a[:, :, 0]
    if a.ndim == 3 and a.shape[2] in (3, 4):
        if channel == "mean":
            return a[:, :, :3].astype(np.float32).mean(axis=2)
        return a[:, :, {"red": 0, "green": 1, "blue": 2}[channel]]
    raise DiffsphError(f"{where}: frame of shape {a.shape} is neither grey (H, W) nor colour (H, W, 3|4)")


class Record:
    """A camera record opened for streaming. Use :func:`open_record`.

    Attributes: ``kind``, ``files`` (list[str]), ``n_frames`` (int; video: the container's
    estimate until the record has been read to its end), ``shape`` ``(H, W)``, ``dtype``,
    ``bit_depth``, ``saturation``, ``fps``, ``exposure_s``, ``trigger_frame``, ``meta`` (dict).
    """

    kind = "?"

    def __init__(self, files, channel="mean"):
        if channel not in CHANNELS:
            raise DiffsphError(f"--channel must be one of {', '.join(CHANNELS)}, got {channel!r}")
        self.files = list(files)
        self.channel = channel
        self.n_frames = 0
        self.shape = None
        self.dtype = None
        self.bit_depth = None
        self.saturation = None
        self.fps = None
        self.exposure_s = None
        self.trigger_frame = None
        self.n_frames_exact = True
        self.meta = {}

    # subclasses: _open() sets the attributes; _iter(start, stop) yields raw frames
    def frames(self, start: int = 0, stop: Optional[int] = None) -> Iterator[tuple[int, np.ndarray]]:
        """``(index, frame)`` for ``start <= index < stop`` (default: to the end), one at a time, each
        frame checked against the record's shape and reduced to grey."""
        stop = self.n_frames if (stop is None and self.n_frames_exact) else stop
        for i, a in self._iter(start, stop):
            g = _to_gray(np.asarray(a), self.channel, self._where(i))
            if g.shape != self.shape:
                raise DiffsphError(f"{self._where(i)}: frame {i} is {g.shape[1]}x{g.shape[0]} pixels, frame 0 is "
                                   f"{self.shape[1]}x{self.shape[0]} (mismatched frame sizes)")
            yield i, g

    def _where(self, i) -> str:
        return self.files[0]

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def describe(self) -> dict:
        return dict(kind=self.kind, files=self.files, n_frames=self.n_frames, width=self.shape[1],
                    height=self.shape[0], dtype=str(self.dtype), bit_depth=self.bit_depth,
                    saturation=self.saturation, fps=self.fps, exposure_s=self.exposure_s,
                    trigger_frame=self.trigger_frame, channel=self.channel, **({"meta": self.meta} if self.meta else {}))


def _check_nonempty(path):
    if os.path.getsize(path) == 0:
        raise DiffsphError(f"{path}: empty file")


def _bits_of_dtype(dt) -> Optional[int]:
    dt = np.dtype(dt)
    return 8 * dt.itemsize if dt.kind in "ui" else None


# ----------------------------------------------------------------------------------------------- TIFF


class TiffRecord(Record):
    kind = "tiff"

    def __init__(self, files, channel="mean"):
        super().__init__(files, channel)
        tifffile = require("tifffile", "reading TIFF files")
        self._tf = tifffile
        self._counts = []  # frames per file
        self._pages = {}
        for f in self.files:
            _check_nonempty(f)
            try:
                with tifffile.TiffFile(f) as t:
                    # every page in file order, one at a time (no list of page objects: memory stays flat)
                    size = os.path.getsize(f)
                    first, n = None, 0
                    for k, p in enumerate(t.pages):
                        if p is None:
                            raise DiffsphError(f"{f}: truncated or corrupt TIFF file (page {k} missing)")
                        if first is None:
                            first = p
                            page_shape = tuple(p.shape)
                            bits0, dtype0, text0 = p.bitspersample, p.dtype, p.description or ""
                        elif tuple(p.shape) != page_shape:
                            sh = p.shape
                            raise DiffsphError(f"{f}: page {k} is {sh[1]}x{sh[0]} pixels, page 0 is {page_shape[1]}x"
                                               f"{page_shape[0]} (mismatched frame sizes)")
                        end = max((o + c for o, c in zip(p.dataoffsets, p.databytecounts)), default=0)
                        if end > size:
                            raise DiffsphError(f"{f}: truncated TIFF file: page {k} needs {end} bytes, the file has {size}")
                        n += 1
                    if first is None:
                        raise DiffsphError(f"{f}: TIFF file holds no images")
                    # a stack whose metadata give its shape (tifffile's own, ImageJ): the first page and the
                    # metadata make its series, so this is cheap; it catches a stack cut short
                    n_series = (sum(int(np.prod(s.shape)) for s in t.series) if (t.is_shaped or t.is_imagej)
                                else n * int(np.prod(page_shape)))
                    if n_series != n * int(np.prod(page_shape)):
                        raise DiffsphError(f"{f}: truncated or corrupt TIFF file: its series hold {n_series} samples, "
                                           f"its {n} page(s) of {page_shape} {n * int(np.prod(page_shape))}")
                    shape2 = page_shape[:2]
                    bits = int(bits0) if bits0 else _bits_of_dtype(dtype0)
                    dtype = dtype0
                    text = text0
            except DiffsphError:
                raise
            except Exception as e:  # tifffile.TiffFileError, struct errors, ValueError ...
                raise DiffsphError(f"{f}: cannot read as TIFF ({type(e).__name__}: {' '.join(str(e).split())})") from None
            if self.shape is None:
                self.shape, self.dtype, self.bit_depth = shape2, dtype, bits
            elif shape2 != self.shape:
                raise DiffsphError(f"{f}: frames are {shape2[1]}x{shape2[0]} pixels, {self.files[0]}'s are "
                                   f"{self.shape[1]}x{self.shape[0]} (mismatched frame sizes)")
            self._counts.append(n)
            if text and not text.lstrip().startswith("{\"shape\""):
                self.meta.setdefault("description", text[:2000])
        self.n_frames = int(sum(self._counts))
        if self.bit_depth:
            self.saturation = float(2 ** self.bit_depth - 1) if np.dtype(self.dtype).kind in "ui" else None

    def _where(self, i):
        return self.files[self._file_of(i)[0]]

    def _file_of(self, i):
        k = 0
        for j, n in enumerate(self._counts):
            if i < k + n:
                return j, i - k
            k += n
        raise IndexError(i)

    def _iter(self, start, stop):
        stop = self.n_frames if stop is None else min(stop, self.n_frames)
        i = max(0, start)
        while i < stop:
            j, local = self._file_of(i)
            f = self.files[j]
            n_here = min(self._counts[j] - local, stop - i)
            try:
                with self._tf.TiffFile(f) as t:
                    pages = t.pages
                    for k in range(local, local + n_here):
                        yield i, pages[k].asarray()
                        i += 1
            except DiffsphError:
                raise
            except Exception as e:
                raise DiffsphError(f"{f}: cannot read page {i} ({type(e).__name__}: {' '.join(str(e).split())})") from None


# --------------------------------------------------------------------------------------- PNG / JPEG


class ImageSequence(Record):
    kind = "image"

    def __init__(self, files, channel="mean"):
        super().__init__(files, channel)
        self._iio = require("imageio.v3", "reading PNG/JPEG images")
        for f in self.files:
            _check_nonempty(f)
        first = self._read(self.files[0])
        self.shape = _to_gray(first, "mean", self.files[0]).shape
        self.dtype = first.dtype
        self.bit_depth = _bits_of_dtype(first.dtype)
        self.saturation = float(2 ** self.bit_depth - 1) if self.bit_depth else None
        self.n_frames = len(self.files)

    def _read(self, f):
        try:
            return np.asarray(self._iio.imread(f))
        except Exception as e:
            raise DiffsphError(f"{f}: cannot read as an image ({type(e).__name__}: {' '.join(str(e).split())})") from None

    def _where(self, i):
        return self.files[i] if 0 <= i < len(self.files) else self.files[0]

    def _iter(self, start, stop):
        stop = self.n_frames if stop is None else min(stop, self.n_frames)
        for i in range(max(0, start), stop):
            a = self._read(self.files[i])
            if np.dtype(a.dtype) != np.dtype(self.dtype):
                raise DiffsphError(f"{self.files[i]}: sample type {a.dtype}, {self.files[0]} has {self.dtype} "
                                   "(mixed bit depths in one record)")
            yield i, a


# -------------------------------------------------------------------------------------------- video


class VideoRecord(Record):
    kind = "video"

    def __init__(self, files, channel="mean"):
        super().__init__(files, channel)
        if len(self.files) != 1:
            raise DiffsphError(f"give one video file per record, got {len(self.files)}")
        self._iio = require("imageio.v2", "reading video files")
        require("imageio_ffmpeg", "reading video files")
        f = self.files[0]
        _check_nonempty(f)
        try:
            r = self._iio.get_reader(f, format="FFMPEG")
            meta = r.get_meta_data()
            first = np.asarray(r.get_next_data())
            r.close()
        except Exception as e:
            raise DiffsphError(f"{f}: cannot read as a video ({type(e).__name__}: {' '.join(str(e).split())})") from None
        self.shape = _to_gray(first, "mean", f).shape
        self.dtype = first.dtype
        self.bit_depth = _bits_of_dtype(first.dtype)
        self.saturation = float(2 ** self.bit_depth - 1)
        self.fps = float(meta["fps"]) if meta.get("fps") else None
        dur = meta.get("duration")
        self.n_frames = int(round(dur * self.fps)) if (dur and self.fps) else 0
        self.n_frames_exact = False
        self.meta = {k: meta[k] for k in ("codec", "pix_fmt", "duration") if k in meta}

    def _iter(self, start, stop):
        f = self.files[0]
        try:
            r = self._iio.get_reader(f, format="FFMPEG")
        except Exception as e:
            raise DiffsphError(f"{f}: cannot read as a video ({type(e).__name__}: {e})") from None
        n = 0
        try:
            for i, a in enumerate(r):
                n = i + 1
                if i < start:
                    continue
                if stop is not None and i >= stop:
                    break
                yield i, a
        except DiffsphError:
            raise
        except Exception as e:
            raise DiffsphError(f"{f}: cannot decode frame {n} ({type(e).__name__}: {' '.join(str(e).split())})") from None
        finally:
            r.close()
        if stop is None or n < stop:  # read to the end: the count is now exact
            self.n_frames, self.n_frames_exact = n, True


# --------------------------------------------------------------------------------------------- MRAW


class MrawRecord(Record):
    """Photron MRAW + CIH/CIHX via pyMRAW. 8/16-bit data: pyMRAW's memory map, one block at a time
    (each block's map is dropped after use, so resident memory stays bounded); packed 12-bit data:
    pyMRAW's decoder ``nb_read_uint12`` applied to one block of bytes at a time (its
    ``load_video`` would decode the whole file into memory)."""

    kind = "mraw"
    BLOCK = 16  # frames per block

    def __init__(self, files, channel="mean"):
        super().__init__(files, channel)
        if len(self.files) != 1:
            raise DiffsphError(f"give one .cih/.cihx (or .mraw) file per Photron record, got {len(self.files)}")
        self._mr = require("pyMRAW", "reading Photron MRAW/CIH files")
        f = self.files[0]
        base, ext = os.path.splitext(f)
        if ext.lower() == ".mraw":
            cands = [base + e for e in (".cih", ".cihx", ".CIH", ".CIHX") if os.path.isfile(base + e)]
            if not cands:
                raise DiffsphError(f"{f}: no .cih/.cihx header beside it (pyMRAW needs the camera header)")
            cih_path, mraw_path = cands[0], f
        else:
            cih_path = f
            cands = [base + e for e in (".mraw", ".MRAW") if os.path.isfile(base + e)]
            if not cands:
                raise DiffsphError(f"{f}: no .mraw data file beside it")
            mraw_path = cands[0]
        _check_nonempty(cih_path)
        _check_nonempty(mraw_path)
        import warnings

        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # pyMRAW warns for every non-12-bit record
                cih = self._mr.get_cih(cih_path)
                self._mr.check_exceptions(cih)
            N, h, w, bit = (int(cih["Total Frame"]), int(cih["Image Height"]), int(cih["Image Width"]),
                            int(cih["Color Bit"]))
        except Exception as e:
            raise DiffsphError(f"{cih_path}: cannot read as a Photron header ({type(e).__name__}: "
                               f"{' '.join(str(e).split())})") from None
        if N <= 0 or h <= 0 or w <= 0:
            raise DiffsphError(f"{cih_path}: header says {N} frames of {w}x{h} pixels")
        self._cih, self._mraw, self._bit = cih_path, mraw_path, bit
        self._frame_bytes = h * w * bit // 8
        size = os.path.getsize(mraw_path)
        if size < N * self._frame_bytes:
            raise DiffsphError(f"{mraw_path}: truncated MRAW file: {N} frames of {w}x{h} at {bit} bits need "
                               f"{N * self._frame_bytes} bytes, the file has {size}")
        self.n_frames, self.shape = N, (h, w)
        self.dtype = np.uint8 if bit == 8 else np.uint16
        eff = int(cih.get("EffectiveBit Depth", bit) or bit)
        self.bit_depth = eff
        side = str(cih.get("EffectiveBit Side", "Lower")).lower()
        sat = 2 ** eff - 1
        if side == "higher" and bit == 16:
            sat <<= (16 - eff)
        self.saturation = float(sat)
        self.fps = float(cih["Record Rate(fps)"]) if cih.get("Record Rate(fps)") else None
        sh = cih.get("Shutter Speed(s)")
        try:
            self.exposure_s = float(sh) if sh not in (None, "") else None
        except (TypeError, ValueError):
            self.exposure_s = None
        try:
            self.trigger_frame = int(cih["Start Frame"]) if "Start Frame" in cih else None
        except (TypeError, ValueError):
            self.trigger_frame = None
        self.files = [cih_path, mraw_path]
        self.meta = {k: cih[k] for k in ("Camera Type", "Date", "Comment Text") if k in cih}

    def _iter(self, start, stop):
        stop = self.n_frames if stop is None else min(stop, self.n_frames)
        N, (h, w) = self.n_frames, self.shape
        i = max(0, start)
        while i < stop:
            b = min(self.BLOCK, stop - i)
            try:
                if self._bit in (8, 16):
                    mm = self._mr.load_images(self._mraw, h, w, N, self._bit, roll_axis=False)
                    block = np.array(mm[i:i + b])
                    del mm
                else:  # packed 12-bit: pyMRAW's decoder on this block's bytes
                    raw = np.memmap(self._mraw, dtype=np.uint8, mode="r", offset=i * self._frame_bytes,
                                    shape=(b * self._frame_bytes,))
                    block = self._mr.nb_read_uint12(raw).reshape(b, h, w)
                    del raw
            except Exception as e:
                raise DiffsphError(f"{self._mraw}: cannot read frames {i}-{i + b - 1} ({type(e).__name__}: "
                                   f"{' '.join(str(e).split())})") from None
            for k in range(b):
                yield i + k, block[k]
            i += b


# --------------------------------------------------------------------------------------------- open


def open_record(inputs, fmt: str = "auto", channel: str = "mean") -> Record:
    """Open a camera record from files and/or directories (see the module docstring).

    ``fmt``: ``auto`` (by file extension) or one of ``tiff``, ``image``, ``video``, ``mraw``."""
    files = expand_inputs(inputs)
    if fmt == "auto":
        kinds = {_kind_of(f) for f in files}
        if None in kinds:
            bad = next(f for f in files if _kind_of(f) is None)
            raise DiffsphError(f"{bad}: unknown frame format {Path(bad).suffix or '(no extension)'!r}; known: "
                               f"{', '.join(e for v in KINDS.values() for e in v)} (or give --format)")
        if len(kinds) > 1:
            raise DiffsphError(f"mixed frame formats in one record ({', '.join(sorted(kinds))})")
        fmt = kinds.pop()
    cls = {"tiff": TiffRecord, "image": ImageSequence, "video": VideoRecord, "mraw": MrawRecord}.get(fmt)
    if cls is None:
        raise DiffsphError(f"--format must be auto, tiff, image, video or mraw, got {fmt!r}")
    if fmt == "mraw":
        files = [f for f in files if not f.lower().endswith(".mraw")] or files
    rec = cls(files, channel)
    if rec.n_frames_exact and rec.n_frames == 0:
        raise DiffsphError(f"{files[0]}: the record holds no frames")
    return rec
