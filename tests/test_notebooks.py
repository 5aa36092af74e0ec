"""Notebooks are executed at small size (JAXGROW_SMALL=1); their own cells assert against the
closed form, so an error or a failed check fails the test."""

import os
import pathlib

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((pathlib.Path(__file__).parent.parent / "notebooks").glob("*.ipynb"))
#: notebooks over ~45 s at small size run in the slow tier (the default tier has 8 minutes in
#: all; bifurcation.ipynb took 64 s)
SLOW = {"bifurcation.ipynb", "inverse_growth.ipynb", "layered_tubes.ipynb", "phase_diagram.ipynb"}


@pytest.mark.parametrize("path", [pytest.param(p, marks=pytest.mark.slow) if p.name in SLOW
                                  else p for p in NOTEBOOKS], ids=lambda p: p.name)
def test_notebook_runs(path, monkeypatch):
    monkeypatch.setenv("JAXGROW_SMALL", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(path.parent)}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    text = "".join(o.get("text", "") for o in outputs if o.get("output_type") == "stream")
    assert "converged" in text


def test_there_are_notebooks():
    assert len(NOTEBOOKS) >= 1
