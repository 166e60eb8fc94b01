"""Progress bars: the one way diffsph shows long work (``tqdm.auto``: a text bar on a terminal, a widget
in a notebook), with elapsed time, rate and ETA.

``progress`` settings, everywhere a bar can be drawn: ``None`` -- draw when stderr is a terminal
(tqdm's ``disable=None``; logs, CI and pytest stay clean); ``True`` -- draw anyway (``--progress``);
``False`` -- never (``--no-progress``, ``--json``).
"""
from __future__ import annotations

import sys

__all__ = ["bar", "disabled", "human_seconds", "tqdm_class"]


def tqdm_class():
    """``tqdm.auto.tqdm`` (a widget in a notebook with ipywidgets, else text), imported on first use and
    without the warning tqdm gives in a notebook that lacks ipywidgets (it falls back to text then)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from tqdm.auto import tqdm
    return tqdm


def disabled(progress) -> bool | None:
    """tqdm's ``disable`` for a ``progress`` setting (module docstring)."""
    if progress is None:
        return None
    return not bool(progress)


def bar(total=None, desc: str = "", unit: str = "it", progress=None, **kw):
    """A ``tqdm.auto.tqdm`` on stderr for ``total`` units (None: a counter), drawn per ``progress``."""
    tqdm = tqdm_class()  # imported on first use: `diffsph show` draws no bar
    kw.setdefault("dynamic_ncols", True)
    kw.setdefault("leave", True)
    return tqdm(total=total, desc=desc, unit=unit, disable=disabled(progress), file=sys.stderr, **kw)


def human_seconds(s: float) -> str:
    """``8 s``, ``3.5 min``, ``2.4 h``: a duration for a person."""
    if not s == s:  # NaN
        return "? s"
    if s < 90:
        return f"{s:.2g} s" if s < 10 else f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.1f} h"
