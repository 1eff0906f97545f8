"""docs/example.ipynb runs as shown (nbclient, a fresh kernel): the documented Python API
works, and its printed numbers respect the Hashin-Shtrikman bounds (asserted in the notebook)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

NOTEBOOK = Path(__file__).parents[1] / "docs" / "example.ipynb"


def test_the_example_notebook_runs(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()  # raises CellExecutionError (with the traceback) on any failing cell
    text = "\n".join(
        o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
    )
    assert re.search(r"\d+ pores, porosity 0\.(69|70)\d", text), text
    assert "k_eff = " in text and "HS bounds" in text
    assert "field (20, 20, 20)" in text
