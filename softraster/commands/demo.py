"""``softraster demo``: render the embedded demo scene (built-in meshes, all six shadings) to
PNG files and a contact sheet. Needs no file from outside the package."""

from __future__ import annotations

import argparse
import os
from importlib import resources

from ..errors import OutputError
from ..figures import ProgressBar, load_figure, write_figure
from .common import size_argument


def demo_scene_path() -> str:
    """The demo figure file shipped in the package (softraster/scenes/demo.toml)."""
    return os.fspath(resources.files("softraster") / "scenes" / "demo.toml")


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="render the built-in demo scene (all six shadings) to PNGs",
        description="Render the demo scene shipped with softraster (a torus and an icosphere, built-in meshes, "
        "each in the six shadings depth, linear_depth, gouraud, phong, flat and normals) to one PNG per image "
        "and a labelled contact sheet DIR/demo.png, and print their paths. Needs no file from outside the package.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--out", default="demo", metavar="DIR", help="output folder (created if missing)")
    parser.add_argument("--size", type=size_argument, metavar="WxH", help="size of each image (default 192x192)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    parser.set_defaults(func=run)


def run(arguments: argparse.Namespace) -> int:
    figure = load_figure(demo_scene_path(), size=arguments.size)
    try:
        os.makedirs(arguments.out, exist_ok=True)
    except OSError as error:
        raise OutputError(f"{arguments.out}: cannot create the output folder ({error.strerror})") from None
    progress = ProgressBar(len(figure.panels), enabled=not arguments.no_progress, label="demo")
    try:
        output = write_figure(figure, arguments.out, progress, panels=True)
    finally:
        progress.close()
    for path in output.panel_paths:
        print(path)
    print(output.path)
    return 0
