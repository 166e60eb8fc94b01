"""Where diffsph keeps what it computes once and reuses: the cache directory rule, and JAX's persistent
compilation cache under it.

* :func:`cache_dir`: the inert histories of fits (:mod:`diffsph.fit.history`) and the compiled code;
* :func:`enable_compile_cache`: JAX's own file cache of compiled executables (a library does this job:
  ``jax_compilation_cache_dir``), turned on by the command line for a real ``diffsph`` process.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Optional

__all__ = ["cache_dir", "compile_cache_dir", "enable_compile_cache"]


def cache_dir() -> Optional[Path]:
    """Directory for cached inert histories: ``$DIFFSPH_CACHE`` (a path; '' or 'off' disables the cache
    for the whole process), else ``$XDG_CACHE_HOME/diffsph`` or ``~/.cache/diffsph``. A single run or fit
    turns the cache off with ``use_cache=False`` (``fit.cache = false``, ``diffsph fit --no-cache``)."""
    env = os.environ.get("DIFFSPH_CACHE")
    if env is not None:
        if env.strip().lower() in ("", "0", "off", "none", "no"):
            return None
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "diffsph"


def compile_cache_dir() -> Optional[Path]:
    """Directory of the compiled-code cache that a ``diffsph`` command turns on (:func:`enable_compile_cache`):
    ``jax/`` under :func:`cache_dir`; None (off) when that cache is off or ``$DIFFSPH_COMPILE_CACHE`` is
    ``off`` (or ``0``, ``no``, ``none``, '')."""
    env = os.environ.get("DIFFSPH_COMPILE_CACHE")
    if env is not None and env.strip().lower() in ("", "0", "off", "none", "no"):
        return None
    base = cache_dir()
    return None if base is None else base / "jax"


def enable_compile_cache() -> Optional[Path]:
    """Turn on JAX's persistent compilation cache (``jax_compilation_cache_dir``) in :func:`compile_cache_dir`
    for the rest of the process, so that a second ``diffsph fit`` of the same config loads the stages'
    executables instead of compiling them again (the exp6 coupled residual: first call 5.9 s -> 2.3 s, its
    central-difference Jacobian 10.3 s -> 6.7 s; docs/fitting.md, "Where the main job's time goes").
    The cache is keyed by the program, the compile options, the backend and the JAX version, so a hit is
    the same executable: results do not change. Returns the directory, or None if off. Called by the
    command line for a real ``diffsph`` process only; a library user (a notebook, the tests) opts in.

    The cache is not size-limited (JAX's limit needs the ``filelock`` package, which diffsph does not
    depend on); an entry is ~0.3 MB per compiled program (exp6: ~20 programs), and the directory can be
    deleted at any time."""
    d = compile_cache_dir()
    if d is None:
        return None
    import jax

    jax.config.update("jax_compilation_cache_dir", str(d))
    return d
