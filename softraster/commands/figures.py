"""``softraster figures``: render the report's figures (scene files with a [figure] table)
as labelled contact sheets, one PNG per figure."""

from __future__ import annotations

import argparse

from ..errors import OutputError, ParameterError, SceneError
from ..figures import (default_scenes_folder, figure_from_data, figure_paths, find_figure_data, select_figures,
                       write_figure)
from ..image_io import OutputSet
from .common import add_progress, progress, size_argument


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "figures",
        help="render the report's figures as labelled contact sheets",
        description="Render every figure of the scenes folder (each .toml file with a [figure] table) as a "
        "contact sheet DIR/<name>.png: the title, the panels captioned with the parameter that changes, and "
        "the caption. Meshes named in the scenes are looked up beside the scene file, then in "
        "SOFTRASTER_MESH_PATH (default: the project's ../shared/meshes). Every output is checked before rendering, "
        "and the files are renamed into place together at the end: a run that fails leaves no new file and the "
        "previous ones as they were.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--out", metavar="DIR", help="output folder (created if missing; required unless --list)")
    parser.add_argument("--only", action="append", metavar="NAME",
                        help="render only this figure: a name such as fig10_monkey_shading, or a prefix such as "
                        "fig10 (repeat, or separate with commas)")
    parser.add_argument("--size", type=size_argument, metavar="WxH",
                        help="size of every panel (default: each scene's own; an aspect sweep is scaled)")
    parser.add_argument("--scenes", metavar="DIR", default=None,
                        help=f"folder of the scene files (default: {default_scenes_folder()})")
    parser.add_argument("--panels", action="store_true", help="also write each panel as DIR/<name>_<NN>_<label>.png")
    parser.add_argument("--list", action="store_true", help="list the figures and their panels; render nothing")
    add_progress(parser)
    parser.set_defaults(func=run)


def run(arguments: argparse.Namespace) -> int:
    if arguments.scenes == "":  # not the default folder: an empty name names none
        raise ParameterError("--scenes", f"a folder of scene files (leave the option out for {default_scenes_folder()})",
                             "")
    folder = arguments.scenes or str(default_scenes_folder())
    found = find_figure_data(folder)  # each file parsed once, built below from what was parsed
    paths = select_figures(list(found), arguments.only, parameter="--only")
    if not paths:
        raise SceneError(f"{folder}: no figure files (.toml with a [figure] table)")
    figures, problems = [], []
    for path in paths:  # load (and validate) everything before rendering anything
        try:
            figures.append(figure_from_data(found[path], path, size=arguments.size))
        except SceneError as error:
            problems.append(str(error))
    if len(problems) == 1:  # one line, as every error
        raise SceneError(problems[0])
    if problems:  # several: each on its own line, after a count
        raise SceneError(f"{len(problems)} figure(s) cannot be built:\n  " + "\n  ".join(problems))
    if arguments.list:
        for figure in figures:
            print(f"{figure.name}: {figure.title} ({len(figure.panels)} panels)")
            for panel in figure.panels:
                width, height = panel.scene.size
                print(f"    {panel.label}  [{panel.scene.shading}, {width}x{height}]")
        return 0
    if arguments.out is None:
        raise ParameterError("--out", "the output folder (a folder name; only --list needs none)")
    with OutputSet() as outputs:  # every file checked first; all renamed into place at the end, or none
        out = outputs.folder(arguments.out, "--out")
        for figure in figures:
            path, panel_paths = figure_paths(figure, out, panels=arguments.panels)
            try:
                outputs.add_all([*panel_paths, path])
            except OutputError as error:  # which figure made the name (a panel's file is named by its label)
                raise OutputError(f"figure {figure.name} ({figure.path}): {error}"
                                  + (" (--panels names each panel's file by its number and label)"
                                     if arguments.panels else "")) from None
        bar = progress(arguments, sum(len(f.panels) for f in figures), "figures")
        written = []
        try:
            for figure in figures:
                written.append(write_figure(figure, out, bar, panels=arguments.panels, outputs=outputs))
        finally:
            bar.close()
    for figure, output in zip(figures, written):
        height, width = output.sheet.image.shape[:2]
        print(f"{output.path}: {figure.title}, {len(figure.panels)} panels, {width}x{height}")
        for panel_path in output.panel_paths:
            print(f"    {panel_path}")
    return 0
