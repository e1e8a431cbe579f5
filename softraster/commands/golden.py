"""``softraster golden``: generate, check and diff golden images (see docs/golden.md).

    softraster golden generate SCENES... --out DIR [--backend numpy|gl] [--jobs N | --scheduler ADDRESS] [--json]
    softraster golden check DIR [--tolerance SPEC] [--jobs N | --scheduler ADDRESS] [--json]
    softraster golden diff A B [--out diff.png] [--json]

Exit status: 0 when everything holds, 1 when a check or a bound of diff fails, 2 for bad input
(unknown scenes, unreadable or incompatible manifests, folders that cannot be written).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from .. import golden
from ..compare import (IMAGE_UNMEASURED, checked_scale, json_ready, named_bounds, reported_metrics, summary,
                       tolerance_failures)
from ..errors import ParameterError
from ..image_io import check_extension
from .common import add_jobs, add_json, add_progress, number_argument, progress


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "golden",
        help="generate, check and diff golden images",
        description="Golden images: reference renders of scene files with a manifest of what made them "
        "(generate), a re-render and comparison of every one of them (check), and a comparison of any two "
        "images or arrays with a heat map (diff). See docs/golden.md.",
    )
    actions = parser.add_subparsers(dest="action", metavar="ACTION")
    actions.required = True

    make = actions.add_parser(
        "generate", help="render scenes into a golden folder",
        description="Render each scene (scene .toml files, or folders of them) and write, per scene, an 8-bit "
        "PNG and an .npz (color, depth, triangle_id, bary; object_id and depth_code where the scene has them) into DIR, then DIR/manifest.json. Files are "
        "content-addressed and the manifest is written last, atomically: an interrupted run leaves the "
        "previous goldens intact. Output bytes do not depend on --jobs.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    make.add_argument("scenes", nargs="+", metavar="SCENE",
                      help="scene .toml file (a figure file: each of its panels, named <figure>#<k>) or folder of them")
    make.add_argument("--out", required=True, metavar="DIR", help="golden folder (created if missing)")
    make.add_argument("--backend", choices=golden.BACKENDS, default="numpy", help="renderer")
    add_jobs(make)
    add_scheduler(make)
    make.add_argument("--merge", action="store_true",
                      help="keep the folder's goldens of scenes not given (default: the folder holds exactly these)")
    make.add_argument("--force", action="store_true",
                      help="replace a folder whose manifest is unreadable or of an incompatible version")
    add_json(make, "print a summary of the run as JSON (scenes, files, where it ran, seconds)")
    add_progress(make)
    make.set_defaults(func=run_generate)

    verify = actions.add_parser(
        "check", help="re-render a golden folder's scenes and compare",
        description="Re-render every scene of DIR/manifest.json and compare with the stored arrays. One line "
        "per scene and a summary; exit status 1 when a scene fails (a tolerance exceeded, a scene file missing "
        "or changed, a stored file whose sha256 does not match), 2 when the manifest cannot be used.",
    )
    verify.add_argument("folder", metavar="DIR", help="golden folder (or its manifest.json)")
    verify.add_argument("--tolerance", action="append", metavar="SPEC",
                        help=f"a profile ({', '.join(golden.TOLERANCE_PROFILES)}; default "
                        f"{golden.DEFAULT_TOLERANCE} when numpy makes and renders every golden, else full with each scene's room "
                        "as softraster compare gives it) or METRIC=VALUE / METRIC_min=VALUE bounds on the metrics of "
                        "softraster.compare (e.g. color_max_abs=1e-4, ssim_min=0.99); repeat or separate with commas")
    verify.add_argument("--backend", choices=golden.BACKENDS, default=None,
                        help="re-render with this backend (default: the one each golden was made with)")
    add_jobs(verify, "re-render on N processes")
    add_scheduler(verify)
    add_json(verify)
    add_progress(verify)
    verify.set_defaults(func=run_check)

    differ = actions.add_parser(
        "diff", help="compare two images or arrays, with a heat map",
        description="Compare B with A (reference): PNG images or .npz arrays (softraster's). Two softraster .npz "
        "files are compared in full (coverage, triangle ids, depth, colour, 8-bit, SSIM); otherwise the colours, "
        "in 8-bit levels when either side is a PNG. With a bound, exit status 1 when it is exceeded.",
    )
    differ.add_argument("reference", metavar="A", help="reference PNG or .npz (e.g. a golden)")
    differ.add_argument("candidate", metavar="B", help="PNG or .npz to check against A")
    differ.add_argument("--out", metavar="PNG", help="write the difference heat map here")
    differ.add_argument("--scale", type=number_argument, default=None,
                        help="difference drawn white in the heat map (default: the largest)")
    differ.add_argument("--max-abs", type=number_argument, default=None,
                        help="a pixel differs when a channel differs by more than this (1/255 = one 8-bit level)")
    differ.add_argument("--max-differing-fraction", type=number_argument, default=None,
                        help="the largest fraction of differing pixels allowed (default 0 when --max-abs is given); "
                        "with this alone, a pixel differs when any channel does (--max-abs 0)")
    differ.add_argument("--ssim-min", type=number_argument, default=None,
                        help="the lowest SSIM allowed (given alone, the only bound: no pixel need be identical)")
    differ.add_argument("--tolerance", action="append", metavar="SPEC",
                        help="bounds on the metrics as for 'golden check' (arrays: every metric; images: colour)")
    add_json(differ, "print the metrics as JSON")
    differ.set_defaults(func=run_diff)


def add_scheduler(parser: argparse.ArgumentParser) -> None:
    """``--scheduler ADDRESS``: run the scenes on a Dask cluster instead of ``--jobs`` processes."""
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="render on a Dask cluster instead of --jobs processes: tcp://HOST:PORT of a running "
                        "'dask scheduler', or local / local:N for a LocalCluster of N worker processes for this run "
                        "(the dask extra; see docs/golden.md, 'On a cluster')")


def run_summary(executor, opened: float, started: float) -> dict:
    """What ran where, for --json: the executor's description, the seconds it took to start or
    connect (``connect_seconds``: a LocalCluster's start, a scheduler's answer) and the seconds
    of the run itself."""
    return {**executor.describe(), "connect_seconds": round(started - opened, 3),
            "seconds": round(time.perf_counter() - started, 3)}


def run_generate(arguments: argparse.Namespace) -> int:
    files = golden.find_scene_files(arguments.scenes)
    opened = time.perf_counter()
    with golden.task_executor(arguments.jobs, arguments.scheduler) as executor:  # connects before writing
        started = time.perf_counter()
        bar = progress(arguments, len(files), "golden")  # its total becomes the number of scenes (figure panels)
        try:
            result = golden.generate(files, arguments.out, backend=arguments.backend, merge=arguments.merge,
                                     force=arguments.force, progress=bar, executor=executor)
        finally:
            bar.close()
        run = run_summary(executor, opened, started)
    if arguments.json:
        json.dump({"folder": result.folder, "manifest": result.manifest, "backend": arguments.backend,
                   "scenes": len(result.entries), "written": result.written, "removed": result.removed, "run": run},
                  sys.stdout, indent=2, sort_keys=True)
        print()
        return 0
    print(f"{result.manifest}: {len(result.entries)} scene(s) ({arguments.backend}), {len(result.written)} file(s) "
          f"written, {len(result.removed)} removed")
    for entry in result.entries:
        outputs = entry["outputs"]
        print(f"    {entry['name']}: {outputs['png']['file']}, {outputs['npz']['file']}")
    return 0


def run_check(arguments: argparse.Namespace) -> int:
    # no --tolerance: golden.default_tolerances (exact when numpy makes and renders every golden, else full
    # with each scene's room, compare.scene_allowances)
    tolerances = golden.parse_tolerances(arguments.tolerance) if arguments.tolerance else None
    manifest = golden.read_manifest(arguments.folder)  # bad manifests fail before the progress bar
    opened = time.perf_counter()
    with golden.task_executor(arguments.jobs, arguments.scheduler) as executor:
        started = time.perf_counter()
        bar = progress(arguments, len(manifest["scenes"]), "golden check")
        try:
            report = golden.check(arguments.folder, tolerances=tolerances, backend=arguments.backend,
                                  progress=bar, executor=executor)
        finally:
            bar.close()
        run = run_summary(executor, opened, started)
    if arguments.json:
        json.dump({**report.to_json(), "run": run}, sys.stdout, indent=2, sort_keys=True)
        print()
    else:
        for result in report.scenes:
            print(golden.scene_line(result))
        failed = len(report.failed)
        verdict = "all passed" if not failed else f"{failed} FAILED"
        print(f"golden check {report.folder}: {len(report.scenes)} scene(s), {verdict} (made by softraster "
              f"{report.made_by}, manifest format {report.format_version}; tolerances "
              f"{', '.join(f'{k}={v}' for k, v in sorted(report.tolerances.items())) or 'none'})")
    return 0 if report.passed else 1


def run_diff(arguments: argparse.Namespace) -> int:
    # every bound and the scale checked as typed, before anything is read (one rule: compare.bound_rule)
    golden.checked_image_bounds(arguments.max_abs or 0.0, arguments.max_differing_fraction or 0.0, arguments.ssim_min,
                                names=("--max-abs", "--max-differing-fraction", "--ssim-min"))
    if arguments.scale is not None:
        checked_scale("--scale", arguments.scale)
    tolerances = golden.parse_tolerances(arguments.tolerance) if arguments.tolerance else None
    if arguments.out is not None:  # the heat map is a PNG: a .txt name would hold one under the wrong name ('' none)
        check_extension(arguments.out, ".png", "the heat map is written as PNG", "--out")
    comparison = golden.compare(arguments.reference, arguments.candidate)
    bounded = any(v is not None for v in (arguments.max_abs, arguments.max_differing_fraction, arguments.ssim_min))
    max_abs = arguments.max_abs if arguments.max_abs is not None else 0.0
    pixel_bounded = arguments.max_abs is not None or arguments.max_differing_fraction is not None
    fraction = (arguments.max_differing_fraction if arguments.max_differing_fraction is not None
                else 0.0 if pixel_bounded else 1.0)  # --ssim-min alone bounds the SSIM, not the pixels
    failures = golden.image_failures(comparison, max_abs, fraction, arguments.ssim_min) if bounded else []
    if tolerances is not None:
        unmeasurable = [key for key in named_bounds(arguments.tolerance)
                        if comparison.kind != "arrays" and key.removesuffix("_min") in IMAGE_UNMEASURED]
        if unmeasurable:  # asked for by name: not a bound to pass silently
            raise ParameterError(f"--tolerance {unmeasurable[0]}", "bounds on colours alone: A and B are compared as "
                                 "images (a PNG, or an .npz without softraster's depth, triangle_id and bary), which "
                                 "have no coverage, faces, depth or barycentrics", ", ".join(unmeasurable))
        failures += tolerance_failures(comparison.metrics, tolerances=tolerances)
    scale = golden.save_heat_map(comparison, arguments.out, arguments.scale) if arguments.out else None
    metrics = comparison.metrics
    if arguments.json:
        report = {
            "reference": comparison.reference, "candidate": comparison.candidate, "kind": comparison.kind,
            "eight_bit": comparison.eight_bit, "size": list(comparison.size), "metrics": reported_metrics(metrics),
            "max_abs": comparison.max_abs, "differing_pixels": comparison.differing_count(max_abs),
            "differing_threshold": max_abs, "heat_map": arguments.out, "heat_map_scale": scale,
            "failures": failures, "passed": not failures,
        }
        json.dump(json_ready(report, golden.MAX_PIXELS_IN_JSON), sys.stdout, indent=2, sort_keys=True)
        print()
    else:
        width, height = comparison.size
        units = "8-bit levels" if comparison.eight_bit else "float"
        print(f"{comparison.reference} (A, reference) vs {comparison.candidate} (B): {width}x{height}, "
              f"{comparison.kind} ({units})")
        if comparison.kind == "arrays":
            print(f"    {summary(metrics)}")
        else:
            print(f"    colour max |difference| {golden.levels_text(comparison.max_abs, comparison.eight_bit)}, "
                  f"p99 {metrics['color_percentiles'][99.0]:.3g}, 8-bit identical "
                  f"{metrics['unorm8_identical_fraction']:.4%}")
        psnr = metrics.get("psnr")
        print(f"    PSNR {'n/a' if psnr is None else f'{psnr:.2f} dB'}, {golden.ssim_text(metrics)}"
              f", pixels differing by more than {max_abs:g}: {comparison.differing_count(max_abs)} "
              f"({comparison.differing_fraction(max_abs):.4%})")
        if arguments.out:
            print(f"    heat map: {arguments.out} (white = {scale:.6g})")
        for line in failures:
            print(f"    FAIL {line}")
    return 1 if failures else 0
