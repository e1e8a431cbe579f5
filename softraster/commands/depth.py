"""``softraster depth``: the report's depth equations with numbers -- window depth, the
linearization back, the error and resolution of each storage format, and the quantified
form of the report's claim that depth "creates very little distinction" (docs/depth.md)."""

from __future__ import annotations

import argparse
import io
import json
import math
import os

import numpy as np

from .. import depth as D
from ..compare import json_ready
from ..conventions import COORDINATE_MAX, SAMPLES_MOST, checked_count
from ..errors import OutputError, ParameterError, SoftrasterError
from ..image_io import atomic_write, check_output_paths
from .common import add_json, number_argument


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "depth",
        help="tabulate window depth, linearization, storage error and resolution over [near, far]",
        description="Tabulate, for distances in [near, far]: the window depth (the report's Z-buffer), "
        "the distance linearized back (its Z'-buffer, float64 and float32 as a shader computes it), the "
        "absolute and relative error of the distance read back from each storage format, and the "
        "smallest distance step each format tells apart; then the numbers behind the report's claim "
        "that depth 'creates very little distinction'. Formats: " + ", ".join(D.FORMATS) + " (unorm8 is the "
        "8-bit gray of a PNG, what the report's figures show).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--near", type=number_argument, default=1.5,
                        help="near plane distance (> 0; 0 allowed with --projection orthographic)")
    parser.add_argument("--far", type=number_argument, default=20.0, help="far plane distance (> near)")
    parser.add_argument("--samples", type=int, default=11, help="number of distances tabulated (>= 2)")
    parser.add_argument("--spacing", choices=("linear", "geometric"), default="linear",
                        help="spacing of the tabulated distances")
    parser.add_argument("--projection", choices=D.PROJECTIONS, default="perspective",
                        help="perspective (the report's), infinite far plane, or orthographic")
    parser.add_argument("--fraction", type=number_argument, default=0.1,
                        help="claim: share of the depth range used by this first fraction of [near, far]")
    parser.add_argument("--step", type=number_argument, default=0.01,
                        help="claim: the distance beyond which each format no longer tells this step apart")
    parser.add_argument("--separation", type=number_argument, metavar="S",
                        help="z-fighting: per depth buffer format, the distance beyond which two surfaces S apart "
                        "along the view axis may store the same value (the nearer then wins only sometimes, in a "
                        "share S / resolution of the pixels), and where it wins only half and a tenth of the time")
    add_json(parser, "print JSON instead of tables (non-finite numbers as \"inf\" / \"nan\")")
    parser.add_argument("--plot", metavar="PNG",
                        help="draw Fig. 5 (window depth), Fig. 6 (linearized / far) and the resolution curves "
                        "(needs matplotlib: pip install 'softraster[plots]')")
    parser.set_defaults(func=run)


def distances(near: float, far: float, samples: int, spacing: str = "linear") -> np.ndarray:
    """(samples,) float64 distances from near to far inclusive."""
    samples = checked_count("samples", samples, 2, SAMPLES_MOST)
    if spacing == "geometric" and not near > 0:  # a geometric grid needs a distance > 0 to start from
        raise ParameterError("--spacing geometric", "a near distance > 0 (an orthographic --near 0 takes linear)", near)
    if spacing == "geometric":
        grid = np.geomspace(near, far, samples)
    else:
        grid = np.linspace(near, far, samples)
    grid[0], grid[-1] = near, far
    return grid


def table(near: float, far: float, samples: int = 11, spacing: str = "linear", projection: str = "perspective") -> dict:
    """Columns of the table as (samples,) float64 arrays: distance, depth, depth_float32,
    linearized, linearized_float32, z_prime, and per format ("formats": {fmt: {...}})
    stored_depth, abs_error, rel_error, resolution. Values may be infinite: the float32
    linearization of a depth that rounded to 1 (a far plane 1e9 away), the resolution where a
    format's bucket is infinitely wide; :func:`softraster.compare.json_ready` writes them as "inf"."""
    near, far = D.analysis_planes(near, far, projection)
    d = distances(near, far, samples, spacing)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):  # inf where float32 runs out
        depth = D.to_depth(d, near, far, projection)
        depth32 = D.to_depth(d.astype(np.float32), near, far, projection)
        linearized = D.to_distance(depth, near, far, projection)
        columns = {
            "distance": d,
            "depth": depth,
            "depth_float32": depth32.astype(np.float64),
            "linearized": linearized,
            "linearized_float32": D.to_distance(depth32, near, far, projection).astype(np.float64),
            "z_prime": linearized / far,
        }
        formats = {}
        for fmt in D.FORMATS:
            error = D.storage_error(d, near, far, fmt, projection)
            formats[fmt] = {
                "stored_depth": D.quantize(depth, fmt),
                "abs_error": np.abs(error),
                "rel_error": np.abs(error) / np.maximum(d, 1e-300),  # orthographic allows d = 0
                "resolution": D.resolution(d, near, far, fmt, projection),
            }
    result = {key: np.asarray(value, dtype=np.float64) for key, value in columns.items()}
    result["formats"] = {fmt: {key: np.asarray(value, dtype=np.float64) for key, value in entry.items()}
                         for fmt, entry in formats.items()}
    return result


def _g(value: float, width: int = 10) -> str:
    value = float(value)
    if math.isnan(value):
        return "nan".rjust(width)
    if math.isinf(value):
        return ("inf" if value > 0 else "-inf").rjust(width)
    if value == 0.0:
        return "0".rjust(width)
    return f"{value:.{width - 7}e}".rjust(width) if abs(value) < 1e-3 or abs(value) >= 1e5 else f"{value:.6g}".rjust(width)


def table_notes(rows: dict) -> list[str]:
    """What a reader could take the wrong way in the tables, said of these rows: a depth that
    lands on a representable value (an abs error at rounding level: a coincidence of the sampled
    distance, not an exact format), the end rows' resolutions (the first and last values are
    reached from one side only: half a bucket), and float32's spacing near depth 0 (subnormal)."""
    notes = []
    distances = rows["distance"]
    exact = {fmt: [d for d, error in zip(distances, entry["abs_error"]) if 0 < d and error <= 1e-12 * d]
             for fmt, entry in rows["formats"].items()}
    inner = {fmt: [d for d in found if d not in (distances[0], distances[-1])] for fmt, found in exact.items()}
    listed = "; ".join(f"{fmt} at {', '.join(f'{d:g}' for d in found)}" for fmt, found in inner.items() if found)
    if listed:
        notes.append(f"Notes: an abs error near 0 where the others are not ({listed}) means the depth of that "
                     "distance happens to be a value the format stores, not that the format is exact there.")
    notes.append(("  " if listed else "Notes: ") + "the first and last rows' resolutions are half a bucket: the "
                 "format's first and last values are rounded to from one side only.")
    if "float32" in rows["formats"] and rows["depth"][0] == 0:
        notes.append("  float32 resolves far below its 24-bit steps near depth 0 (its spacing there is subnormal, "
                     "down to 1.4e-45), and its 'depth f32' at near (the float32 closed form of the mapping, "
                     "softraster.depth.window_depth) is that form's rounding, not 0; the renderers' own roundings "
                     "differ from it by a few ulps.")
    notes.append("")
    return notes


def format_report(rows: dict, summary: dict) -> str:
    """The tables and the claims as text."""
    out = io.StringIO()
    n, f = summary["near"], summary["far"]
    print(f"softraster depth: near {n:g}, far {f:g}, {summary['projection']} projection", file=out)
    print("", file=out)
    header = ["distance", "depth", "depth f32", "lin f64", "lin f32", "rel err f32", "z'=d/far"]
    print(" ".join(h.rjust(12) for h in header), file=out)
    for i, d in enumerate(rows["distance"]):
        rel32 = abs(rows["linearized_float32"][i] - d) / d if d else 0.0  # inf where float32 ran out
        values = [d, rows["depth"][i], rows["depth_float32"][i], rows["linearized"][i],
                  rows["linearized_float32"][i], rel32, rows["z_prime"][i]]
        print(" ".join(_g(v, 12) for v in values), file=out)
    print("", file=out)
    print("Storage: distance read back from each format (exact depth rounded once), and the smallest", file=out)
    print("distance step the format tells apart there (exact bucket width). 'depth read' is the window depth", file=out)
    print("the stored value stands for (reversed_float32 stores 1 - depth; unorm the code / (2^N - 1)).", file=out)
    for fmt, entry in rows["formats"].items():
        print("", file=out)
        print(f"  {fmt}", file=out)
        print("  " + " ".join(h.rjust(12) for h in ("distance", "depth read", "abs error", "rel error", "resolution")),
              file=out)
        for i, d in enumerate(rows["distance"]):
            values = [d, entry["stored_depth"][i], entry["abs_error"][i], entry["rel_error"][i], entry["resolution"][i]]
            print("  " + " ".join(_g(v, 12) for v in values), file=out)
    print("", file=out)
    for line in table_notes(rows):
        print(line, file=out)
    frac = summary["fraction"]
    if summary["projection"] == "orthographic":
        print("Orthographic depth is linear in distance: every part of [near, far] gets its share:", file=out)
    else:
        print("The report's claim, quantified (it says depth 'creates very little distinction amongst the depth", file=out)
        print("values of objects near the camera'; the numbers say the opposite: near is resolved best):", file=out)
    print(f"  the first {frac:.0%} of [near, far] uses {summary['share_first_fraction']:.1%} of the depth range [0, 1]",
          file=out)
    print(f"  the farther half of [near, far] uses {summary['share_last_half']:.1%} of it", file=out)
    print(f"  depth 0.5 is reached at distance {summary['distance_at_half_depth']:.6g} "
          f"({summary['fraction_at_half_depth']:.1%} of the distance range)", file=out)
    print(f"  d depth / d distance: {summary['slope_near']:.6g} at near, {summary['slope_far']:.6g} at far "
          f"(ratio {summary['slope_ratio']:.6g})", file=out)
    step = summary["step"]
    print(f"  per format: resolution at near and far, and where a step of {step:g} is no longer told apart:", file=out)
    for fmt, entry in summary["formats"].items():
        limit = entry["limit_distance"]
        where = "never within [near, far]" if limit is None else f"beyond {limit:.6g}"
        if entry.get("crossing_distance") is not None and limit is None:
            where += f" (the curve would cross at {entry['crossing_distance']:.6g})"
        print(f"    {fmt:17s} near {entry['resolution_near']:.3e}  far {entry['resolution_far']:.3e}  {where}", file=out)
    print("  (float32 and reversed_float32 resolutions are of storage alone; the float32 arithmetic of the", file=out)
    print("  pipeline adds the error of the 'lin f32' column -- see docs/depth.md)", file=out)
    return out.getvalue()


def check_plot_path(path) -> str:
    """``path`` if --plot can write its PNG there (a name ending in .png, in a writable folder),
    else OutputError naming --plot and the expected extension (the plot is always a PNG)."""
    if not path:
        raise OutputError("--plot: expected a file name ending in .png, got an empty name")
    (path,) = check_output_paths(path)
    if os.path.splitext(path)[1].lower() != ".png":
        raise OutputError(f"--plot {path}: expected a file name ending in .png (the plot is written as PNG)")
    return path


def plot(path: str, near: float, far: float, projection: str = "perspective", samples: int = 512,
         separation: dict | None = None) -> None:
    """Write :func:`depth_figure` (the report's Fig. 5, Fig. 6 and the resolution curves) to a PNG,
    atomically."""
    figure = depth_figure(near, far, projection, samples, separation)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", metadata={"Software": None})
    with atomic_write(path) as stream:
        stream.write(buffer.getvalue())


def depth_figure(near: float, far: float, projection: str = "perspective", samples: int = 512,
                 separation: dict | None = None):
    """The matplotlib Figure of ``softraster depth --plot``: Fig. 5, Fig. 6 and the resolution
    curves. separation: a :func:`separation_report`, drawn on the resolution curves: the separation
    S as a level, and for each buffer format a mark where its resolution reaches S (``told apart
    until``, solid) and where the float32 arithmetic may already make the two fight (``may fight
    from``, dotted); each mark's legend label holds its distance."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib.figure import Figure
    except ImportError:
        raise SoftrasterError(
            "--plot needs matplotlib, which is not installed: pip install 'softraster[plots]'"
        ) from None
    d = distances(near, far, samples, "geometric" if projection != "orthographic" else "linear")
    depth = D.to_depth(d, near, far, projection)
    figure = Figure(figsize=(17, 4.5), dpi=100)
    axes = figure.subplots(1, 3)
    axes[0].plot(d, depth, color="C0")
    axes[0].set(title="Fig. 5: window depth (Z-buffer)", xlabel="distance d = -z_eye", ylabel="window depth",
                xlim=(near, far), ylim=(0, 1))
    axes[1].plot(d, D.to_distance(depth, near, far, projection) / far, color="C1")
    axes[1].set(title="Fig. 6: linearized depth / far (Z'-buffer)", xlabel="distance", ylabel="z_e / far",
                xlim=(near, far), ylim=(0, 1))
    axes[1].axhline(near / far, color="gray", lw=0.8, ls="--")
    axes[1].annotate(f"near/far = {near / far:.3g}", (near, near / far), textcoords="offset points", xytext=(6, 6))
    curves = {fmt: D.resolution(d, near, far, fmt, projection) for fmt in D.FORMATS}
    for i, (fmt, curve) in enumerate(curves.items()):
        # unorm24 lies exactly under float32 beyond depth 0.5 (the same 24-bit spacing): dashed, on top
        dashed = fmt == "unorm24"
        axes[2].semilogy(d, curve, label="unorm24 (= float32 beyond depth 0.5)" if dashed else fmt, color=f"C{i}",
                         ls="--" if dashed else "-", zorder=3 if dashed else 2)
    # the float formats reach denormal spacings at depth 0 (float32) and 1 (reversed): keep the
    # axis on the unorm range, with the float curves dropping off its bottom there
    finite = [c[np.isfinite(c)] for c in curves.values()]
    low = 0.1 * float(np.min(curves["unorm24"]))
    high = 3.0 * max(float(np.max(c)) if c.size else 1.0 for c in finite)
    if separation is not None:
        s = separation["separation"]
        low, high = min(low, 0.3 * s), max(high, 3.0 * s)
        axes[2].axhline(s, color="black", lw=1.0, ls=(0, (6, 3)), label=f"separation S = {s:g}")
        for fmt, entry in separation["formats"].items():
            color = f"C{D.FORMATS.index(fmt)}"
            if entry["told_apart_until"] is None:  # no mark to draw: said in the legend
                axes[2].plot([], [], color=color, lw=1.2, label=f"{fmt}: told apart up to far")
            for key, style, words in (("told_apart_until", "-", "told apart until"), ("may_fight_from", ":", "may fight from")):
                if entry.get(key) is not None:
                    axes[2].axvline(entry[key], color=color, lw=1.2, ls=style, label=f"{fmt}: {words} {entry[key]:.4g}")
    axes[2].set(title="resolution: smallest distance step told apart", xlabel="distance",
                ylabel="distance step (log)", xlim=(near, far), ylim=(low, high))
    # beside the axes: inside, any corner covers a curve (unorm8 runs along the top)
    axes[2].legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    figure.suptitle(f"near {near:g}, far {far:g}, {projection}"
                    + ("" if separation is None else f"; two surfaces {separation['separation']:g} apart"))
    figure.tight_layout()
    return figure


#: Shares of the pixels the nearer surface still wins, reported by :func:`separation_report`.
WIN_SHARES = (1.0, 0.5, 0.1)


def separation_report(separation: float, near: float, far: float, projection: str = "perspective") -> dict:
    """Z-fighting of two surfaces ``separation`` apart along the view axis, per depth buffer
    format (softraster.depth.BUFFER_FORMATS): JSON-ready.

    Two stored values whose exact depths are closer than the format's resolution r(d) fall in one
    bucket (store the same value) with probability 1 - S / r(d) (locally uniform positions), and
    then the surface drawn first keeps the pixel. So the nearer surface, drawn second, wins
    everywhere up to ``told_apart_until`` (limit_distance(S): r(d) <= S), and beyond it only in a
    share S / r(d) of the pixels: ``nearer_wins_half_beyond`` (r = 2 S) and
    ``nearer_wins_tenth_beyond`` (r = 10 S), where that share is a prediction: where the float32
    error of the two depths is near a storage step or above (softraster.zfight.share_predicted_at),
    the rounding decides which wins, and the key is listed in ``share_by_rounding``. Those count storage alone; the pipeline's float32
    arithmetic errs too (the bound E of docs/depth.md, "The error of a fragment's depth"), so the
    nearer is certain to win only up to ``may_fight_from`` (softraster.zfight.onset_distance: the
    window-depth gap of the two falls to the quantisation plus both bounds there), which lies
    before ``told_apart_until``; between the two the winner is not decided by the geometry.
    None: not within [near, far]."""
    s = float(separation)
    if not math.isfinite(s) or s <= 0:
        raise ParameterError("separation", "a positive distance", separation)
    near, far = D.analysis_planes(near, far, projection)
    formats = {}
    for fmt in D.BUFFER_FORMATS:
        entry = {}
        for share, key in zip(WIN_SHARES, ("told_apart_until", "nearer_wins_half_beyond", "nearer_wins_tenth_beyond")):
            limit = D.limit_distance(s / share, near, far, fmt, projection)
            entry[key] = None if math.isinf(limit) else float(limit)
        entry["share_by_rounding"] = []  # the share keys whose distance the float32 error decides
        if projection == "perspective":  # the error bound models the perspective pipeline
            from ..zfight import onset_distance, share_predicted_at

            onset = onset_distance(s, near, far, fmt)
            entry["may_fight_from"] = None if math.isinf(onset) else onset
            for key in ("nearer_wins_half_beyond", "nearer_wins_tenth_beyond"):
                if entry[key] is not None and not share_predicted_at(entry[key], s, near, far, fmt)[0]:
                    entry["share_by_rounding"].append(key)  # E is near a step or above there: no share predicted
        else:
            entry["may_fight_from"] = None
        entry["resolution_near"] = float(D.resolution(near, near, far, fmt, projection))
        entry["resolution_far"] = float(D.resolution(far, near, far, fmt, projection))
        formats[fmt] = entry
    return {"separation": s, "near": near, "far": far, "projection": projection, "formats": formats}


def format_separation(report: dict) -> str:
    """:func:`separation_report` as text."""
    out = io.StringIO()
    s = report["separation"]
    print(f"softraster depth: two surfaces {s:g} apart, near {report['near']:g}, far {report['far']:g}, "
          f"{report['projection']} projection", file=out)
    print("The nearer surface (drawn second) wins everywhere up to 'told apart until'; beyond it the two may", file=out)
    print("store the same value, and then the one drawn first keeps the pixel: beyond it the nearer wins on", file=out)
    print("a share of about separation / resolution of the pixels (half of them at 'wins half beyond', a tenth", file=out)
    print("at 'wins 1/10 beyond'). With the float32 arithmetic's error bound the nearer is certain to win only up to", file=out)
    print("'may fight from' (before it; between the two the winner is not decided by the geometry).", file=out)
    print("", file=out)
    print("  " + " ".join(h.rjust(17) for h in ("format", "may fight from", "told apart until", "wins half beyond",
                                              "wins 1/10 beyond", "resolution near", "resolution far")), file=out)
    for fmt, entry in report["formats"].items():
        keys = ("may_fight_from", "told_apart_until", "nearer_wins_half_beyond", "nearer_wins_tenth_beyond")
        cells = ["(far)" if entry.get(key) is None else "(rounding)" if key in entry.get("share_by_rounding", ())
                 else f"{entry[key]:.6g}" for key in keys]
        print("  " + " ".join(c.rjust(17) for c in [fmt] + cells + [f"{entry['resolution_near']:.3e}",
                                                                    f"{entry['resolution_far']:.3e}"]), file=out)
    print("  (far): not within [near, far]. Resolutions of storage alone (softraster.depth.resolution); 'may fight", file=out)
    print("  from' adds the bound on the pipeline's float32 error (softraster.zfight.onset_distance, docs/depth.md).", file=out)
    if any(entry.get("share_by_rounding") for entry in report["formats"].values()):
        print("  (rounding): the float32 error of the two depths is near the storage step there or above it, so the", file=out)
        print("  share the nearer wins follows the rounding, not separation / resolution: no share is predicted", file=out)
        print("  (softraster.zfight.share_predicted_at).", file=out)
    return out.getvalue()


def check_options(arguments: argparse.Namespace) -> None:
    """The numbers of the command line, named as typed (--fraction, --step, --separation,
    --samples), before anything is computed: ParameterError naming the option otherwise."""
    fraction, step, separation = arguments.fraction, arguments.step, getattr(arguments, "separation", None)
    if not (math.isfinite(fraction) and 0.0 <= fraction <= 1.0):
        raise ParameterError("--fraction", "a fraction in [0, 1] of [near, far]", fraction)
    if not (math.isfinite(step) and step > 0.0):
        raise ParameterError("--step", "a positive finite distance", step)
    if separation is not None and not (math.isfinite(separation) and separation > 0.0):
        raise ParameterError("--separation", "a positive finite distance", separation)
    checked_count("--samples", arguments.samples, 2, SAMPLES_MOST)


def run(arguments: argparse.Namespace) -> int:
    near, far, projection = arguments.near, arguments.far, arguments.projection
    # the domain of the analysis, named as the command line spells it (--near, --far)
    near, far = D.analysis_planes(near, far, projection, names=("--near", "--far"))
    check_options(arguments)
    if arguments.plot is not None:  # refused before anything is computed: a .png name in a folder that can be written
        check_plot_path(arguments.plot)
    if getattr(arguments, "separation", None) is not None:
        separation = arguments.separation
        if not (math.isfinite(separation) and 0 < separation <= COORDINATE_MAX):  # named as the option, as --near is
            raise ParameterError("--separation", f"a finite distance in (0, {COORDINATE_MAX:g}]", separation)
        report = separation_report(separation, near, far, projection)
        if arguments.plot is not None:  # the resolution curves with S and where each format tells the two apart
            plot(arguments.plot, near, far, projection, separation=report)
        if arguments.json:
            print(json.dumps(json_ready({"separation": report}), indent=1, allow_nan=False))
        else:
            print(format_separation(report), end="")
            if arguments.plot is not None:
                print(f"{arguments.plot}: Fig. 5, Fig. 6 and resolution curves, with the separation and where each "
                      "format tells the two surfaces apart")
        return 0
    summary = D.precision_summary(near, far, arguments.fraction, arguments.step, D.FORMATS, projection)
    rows = table(near, far, arguments.samples, arguments.spacing, projection)
    if arguments.plot is not None:
        plot(arguments.plot, near, far, projection)
    if arguments.json:
        print(json.dumps(json_ready({"table": rows, "summary": summary}), indent=1, allow_nan=False))
    else:
        print(format_report(rows, summary), end="")
        if arguments.plot is not None:
            print(f"{arguments.plot}: Fig. 5, Fig. 6 and resolution curves")
    return 0
