"""``softraster compare``: numpy against OpenGL, pixel by pixel, on scene files (see docs/compare.md).

    softraster compare SCENE.toml [SCENE...] [--mode shared|full] [--out DIR] [--json]
                       [--tolerance KEY=VALUE ...] [scene overrides]

Each scene (a figure file: each of its panels) is rendered with the numpy renderer and with GL
(softraster.gl, input mode ``--mode``) and compared with softraster.compare. Exit status: 0 when
every comparison holds its tolerances, 1 when one is exceeded, 2 for bad input (unknown or
malformed scenes, bad tolerances, no OpenGL, an output folder that cannot be written).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from ..compare import DEFAULT_MODE, MODES, compare_scene, image_paths, resolve_scene_tolerances, summary
from ..errors import warnings_named
from ..figures import slug
from ..image_io import OutputSet
from .common import add_json, add_progress, add_scene_overrides, apply_overrides, progress, scenes_from_sources

#: The JSON report's file name in --out.
JSON_NAME = "compare.json"


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "compare",
        help="compare the numpy renderer with OpenGL, pixel by pixel",
        description="Render each SCENE (a scene .toml, every panel of a figure file, or every .toml of a folder) "
        "with the numpy renderer and with OpenGL (moderngl, headless EGL: Mesa llvmpipe or a GPU), and compare: "
        "coverage mismatches (count and pixels), triangle ids (with exact depth ties), depth |difference| "
        "(absolute and float32 ulps), colour |difference| and percentiles on pixels showing the same face, "
        "identical 8-bit pixels, PSNR and SSIM. Tolerances: the acceptance of the mode (docs/compare.md, "
        "softraster.compare.TOLERANCES and EXCEPTIONS). Exit status 1 when a tolerance is exceeded, 2 for bad input.",
    )
    parser.add_argument("scenes", nargs="+", metavar="SCENE",
                        help="scene .toml file (figure files too), folder of them, mesh file or built-in mesh")
    parser.add_argument("--mode", choices=MODES, default=DEFAULT_MODE,
                        help="GL input: 'shared' (GL gets softraster's clip coordinates) or 'full' (GL's vertex "
                        "shader transforms)")
    parser.add_argument("--out", metavar="DIR",
                        help=f"write per comparison <name>.<mode>.diff.png (heat map) and "
                        f"<name>.<mode>.side_by_side.png (numpy | GL | difference), and {JSON_NAME}")
    add_json(parser, "print the report as JSON instead of text")
    parser.add_argument("--tolerance", action="append", metavar="KEY=VALUE",
                        help="override a bound: METRIC=VALUE (a ceiling), METRIC_min=VALUE (a floor), METRIC=none "
                        "(drop it), or a profile (exact, shared, full) whose bounds are added; METRIC is a metric of "
                        "softraster.compare.compare_framebuffers (e.g. color_max_abs=1e-3, ssim_min=0.99); repeat "
                        "or separate with commas")
    add_progress(parser)
    add_scene_overrides(parser)
    parser.set_defaults(func=run)


def load_comparisons(sources, arguments: argparse.Namespace) -> list[tuple[str | None, object]]:
    """(label, Scene) of every scene and figure panel of ``sources`` (scene files, folders of them,
    mesh files and built-in meshes, as ``softraster render`` takes them), with the overrides applied."""
    return [(label, apply_overrides(scene, arguments)) for label, scene in scenes_from_sources(sources)]


def output_stems(names) -> list[str]:
    """A distinct file-name stem per scene name: its slug, or the slug with _2, _3, ... (the first
    suffix no stem so far has: ['a', 'a', 'a_2'] -> ['a', 'a_2', 'a_2_2'])."""
    stems, used = [], set()
    for name in names:
        base = stem = slug(name)
        suffix = 2
        while stem in used:
            stem = f"{base}_{suffix}"
            suffix += 1
        used.add(stem)
        stems.append(stem)
    return stems


def run(arguments: argparse.Namespace) -> int:
    from ..version import __version__
    from ..gl import renderer_info

    items = load_comparisons(arguments.scenes, arguments)
    # bad tolerances are bad input, found before anything is rendered; resolved once, used as they are
    resolved = [resolve_scene_tolerances(scene, arguments.mode, arguments.tolerance) for _, scene in items]
    info = renderer_info()  # GLUnavailableError (status 2) before the first numpy render
    stems = output_stems(scene.name for _, scene in items)
    with OutputSet() as outputs:  # every file checked first; all renamed into place at the end, or none
        folder = json_path = None
        if arguments.out is not None:
            folder = outputs.folder(arguments.out, "--out")
            json_path = outputs.add(os.path.join(folder, JSON_NAME))
            for stem in stems:
                outputs.add_all(image_paths(folder, stem, arguments.mode).values())
        bar = progress(arguments, len(items), "compare")
        comparisons, documents = [], []
        try:
            for (label, scene), tolerances, stem in zip(items, resolved, stems):
                named = scene.name if label is None else f"{scene.name.split('#')[0]}, panel '{label}'"
                with warnings_named(named, empty_on_purpose=label is not None):  # which scene each warning is of
                    comparison = compare_scene(scene, arguments.mode, label=label, resolved=tolerances)
                document = comparison.to_json()
                if folder is not None:
                    document["images"] = comparison.write_images(folder, stem=stem, outputs=outputs)
                comparisons.append(comparison)
                documents.append(document)
                bar.step(f"{comparison.title}: {'ok' if comparison.passed else 'FAIL'}")
        finally:
            bar.close()
        failed = [c for c in comparisons if not c.passed]
        report = {
            "softraster_version": __version__,
            "mode": arguments.mode,
            "renderer": info["renderer"],
            "gl_version": info["version"],
            "gl_vendor": info["vendor"],
            "passed": not failed,
            "summary": {"comparisons": len(comparisons), "passed": len(comparisons) - len(failed),
                        "failed": len(failed)},
            "comparisons": documents,
        }
        text = json.dumps(report, indent=2, sort_keys=True) + "\n"
        if json_path is not None:
            outputs.write(json_path, text)
    if arguments.json:
        sys.stdout.write(text)
    else:
        print(f"softraster compare: numpy against {info['renderer']}, OpenGL {info['version']}, mode {arguments.mode}")
        for comparison, document in zip(comparisons, documents):
            print()
            print(comparison.report())
            if "images" in document:
                print(f"  images      {document['images']['diff']}, {document['images']['side_by_side']}")
        print()
        for comparison in failed:
            print(f"FAILED {comparison.title} {comparison.shading} {comparison.mode}: {'; '.join(comparison.failures)}"
                  f"\n  {summary(comparison.metrics)}")
        verdict = "all within tolerance" if not failed else f"{len(failed)} EXCEEDED a tolerance"
        print(f"softraster compare: {len(comparisons)} comparison(s), {verdict}"
              + (f"; report {json_path}" if json_path else ""))
    return 1 if failed else 0
