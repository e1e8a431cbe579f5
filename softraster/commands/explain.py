"""``softraster explain``: the derivation of one pixel, from the reference pipeline's stages."""

from __future__ import annotations

import argparse

from ..backends import DEFAULT_GL_MODE, GL_MODES
from ..errors import ParameterError
from .common import add_json, add_scene_overrides, apply_overrides, scene_from_source


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "explain",
        help="why one pixel has its triangle, depth and colour, with every number",
        description="Explain pixel X,Y (X the column, Y the row from the top, as fb.color[Y, X]) of the render of "
        "SOURCE (as for 'softraster render', with the same overrides): the candidate triangles and their edge "
        "functions with the fill rule, the depth test in draw order, the winner's vertices in every space, "
        "clipping, culling, barycentrics, depth codes and lighting. Computed by the reference pipeline's stages "
        "for that pixel alone; it agrees exactly with what 'softraster render' stores there (docs/explain.md).",
    )
    parser.add_argument("source", help="scene .toml, mesh file, or built-in mesh name[:key=value,...]")
    parser.add_argument("--pixel", required=True, metavar="X,Y", help="the pixel: column X, row Y from the top")
    parser.add_argument("--gl", action=argparse.BooleanOptionalAction, default=False,
                        help="also render with OpenGL (the gl extra) and compare the pixel (default: no)")
    parser.add_argument("--mode", choices=GL_MODES, default=None,
                        help="with --gl, GL's input: 'shared' (GL draws softraster's clip coordinates: coverage and "
                             "depth to the bit) or 'full' (GL's vertex shader transforms the mesh) (default: shared)")
    add_json(parser, "print the explanation as JSON (stable keys, docs/explain.md)")
    add_scene_overrides(parser)
    parser.set_defaults(func=run)


def run(arguments: argparse.Namespace) -> int:
    from ..explain import explain_pixel, format_report, parse_pixel, to_json

    pixel = parse_pixel(arguments.pixel)  # a bad --pixel is refused before the scene is read
    if arguments.mode is not None and not arguments.gl:
        raise ParameterError("--mode", "--gl too (the mode is GL's input)")
    scene = apply_overrides(scene_from_source(arguments.source, arguments.normalize), arguments)
    report = explain_pixel(scene, pixel, gl=arguments.gl, gl_mode=arguments.mode or DEFAULT_GL_MODE)
    print(to_json(report) if arguments.json else format_report(report))
    return 0
