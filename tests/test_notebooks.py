"""The notebooks run end to end on small settings (frozen mode, dx = 16 mm), so they cannot rot.

Each notebook's cell tagged ``parameters`` is replaced by test settings; the inert histories come from
the session's cache shared with tests/test_fit_driver.py (same scenes and resolution).
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

from test_fit_driver import fit_cache  # noqa: E402,F401  (the session's shared history cache)

ROOT = Path(__file__).resolve().parents[1]
SMALL = {
    "fit_exp6.ipynb": 'DX = "16e-3"\nMODE = "frozen"\nPOLISH_ITER = 1\nMODELS = ["oh", "kv", "kin", "tot"]\n',
    "joint_arrhenius.ipynb": 'DX = "16e-3"\nMODE = "frozen"\nPOLISH_ITER = 1\nPOINT_MODE = "frozen"\n',
    "grid_landscape.ipynb": 'DX = "16e-3"\nN_C2, N_T = 12, 11\nBATCH = 64\nCOUPLED_SLICE = 0\n',
}


@pytest.mark.parametrize("name", sorted(SMALL))
def test_notebook_runs(name, tmp_path, fit_cache):
    nb = nbformat.read(ROOT / "notebooks" / name, as_version=4)
    cells = [c for c in nb.cells if "parameters" in c.get("metadata", {}).get("tags", [])]
    assert len(cells) == 1, "one cell tagged 'parameters'"
    cells[0].source = SMALL[name] + f"CACHE_DIR = {str(fit_cache)!r}\nOUT_DIR = {str(tmp_path)!r}\n"
    client = nbclient.NotebookClient(nb, timeout=900, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute(env=dict(os.environ, DIFFSPH_CACHE=str(fit_cache), MPLBACKEND="Agg"))
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert pngs, "the notebook wrote its figures"
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors
