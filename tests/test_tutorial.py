"""The tutorial: docs/tutorial.ipynb runs from top to bottom (nbclient, a kernel on this very
Python), and docs/tutorial.md's included code is the current source and its images exist."""

from __future__ import annotations

import json
import os
import pathlib
import re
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
    assert "reference == engine, bit for bit: True" in text


# --- docs/tutorial.md --------------------------------------------------------------------------

TUTORIAL = DOCS / "tutorial.md"
INCLUDE = re.compile(r"<!-- include (?P<path>\S+) (?P<name>\w+) -->\n```python\n(?P<code>.*?)```\n<!-- end include -->",
                     re.S)


def _function_source(path: pathlib.Path, name: str) -> str:
    """The source of top-level function or class ``name`` of ``path``, by the ast (independent of
    docs/make_tutorial.py)."""
    import ast

    text = path.read_text(encoding="utf-8")
    for node in ast.parse(text).body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)) and node.name == name:
            start = min([node.lineno] + [d.lineno for d in node.decorator_list])
            return "\n".join(text.splitlines()[start - 1: node.end_lineno]) + "\n"
    raise AssertionError(f"{path}: no function {name}")


def test_tutorial_includes_are_the_current_source():
    text = TUTORIAL.read_text(encoding="utf-8")
    includes = list(INCLUDE.finditer(text))
    assert len(includes) >= 8  # every stage has its code
    assert text.count("<!-- include ") == len(includes)  # no malformed region
    for match in includes:
        path = ROOT / match["path"]
        assert path.is_file(), match["path"]
        assert match["code"] == _function_source(path, match["name"]), (
            f"docs/tutorial.md's copy of {match['path']}:{match['name']} differs from the source: "
            f"run python docs/make_tutorial.py")


def test_tutorial_images_exist():
    text = TUTORIAL.read_text(encoding="utf-8")
    links = re.findall(r"!\[[^\]]*\]\(([^)\s]+)\)", text)
    assert len(links) >= 6
    for link in links:
        image = (TUTORIAL.parent / link).resolve()
        assert image.is_file(), link
        with open(image, "rb") as stream:
            assert stream.read(8) == b"\x89PNG\r\n\x1a\n", link


RUN = re.compile(r"<!-- run softraster (?P<args>[^\n]*?) -->\n```text\n(?P<output>.*?)```\n<!-- end run -->", re.S)


def test_tutorial_command_output_is_current(capsys):
    """The worked `softraster explain` example is what the command prints now."""
    import shlex

    from softraster.cli import main

    runs = list(RUN.finditer(TUTORIAL.read_text(encoding="utf-8")))
    assert any(shlex.split(m["args"])[0] == "explain" for m in runs)
    here = os.getcwd()
    os.chdir(ROOT)
    try:
        for match in runs:
            capsys.readouterr()
            assert main(shlex.split(match["args"])) == 0
            assert capsys.readouterr().out == match["output"], (
                f"docs/tutorial.md's output of softraster {match['args']} is stale: run python docs/make_tutorial.py")
    finally:
        os.chdir(here)
