"""``softraster view``: the report's interactive viewer, OpenGL and the numpy oracle side by side
with their difference (docs/viewer.md).

    softraster view [SOURCE] [scene overrides]
    softraster view SOURCE --screenshot window.png [--frames N] [--panels-out DIR] [--state-out state.json]

Exit status: 0; with --screenshot, 1 when the comparison exceeds its tolerance; 2 for bad input
or when the window cannot open (no display: run under xvfb-run, see --help).
"""

from __future__ import annotations

import argparse
import math

from .common import (add_scene_overrides, apply_overrides, carries_lights, plane_overrides, positive_int,
                     scene_from_source, size_argument, wants_fit)


#: The smallest window the viewer lays out: the controls column and three panels beside it.
MIN_WINDOW = (640, 400)


#: Where the viewer's save button writes when --save-dir is not given.
SAVE_DIR_DEFAULT = "softraster_view"


def window_argument(text: str) -> tuple[int, int]:
    """'1280x800' -> (1280, 800), at least :data:`MIN_WINDOW` (and at most 16384 a side)."""
    width, height = size_argument(text)
    if not (MIN_WINDOW[0] <= width <= 16384 and MIN_WINDOW[1] <= height <= 16384):
        raise argparse.ArgumentTypeError(f"expected a window of at least {MIN_WINDOW[0]}x{MIN_WINDOW[1]} (and at "
                                         f"most 16384 a side), got {width}x{height}")
    return width, height


def seconds_argument(text: str) -> float:
    """A positive, finite number of seconds."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds > 0, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a number of seconds > 0, got {text}")
    return value


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "view",
        help="interactive viewer: OpenGL, softraster and their difference side by side",
        description="Open the report's model viewer on SOURCE (a scene .toml, a mesh file or a built-in mesh; "
        "default: the report's monkey when suzanne.obj is found, else an icosphere): fov, near, far, program, "
        "model, light and material controls; the live OpenGL image, the numpy render and their difference with "
        "the numbers of softraster compare; a pixel inspector. Needs the viewer extra (pip install "
        "'softraster[viewer]') and a display; without one: xvfb-run -a -s '-screen 0 1280x800x24' softraster view. "
        "With --screenshot it runs headless: N frames, waits for the full-size numpy render of the final state, "
        "writes the files and exits 0, or 1 when the comparison fails its tolerance.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("source", nargs="?", help="scene .toml, mesh file, or built-in mesh name[:key=value,...]")
    parser.add_argument("--screenshot", metavar="PNG", help="headless: write the whole window to PNG and exit")
    parser.add_argument("--frames", type=positive_int, default=3, metavar="N",
                        help="headless: run at least N frames before the final state is written")
    parser.add_argument("--panels-out", metavar="DIR", help="headless: write DIR/gl.png, softraster.png, diff.png")
    parser.add_argument("--state-out", metavar="JSON", help="headless: write the state and comparison numbers")
    parser.add_argument("--window", type=window_argument, default=(1280, 800), metavar="WxH",
                        help=f"window size (at least {MIN_WINDOW[0]}x{MIN_WINDOW[1]}; default 1280x800)")
    parser.add_argument("--mode", choices=("shared", "full"), default="shared",
                        help="GL input mode of the OpenGL panel and of the comparison (as softraster compare)")
    parser.add_argument("--tolerance", action="append", metavar="KEY=VALUE",
                        help="override a bound of the comparison, as softraster compare --tolerance takes it "
                        "(e.g. color_max_abs=1e-3, or a profile: exact, shared, full)")
    parser.add_argument("--inspect", type=int, nargs=2, metavar=("COLUMN", "ROW"),
                        help="start with the inspector pinned on this pixel (row 0 at the top)")
    parser.add_argument("--save-dir", default=SAVE_DIR_DEFAULT, metavar="DIR",
                        help="where the save button (Ctrl+S) writes each view (scene.toml and the panels)")
    parser.add_argument("--timeout", type=seconds_argument, default=120.0, metavar="S",
                        help="headless: give up when the renders have not settled after S seconds")
    add_scene_overrides(parser)
    parser.set_defaults(func=run)


#: The files --panels-out writes into its folder (softraster.viewer.app.write_view).
PANEL_FILES = ("gl.png", "softraster.png", "diff.png")


def check_view_outputs(arguments: argparse.Namespace) -> None:
    """Check the headless outputs before the window opens: --screenshot a writable name ending in
    .png, --state-out one ending in .json, --panels-out a folder (or one that can be made) whose
    three PNG names are no folders, and no two outputs the same file. OutputError otherwise."""
    import os

    from ..image_io import check_extension, check_output_folder, check_output_paths

    paths = []
    if arguments.screenshot is not None:
        (screenshot,) = check_output_paths(arguments.screenshot)
        paths.append(check_extension(screenshot, ".png", "the window is written as PNG", "--screenshot"))
    if arguments.state_out is not None:
        (state,) = check_output_paths(arguments.state_out)
        paths.append(check_extension(state, ".json", "the state is written as JSON", "--state-out"))
    if arguments.panels_out is not None:
        folder = check_output_folder(arguments.panels_out, "--panels-out")
        panels = [os.path.join(folder, name) for name in PANEL_FILES]
        if os.path.isdir(folder):
            check_output_paths(*panels)
        paths += panels
    check_output_paths(*(p for p in paths if os.path.isdir(os.path.dirname(os.path.abspath(p)))))  # none twice


def run(arguments: argparse.Namespace) -> int:
    check_view_outputs(arguments)  # every output path, before the viewer is imported or the window opens
    if arguments.save_dir != SAVE_DIR_DEFAULT:  # named: checked now (the default only when something is saved)
        from ..image_io import check_output_folder

        arguments.save_dir = check_output_folder(arguments.save_dir, "--save-dir")
    from ..viewer.app import Automation, run_viewer
    from ..viewer.state import ViewerState, default_scene

    headless = arguments.screenshot or arguments.panels_out or arguments.state_out
    if (arguments.panels_out or arguments.state_out) and not arguments.screenshot:
        from ..errors import ParameterError

        raise ParameterError("--panels-out / --state-out", "--screenshot too (the headless run)")
    base = scene_from_source(arguments.source, arguments.normalize) if arguments.source else default_scene()
    scene = apply_overrides(base, arguments)
    state = ViewerState(scene, follow_panel=arguments.size is None, mode=arguments.mode,
                        tolerances=arguments.tolerance, refit=wants_fit(base, arguments),
                        carry_lights=wants_fit(base, arguments) and carries_lights(base, arguments),
                        planes=plane_overrides(arguments))
    automation = None
    if headless:
        automation = Automation(screenshot=arguments.screenshot, frames=arguments.frames,
                                panels_out=arguments.panels_out, state_out=arguments.state_out,
                                timeout=arguments.timeout)
    if arguments.inspect is not None and (min(arguments.inspect) < 0):
        from ..errors import ParameterError

        raise ParameterError("--inspect", "a pixel (column, row) with both >= 0", tuple(arguments.inspect))
    if arguments.inspect is not None and arguments.size is not None:  # a fixed frame: the pixel must be in it
        width, height = state.scene.size
        if arguments.inspect[0] >= width or arguments.inspect[1] >= height:
            from ..errors import ParameterError

            raise ParameterError("--inspect", f"a pixel with column < {width} and row < {height} (--size "
                                 f"{width}x{height})", tuple(arguments.inspect))
    if arguments.inspect is not None and arguments.size is None:  # the frame follows its panel, inside the window
        width, height = arguments.window
        if arguments.inspect[0] >= width or arguments.inspect[1] >= height:
            from ..errors import ParameterError

            raise ParameterError("--inspect", f"a pixel of the frame, which follows its panel inside the {width}x{height} "
                                 f"window (column < {width} and row < {height} at the very most; --size fixes the frame)",
                                 tuple(arguments.inspect))
    status, app = run_viewer(state, automation, window_size=arguments.window, save_dir=arguments.save_dir,
                             pinned=arguments.inspect)
    if automation is not None:
        if arguments.inspect is not None and app.pinned is not None and tuple(app.pinned) != tuple(arguments.inspect):
            from ..errors import warn  # the status line says it in the window; here the terminal does

            width, height = state.scene.size
            warn(f"--inspect {tuple(arguments.inspect)}: outside the {width}x{height} frame that followed its panel; "
                 f"the inspector pinned {tuple(app.pinned)} (--size fixes the frame)")
        numbers = app.session.difference.numbers
        print(f"softraster view: {scene.name}, {scene.shading}, {state.scene.size[0]}x{state.scene.size[1]}: "
              f"coverage mismatches {numbers['coverage_mismatches']}, triangle mismatches "
              f"{numbers['triangle_mismatches']}, depth {numbers['depth_max_abs']:.3g}, colour "
              f"{numbers['color_max_abs']:.3g}: {'PASS' if numbers['passed'] else 'FAIL'}"
              + (f"; {arguments.screenshot}" if arguments.screenshot else ""))
    return status
