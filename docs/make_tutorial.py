"""Regenerate the generated parts of docs/tutorial.md, so that they cannot drift from the code:

* every region ``<!-- include PATH NAME -->`` ... ``<!-- end include -->`` gets the current source of
  the top-level function or class NAME of PATH (a file of the repository), as a python block;
* every region ``<!-- run softraster ARGS -->`` ... ``<!-- end run -->`` gets what that command
  prints (run in-process, from the repository root), as a text block;
* the stage pictures the tutorial links under ``images/tutorial/<scene>/`` are drawn by
  ``softraster stages`` for the scenes of :data:`SCENES`, and copied there (only those linked).

Run from anywhere: ``.venv/bin/python docs/make_tutorial.py`` (``--check`` reports what is stale
and changes nothing; exit 1 when something is). tests/test_tutorial.py checks the includes, the
command output and that every linked image exists.
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import io
import os
import pathlib
import re
import shlex
import shutil
import sys
import tempfile

DOCS = pathlib.Path(__file__).resolve().parent
ROOT = DOCS.parent
TUTORIAL = DOCS / "tutorial.md"
IMAGES = DOCS / "images" / "tutorial"

#: The scenes the pictures come from: name -> the arguments of ``softraster stages`` (and explain).
SCENES = {
    # the icosphere seen from close by: the near plane cuts it (clipping), a pixel of a clipped face
    "sphere": ["icosphere:subdivisions=2", "--size", "160x120", "--eye", "0", "0.3", "1.9", "--near", "1.0",
               "--pixel", "95,10"],
    # a 4 x 4 plane whose border and diagonals run through pixel centres: the fill rule at work
    "plane": ["plane:segments_x=4,segments_y=4", "--size", "66x66", "--eye", "0", "0", "2", "--fov", "90",
              "--pixel", "16,16"],
}

INCLUDE = re.compile(r"(?P<head><!-- include (?P<path>\S+) (?P<name>\w+) -->\n)```python\n.*?```\n(?P<tail><!-- end include -->)",
                     re.S)
RUN = re.compile(r"(?P<head><!-- run softraster (?P<args>[^\n]*?) -->\n)```text\n.*?```\n(?P<tail><!-- end run -->)", re.S)
LINK = re.compile(r"!\[[^\]]*\]\((images/tutorial/(?P<scene>\w+)/(?P<file>[\w.-]+))\)")


def function_source(path: pathlib.Path, name: str) -> str:
    """The source lines of the top-level function or class ``name`` of ``path`` (decorators included)."""
    text = path.read_text(encoding="utf-8")
    for node in ast.parse(text).body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)) and node.name == name:
            first = min([node.lineno] + [d.lineno for d in node.decorator_list])
            return "\n".join(text.splitlines()[first - 1: node.end_lineno]) + "\n"
    raise SystemExit(f"{path.relative_to(ROOT)}: no top-level function or class {name!r} (docs/tutorial.md)")


def command_output(arguments: list[str]) -> str:
    """What ``softraster ARGS`` prints on stdout, run in-process from the repository root."""
    from softraster.cli import main

    out = io.StringIO()
    here = os.getcwd()
    os.chdir(ROOT)
    try:
        with contextlib.redirect_stdout(out):
            code = main(arguments)
    finally:
        os.chdir(here)
    if code:
        raise SystemExit(f"softraster {shlex.join(arguments)}: exit status {code}")
    return out.getvalue()


def available_commands() -> tuple[str, ...]:
    from softraster.cli import COMMANDS

    return COMMANDS


def filled(text: str) -> str:
    """``text`` with every include and run region regenerated."""
    text = INCLUDE.sub(lambda m: m["head"] + "```python\n" + function_source(ROOT / m["path"], m["name"]) + "```\n"
                       + m["tail"], text)
    commands = available_commands()

    def run(match):
        arguments = shlex.split(match["args"])
        if arguments[0] not in commands:
            body = f"(softraster {arguments[0]} is not available in this version)\n"
        else:
            body = command_output(arguments)
        return match["head"] + "```text\n" + body + "```\n" + match["tail"]

    return RUN.sub(run, text)


def make_images(text: str) -> list[pathlib.Path]:
    """Draw the stage pictures of every scene the tutorial links, copy the linked files to
    images/tutorial/<scene>/. Returns the files written."""
    wanted = {}
    for match in LINK.finditer(text):
        if match["scene"] not in SCENES:
            raise SystemExit(f"docs/tutorial.md links {match[1]}, but {match['scene']!r} is not a scene of SCENES")
        wanted.setdefault(match["scene"], set()).add(match["file"])
    written = []
    with tempfile.TemporaryDirectory() as scratch:
        for scene, files in sorted(wanted.items()):
            out = pathlib.Path(scratch) / scene
            command_output(["stages", *SCENES[scene], "--out", str(out)])
            target = IMAGES / scene
            target.mkdir(parents=True, exist_ok=True)
            for name in sorted(files):
                if not (out / name).is_file():
                    raise SystemExit(f"softraster stages wrote no {name} (linked by docs/tutorial.md)")
                shutil.copyfile(out / name, target / name)
                written.append(target / name)
    return written


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="only say whether tutorial.md is up to date")
    parser.add_argument("--no-images", action="store_true", help="leave the pictures as they are")
    arguments = parser.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    text = TUTORIAL.read_text(encoding="utf-8")
    new = filled(text)
    if arguments.check:
        print("docs/tutorial.md is up to date" if new == text else "docs/tutorial.md is stale: run docs/make_tutorial.py")
        return int(new != text)
    if new != text:
        from softraster.image_io import atomic_write

        with atomic_write(TUTORIAL, "w") as stream:
            stream.write(new)
        print(f"{TUTORIAL.relative_to(ROOT)}: regenerated")
    if not arguments.no_images:
        for path in make_images(new):
            print(f"{path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
