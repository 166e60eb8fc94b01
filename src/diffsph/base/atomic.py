"""Atomic file writes: the one way diffsph puts a file in place.

``with atomic_path(path, suffix) as tmp:`` yields the name of a fresh temporary file in the target's
directory; the caller writes it completely; on a clean exit the file gets the mode an ordinary
``open(path, "w")`` would give (an existing target's mode, else 0666 minus the umask), is fsynced and
moved over ``path`` with :func:`os.replace` (atomic on POSIX), so a reader never sees a half-written
file. On any exception -- Ctrl-C included -- the temporary file is removed and nothing at ``path``
changes. Used by the run files (:mod:`diffsph.io`), curve CSVs, the fit's HDF5 output, optimiser
checkpoints and the inert-history cache.

HDF5 files go through :func:`atomic_h5`: the file is built in memory (h5py's ``core`` driver without a
backing store) and its image written with ordinary Python file I/O. A full disk then raises one
``OSError`` (ENOSPC) from ``write``, the temporary file is removed, and the HDF5 library never sees a
failing write (writing an HDF5 file directly onto a full disk printed 133 lines of HDF5 diagnostics
and crashed the interpreter with a segfault).
"""
from __future__ import annotations

import contextlib
import os
import tempfile

__all__ = ["atomic_path", "atomic_bytes", "atomic_h5", "umask"]


def umask() -> int:
    """The process's current umask (read without changing it for longer than two calls)."""
    m = os.umask(0)
    os.umask(m)
    return m


@contextlib.contextmanager
def atomic_path(path, suffix: str = ".tmp"):
    """Yield a temporary path beside ``path``; on success move it over ``path``, else delete it."""
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.", suffix=suffix, dir=directory)
    os.close(fd)
    try:
        yield tmp
        try:
            mode = os.stat(path).st_mode & 0o777
        except OSError:
            mode = 0o666 & ~umask()
        os.chmod(tmp, mode)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def atomic_bytes(path, data: bytes, suffix: str = ".tmp") -> None:
    """Write ``data`` to ``path`` atomically (:func:`atomic_path`); an ``OSError`` leaves nothing."""
    with atomic_path(path, suffix) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()


def atomic_h5(path, fill, suffix: str = ".h5") -> None:
    """An HDF5 file at ``path``: ``fill(f)`` writes into an in-memory ``h5py.File``, whose image then
    goes to disk by :func:`atomic_bytes` (module docstring: a full disk is one ``OSError``)."""
    import h5py  # only where an HDF5 file is written

    with h5py.File(f"diffsph-in-memory-{id(fill)}.h5", "w", driver="core", backing_store=False) as f:
        fill(f)
        f.flush()
        image = f.id.get_file_image()
    atomic_bytes(path, image, suffix)
