"""``softraster render``: render a scene file, a mesh file or a built-in mesh to an image."""

from __future__ import annotations

import argparse
import time
import warnings

from ..errors import SoftrasterWarning
from ..image_io import NPZ_WRITTEN_AS, OutputSet, save_arrays, save_image
from ..pipeline import warn_if_precision_unused
from .common import add_json, add_progress, add_scene_overrides, apply_overrides, elapsed, print_json
from .common import scene_from_source


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "render",
        help="render a scene, mesh file or built-in mesh to an image",
        description="Render SOURCE (a scene .toml, a mesh file trimesh reads, or a built-in mesh such as "
        "'icosphere' or 'torus:major_radius=1.2') to an 8-bit image in the format the output's extension names "
        "(.png, .jpg, .bmp, .tif, .webp, ...). A mesh file given on its own is framed by the camera (--fit), "
        "its default light moving with the view; a scene file keeps its camera. Every output is checked before "
        "rendering, and the outputs are renamed into place together once all were written: a run that fails "
        "leaves no new file and the previous ones as they were. A render that covers no pixel warns and says why.",
    )
    parser.add_argument("source", help="scene .toml, mesh file, or built-in mesh name[:key=value,...] "
                        "(softraster meshes lists them)")
    parser.add_argument("-o", "--output", default="render.png", help="output image; its extension names the format")
    parser.add_argument("--save-arrays", metavar="NPZ",
                        help="also write color, depth, triangle_id, bary (and depth_code for unorm depth buffers, "
                        "object_id for objects) to a compressed .npz (the name must end in .npz)")
    parser.add_argument("--backend", choices=("numpy", "gl"), default="numpy", help="renderer")
    add_json(parser, "print what was rendered and written as JSON (covered pixels, time, outputs)")
    add_progress(parser)
    add_scene_overrides(parser)
    parser.set_defaults(func=run)


def run(arguments: argparse.Namespace) -> int:
    output, arrays_path = arguments.output, arguments.save_arrays
    with OutputSet() as outputs:  # every output checked before rendering; renamed into place together, or none
        outputs.add(output, parameter="-o", image=True)  # its folder, and a format Pillow writes this image in
        if arrays_path is not None:  # not the same file, and a name ending in .npz
            outputs.add(arrays_path, parameter="--save-arrays", extension=".npz", written_as=NPZ_WRITTEN_AS)
        scene = apply_overrides(scene_from_source(arguments.source, arguments.normalize), arguments)
        start = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", SoftrasterWarning)
            with elapsed(arguments, f"render {scene.name}") as progress:
                progress.stage(f"{scene.size[0]}x{scene.size[1]} {scene.shading}")
                warn_if_precision_unused(scene.precision, arguments.backend, scene.shading)
                framebuffer = scene.render(backend=arguments.backend)
                render_seconds = time.perf_counter() - start
                progress.stage(f"writing {output}")
                written = {"image": output, "format": save_image(framebuffer.color, output, outputs=outputs)}
                if arrays_path is not None:
                    progress.stage(f"writing {arrays_path}")
                    save_arrays(arrays_path, outputs=outputs, **framebuffer.arrays())
                    written["arrays"] = arrays_path
    messages = []
    for warning in caught:  # shown as the command's warnings (one line each), and kept for --json
        if issubclass(warning.category, SoftrasterWarning):
            messages.append(str(warning.message))
        warnings.warn_explicit(warning.message, warning.category, warning.filename, warning.lineno)
    width, height = scene.size
    covered = int(framebuffer.coverage.sum())
    renderer = framebuffer.info.get("renderer", arguments.backend)
    if arguments.json:
        print_json({
            "source": arguments.source, "scene": scene.name, "size": [width, height], "shading": scene.shading,
            "depth_format": scene.depth_format, "depth_mode": scene.depth_mode,
            "precision": framebuffer.info.get("precision", scene.precision),
            "objects": None if scene.objects is None else len(scene.objects),
            "backend": arguments.backend, "renderer": renderer, "covered_pixels": covered,
            "pixels": width * height, "render_seconds": render_seconds,
            "total_seconds": time.perf_counter() - start, "outputs": written,
            "camera": {"eye": list(scene.camera.eye), "target": list(scene.camera.target),
                       "near": scene.camera.near, "far": scene.camera.far, "fov_y": scene.camera.fov_y},
            "warnings": messages,
        })
    else:
        extra = f", arrays {arrays_path}" if arrays_path else ""
        print(f"{output}: {scene.name}, {width}x{height}, {scene.shading}, {covered} pixels covered "
              f"({renderer}, {render_seconds:.2f} s){extra}")
    return 0
