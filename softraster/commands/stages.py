"""``softraster stages``: a picture of every pipeline stage of one frame (its depth buffer and
objects as the scene says), and a contact sheet."""

from __future__ import annotations

import argparse

from .common import add_scene_overrides, apply_overrides, scene_from_source


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "stages",
        help="a picture of every pipeline stage of one frame, with a contact sheet",
        description="Render SOURCE (a scene .toml, a mesh file or a built-in mesh, as for 'softraster render') "
        "through the engine's stage functions and write one captioned picture per stage to DIR: "
        "01_clip.png (the mesh against the view volume in clip space and NDC, clipped faces marked), "
        "02_snap.png (the snapped corners on the 1/256 grid around --pixel), 03_coverage.png (coverage, "
        "the pixel centres exactly on an edge marked by what the fill rule decided), 04_depth_raw.png, "
        "05_depth_linear.png (the report's Z'), 06_triangle_id.png, 07_shaded.png, and contact_sheet.png. "
        "The frame is sr.render's, bit for bit: the scene's depth buffer (depth_format, depth_mode, or "
        "--depth-format / --depth-mode; the depth caption gives the stored codes of a unorm buffer) and "
        "its [[object]] tables, drawn in order in one pass. "
        "Needs matplotlib (pip install 'softraster[plots]'). Every output is checked before any work, "
        "and the files are renamed into place together after every picture was written: a run that fails "
        "leaves no new file and the previous ones as they were.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("source", help="scene .toml, mesh file, or built-in mesh name[:key=value,...]")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    parser.add_argument("--pixel", metavar="X,Y",
                        help="pixel the snapping crop is centred on: column X, row Y from the top (default: the "
                        "first pixel whose centre lies on an edge, else the covered pixel nearest the centre)")
    add_scene_overrides(parser)
    parser.set_defaults(func=run)


def run(arguments: argparse.Namespace) -> int:
    from ..conventions import validate_pixel
    from ..image_io import OutputSet
    from ..stages import precision_note, require_matplotlib, stage_paths, write_stages

    require_matplotlib()  # before the folder is made
    pixel = None if arguments.pixel is None else validate_pixel(arguments.pixel)  # before the scene is read
    with OutputSet() as outputs:  # every file checked first; all renamed into place at the end, or none
        folder = outputs.folder(arguments.out, "--out")
        outputs.add_all(stage_paths(folder))
        scene = apply_overrides(scene_from_source(arguments.source, arguments.normalize), arguments)
        if pixel is not None:
            validate_pixel(pixel, scene.size)
        output = write_stages(scene, folder, pixel, outputs=outputs)
    width, height = scene.size
    x, y = output.pixel
    for path, stage in zip(output.files, output.stages):
        print(f"{path}: {stage.title}")
    print(f"{output.sheet}: contact sheet ({scene.name}, {width}x{height}, {scene.shading}{precision_note(scene)}, "
          f"pixel {x},{y})")
    return 0
