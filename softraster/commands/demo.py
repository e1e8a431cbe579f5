"""``softraster demo``: render the embedded demo scene (built-in meshes, all six shadings) to
PNG files and a contact sheet. Needs no file from outside the package."""

from __future__ import annotations

import argparse
import os
from importlib import resources

from ..figures import figure_paths, load_figure, write_figure
from ..image_io import OutputSet
from .common import add_progress, progress, size_argument


def demo_scene_path() -> str:
    """The demo figure file shipped in the package (softraster/scenes/demo.toml)."""
    return os.fspath(resources.files("softraster") / "scenes" / "demo.toml")


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="render the built-in demo scene (all six shadings) to PNGs",
        description="Render the demo scene shipped with softraster (a torus and an icosphere, built-in meshes, "
        "each in the six shadings depth, linear_depth, gouraud, phong, flat and normals) to one PNG per image "
        "and a labelled contact sheet DIR/demo.png, and print their paths. Needs no file from outside the package. "
        "Every output is checked before rendering, and the files are renamed into place together at the end: a "
        "run that fails leaves no new file and the previous ones as they were.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--out", default="demo", metavar="DIR", help="output folder (created if missing)")
    parser.add_argument("--size", type=size_argument, metavar="WxH", help="size of each image (default 192x192)")
    add_progress(parser)
    parser.set_defaults(func=run)


def run(arguments: argparse.Namespace) -> int:
    figure = load_figure(demo_scene_path(), size=arguments.size)
    with OutputSet() as outputs:  # every file checked first; all renamed into place at the end, or none
        folder = outputs.folder(arguments.out, "--out")
        path, panel_paths = figure_paths(figure, folder, panels=True)
        outputs.add_all([*panel_paths, path])
        bar = progress(arguments, len(figure.panels), "demo")
        try:
            output = write_figure(figure, folder, bar, panels=True, outputs=outputs)
        finally:
            bar.close()
    for path in output.panel_paths:
        print(path)
    print(output.path)
    return 0
