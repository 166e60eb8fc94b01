"""The notebooks: committed with their outputs (figures a reader sees without running anything), and
re-executed here end to end with ``DIFFSPH_NOTEBOOK_FAST=1`` (the switch each notebook's first cell
reads: dx = 16 mm, frozen mode, small grids), so they cannot rot.

The inert histories come from the session's cache shared with tests/test_fit_driver.py (same scenes
and resolution).
"""
from __future__ import annotations

import base64
import os
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

from test_fit_driver import fit_cache  # noqa: E402,F401  (the session's shared history cache)

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ("fit_exp6.ipynb", "grid_landscape.ipynb", "joint_arrhenius.ipynb")


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_is_committed_with_its_outputs(name):
    nb = nbformat.read(ROOT / "notebooks" / name, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.get("execution_count") for c in code), "every code cell was executed"
    outs = [o for c in code for o in c.get("outputs", [])]
    assert not [o for o in outs if o.get("output_type") == "error"]
    pngs = [o["data"]["image/png"] for o in outs if "image/png" in o.get("data", {})]
    assert len(pngs) >= 2, "the figures are in the notebook"
    assert all(base64.b64decode(p)[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)
    text = "".join(o.get("text", "") for o in outs)
    assert "truth" in text.lower() or "TRUTH" in "".join(c.source for c in code)
    assert "SYNTHETIC" in nb.cells[0].source, "the first cell says the data are synthetic"
    params = [c for c in code if "parameters" in c.get("metadata", {}).get("tags", [])]
    assert len(params) == 1 and "DIFFSPH_NOTEBOOK_FAST" in params[0].source


@pytest.mark.slow  # thorough tier: benchmarks/thorough_tests.py (the README's command leaves it out for time)
@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_runs(name, tmp_path, fit_cache):
    nb = nbformat.read(ROOT / "notebooks" / name, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=900, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute(env=dict(os.environ, DIFFSPH_CACHE=str(fit_cache), MPLBACKEND="Agg", DIFFSPH_NOTEBOOK_FAST="1",
                            DIFFSPH_NOTEBOOK_OUT=str(tmp_path)))
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert len(pngs) >= 2, pngs
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "truth" in text, "the notebook reports the synthetic truth"
