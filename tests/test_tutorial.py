"""The tutorial: docs/tutorial.ipynb runs from top to bottom (nbclient, a kernel on this very
Python)."""

from __future__ import annotations

import json
import pathlib
import sys

import pytest

from softraster.testing import running_in_ci

ROOT = pathlib.Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"


def _need(module: str):
    """Import ``module``; a failure in CI (where the notebook must run), a skip elsewhere."""
    try:
        return __import__(module)
    except ImportError as error:
        message = f"{module} is needed to execute docs/tutorial.ipynb (pip install -e '.[test]'): {error}"
        if running_in_ci():
            pytest.fail(message)
        pytest.skip(message)


def test_notebook_runs(tmp_path, monkeypatch):
    """Every cell runs without error, on a kernel of this interpreter (a kernelspec written here,
    so no other Python installed on the machine can be picked up)."""
    for module in ("nbclient", "nbformat", "ipykernel"):
        _need(module)
    import nbformat
    from nbclient import NotebookClient

    spec = tmp_path / "jupyter" / "kernels" / "softraster-test"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "softraster test", "language": "python"}))
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    notebook = nbformat.read(DOCS / "tutorial.ipynb", as_version=4)
    assert not any(cell.get("outputs") for cell in notebook.cells if cell.cell_type == "code")  # stored clean
    client = NotebookClient(notebook, kernel_name="softraster-test", timeout=120, allow_errors=False,
                            resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    outputs = [output for cell in notebook.cells if cell.cell_type == "code" for output in cell.outputs]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) >= 8  # the first Framebuffer and every stage picture show as images
    first = notebook.cells[1].outputs
    assert any("image/png" in o.get("data", {}) for o in first)  # Framebuffer._repr_png_
    text = "".join(o.get("text", "") for o in outputs)
    assert "same visible faces everywhere: True" in text
    assert "the shared diagonal's centres, drawn once each" in text
