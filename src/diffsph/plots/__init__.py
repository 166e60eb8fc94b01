"""Figures: run figures (:mod:`.run`), burn figures (:mod:`.burn`), the grid's loss landscape
(:mod:`.landscape`). Every figure is drawn with the non-interactive Agg backend (:func:`pyplot`)."""
from __future__ import annotations

__all__ = ["pyplot"]


def pyplot():
    """matplotlib.pyplot on the Agg backend (imported on first use: `diffsph run` needs no matplotlib)."""
    import matplotlib

    # a notebook's inline backend is kept (its figures are the notebook's outputs); anything else draws on Agg
    if "inline" not in str(matplotlib.rcParams._get_backend_or_none() or ""):
        matplotlib.use("Agg")
    # SVG text stays text (editable in a paper's figure, searchable; the tests read the labels back)
    matplotlib.rcParams["svg.fonttype"] = "none"
    import matplotlib.pyplot as plt

    return plt
