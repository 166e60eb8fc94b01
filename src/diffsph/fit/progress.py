"""The fit's progress bar (:func:`diffsph.fit.optimize.minimize`'s callback), drawn by ``tqdm``
(:mod:`diffsph.base.progress`: elapsed time, rate and ETA over the iteration budget)::

    with ProgressBar(max_iter, names=space.names) as bar:
        res = minimize("lm", fn, z0, callback=bar, space=space, max_iter=max_iter)

One bar on ``stderr`` with the loss, forward evaluations and the current parameter values as its
postfix; drawn when the stream is a terminal (logs, CI and pytest output stay clean) unless
``force=True`` / ``progress=True``; redraws at most every ``min_interval`` seconds. The ETA is over
``max_iter``, an upper bound: a fit that converges stops earlier.
"""

from __future__ import annotations

import sys
from typing import Optional, Sequence, TextIO

from ..base.progress import disabled, human_seconds, tqdm_class

__all__ = ["ProgressBar", "format_line", "human_seconds"]


def format_line(iteration: int, total: Optional[int], loss: float, theta=None,
                names: Optional[Sequence[str]] = None, forward_evals: Optional[int] = None,
                width: int = 20) -> str:
    """The postfix of the bar (no control characters): loss, evaluations, parameter values."""
    parts = [f"loss {loss:.6g}"]
    if forward_evals is not None:
        parts.append(f"evals {forward_evals}")
    if theta is not None:
        th = list(theta)
        nm = list(names) if names is not None else [f"p{k}" for k in range(len(th))]
        parts.append(" ".join(f"{n}={float(v):.5g}" for n, v in zip(nm, th)))
    return "  ".join(parts)


class ProgressBar:
    """Callable progress display; returns None (never asks the driver to stop).

    ``total``: iteration budget (``max_iter``) or None for a counter; ``names``: parameter names
    shown with the values; ``stream``: where to write (default ``sys.stderr``); ``force`` or
    ``progress=True``: draw even if ``stream`` is not a terminal (``progress=False``: never);
    ``min_interval``: minimum seconds between redraws; ``desc``: the bar's label.
    """

    def __init__(self, total: Optional[int] = None, names: Optional[Sequence[str]] = None,
                 stream: Optional[TextIO] = None, force: bool = False,
                 min_interval: float = 0.1, width: int = 20, progress=None, desc: str = "fit"):
        tqdm = tqdm_class()  # imported when a fit starts
        self.total, self.names = total, names
        setting = True if force else progress
        self._bar = tqdm(total=total, desc=desc, unit="it", file=stream if stream is not None else sys.stderr,
                         disable=disabled(setting), mininterval=float(min_interval), dynamic_ncols=True)
        self.enabled = not self._bar.disable
        self._n = 0

    def __call__(self, info) -> None:
        if not self.enabled:
            return None
        self._bar.set_postfix_str(format_line(info.iteration, self.total, info.loss, info.theta, self.names,
                                              info.forward_evals), refresh=False)
        self._bar.update(max(0, int(info.iteration) - self._n))
        self._n = max(self._n, int(info.iteration))
        return None

    def close(self) -> None:
        """Draw the final state and end the line (idempotent)."""
        self._bar.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
