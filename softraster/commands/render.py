"""``softraster render``: render a scene file, a mesh file or a built-in mesh to a PNG."""

from __future__ import annotations

import argparse

from ..image_io import check_output_path, save_arrays, save_png
from .common import add_scene_overrides, apply_overrides, scene_from_source


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "render",
        help="render a scene, mesh file or built-in mesh to PNG",
        description="Render SOURCE (a scene .toml, a mesh file trimesh reads, or a built-in mesh such as "
        "'icosphere' or 'torus:major_radius=1.2') to an 8-bit PNG.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("source", help="scene .toml, mesh file, or built-in mesh name[:key=value,...]")
    parser.add_argument("-o", "--output", default="render.png", help="output PNG")
    parser.add_argument("--save-arrays", metavar="NPZ", help="also write color, depth, triangle_id, bary to an .npz")
    parser.add_argument("--backend", choices=("numpy", "gl"), default="numpy", help="renderer")
    add_scene_overrides(parser)
    parser.set_defaults(func=run)


def run(arguments: argparse.Namespace) -> int:
    for path in filter(None, (arguments.output, arguments.save_arrays)):  # refuse before writing either
        check_output_path(path)
    scene = apply_overrides(scene_from_source(arguments.source, arguments.normalize), arguments)
    framebuffer = scene.render(backend=arguments.backend)
    save_png(framebuffer.color, arguments.output)
    if arguments.save_arrays:
        save_arrays(arguments.save_arrays, **framebuffer.arrays())
    width, height = scene.size
    covered = int(framebuffer.coverage.sum())
    print(f"{arguments.output}: {scene.name}, {width}x{height}, {scene.shading}, {covered} pixels covered "
          f"({framebuffer.info.get('renderer', arguments.backend)})")
    return 0
