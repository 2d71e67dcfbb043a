"""The tutorial notebook examples/discover_missing_effect.ipynb runs top to bottom (nbclient, the venv's python as kernel).

Its own assertions are the checks: the hidden effect is named by diagnose, its size is fitted
within 5 %, the position error falls by more than 90 %, the fitted model predicts a new hop's apex
within 1 cm. Slow: three trials, a diagnosis and a fit (about 1 min on an idle machine).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "examples" / "discover_missing_effect.ipynb"


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_tutorial_notebook_runs(tmp_path, monkeypatch):
    import nbformat
    from nbclient import NotebookClient

    # the kernel is this interpreter (jupyter_client puts sys.executable for the spec's 'python'),
    # importing this tree, plotting without a display
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = NotebookClient(
        nb, kernel_name="python3", timeout=600, resources={"metadata": {"path": str(tmp_path)}}, allow_errors=False
    )
    client.execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    text = "".join(o.get("text", "") for o in outputs)
    assert "The model most likely lacks 'climb_inflow'" in text
    figures = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(figures) >= 4  # comparison before and after, diagnosis, fit, new flight
