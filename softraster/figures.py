"""Figures: scene files with a ``[figure]`` table, rendered as labelled contact sheets.

A figure file is a scene file (renderable on its own by ``softraster render``) plus a
``[figure]`` table (see :mod:`softraster.scene`) that lists its panels, each the base scene
with a few keys overridden, or sweeps one parameter. :func:`load_figure` builds and validates
every panel's :class:`~softraster.scene.Scene`; :func:`render_figure` renders them and lays
them out with :func:`contact_sheet`: the title on top, the panels in a grid, each captioned
with what changes, and the caption below, in PIL's default font. :func:`write_figure` writes
the sheet (and the panels) all or nothing.

``softraster figures`` (softraster/commands/figures.py) runs this on every figure of scenes/.
"""

from __future__ import annotations

import math
import os
import pathlib
import re
from dataclasses import dataclass

import numpy as np

from .errors import ParameterError, SceneError, checked_path, shown, warnings_named
from .image_io import OutputSet, check_output_folder, joined, png_bytes, to_unorm8
from .scene import Scene, checked_scene, load_scene_data, merge_scene_data, scene_from_dict, set_scene_parameter

#: Most panels of one row when the figure does not say ``columns``.
DEFAULT_MAX_COLUMNS = 5

#: Layout of a contact sheet, in pixels.
MARGIN = 12
GAP = 10
TITLE_FONT_SIZE = 16
LABEL_FONT_SIZE = 12
CAPTION_FONT_SIZE = 12
SHEET_BACKGROUND = (255, 255, 255)
TEXT_COLOR = (0, 0, 0)


@dataclass(frozen=True)
class Panel:
    """One panel of a figure: its caption ``label`` and the fully resolved ``scene``."""

    label: str
    scene: Scene


@dataclass(frozen=True)
class Figure:
    """A figure: ``name`` (the file's stem), ``title``, ``caption``, the grid's ``columns`` and
    its ``panels`` (tuple of Panel, row-major), from the scene file ``path``."""

    name: str
    title: str
    caption: str
    columns: int
    panels: tuple
    path: str
    overlay: str | None = None

    @property
    def rows(self) -> int:
        return math.ceil(len(self.panels) / self.columns)


def checked_figure(figure) -> Figure:
    """``figure`` if it is a :class:`Figure`, else ParameterError naming ``figure``."""
    if not isinstance(figure, Figure):
        raise ParameterError("figure", "a softraster Figure (softraster.figures.load_figure)", type(figure).__name__)
    return figure


@dataclass(frozen=True)
class Sheet:
    """A contact sheet: ``image`` (H, W, 3) uint8 and, per panel, its ``boxes`` entry
    (x0, y0, x1, y1) in image pixels (x1, y1 exclusive), where the panel's render was pasted."""

    image: np.ndarray
    boxes: tuple


# --- building the panels ---------------------------------------------------------------------


def format_value(value) -> str:
    """A parameter value for a caption: numbers with :g, lists as (a, b, c)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        try:
            return f"{value:g}"
        except OverflowError:  # an int beyond float's range: its digits
            return str(value)
    if isinstance(value, list):
        return "(" + ", ".join(format_value(v) for v in value) + ")"
    if isinstance(value, dict):
        return ", ".join(f"{k} = {format_value(v)}" for k, v in value.items())
    return str(value)


def sweep_label(parameter: str, value, template: str | None) -> str:
    """The caption of one sweep panel: ``template.format(value=..., parameter=...)`` or a default
    ``parameter = value`` (for ``size``: ``size 384x256 (aspect 1.5)``). ParameterError naming
    ``parameter`` or ``template`` when it is no name, or no format string of these two."""
    if not isinstance(parameter, str) or not parameter:
        raise ParameterError("parameter", "a scene parameter's name (str), such as 'camera.fov_y'", parameter)
    if template is not None:
        if not isinstance(template, str):
            raise ParameterError("template", "a format string of {value} and {parameter} (str), or None", template)
        try:
            return template.format(value=value, parameter=parameter)
        except (KeyError, IndexError, ValueError, TypeError, AttributeError, OverflowError) as error:
            raise ParameterError("template", f"a format string of {{value}} and {{parameter}} that formats the value "
                                 f"{value!r:.40} ({type(error).__name__}: {error})", template) from None
    if parameter == "size" and isinstance(value, list) and len(value) == 2 and all(
        isinstance(v, (int, float)) and v for v in value
    ):
        return f"size {value[0]:g}x{value[1]:g} (aspect {value[0] / value[1]:.3g})"
    return f"{parameter} = {format_value(value)}"


def _flatten(override: dict) -> list[tuple[str, object]]:
    items = []
    for key, value in override.items():
        if key == "label":
            continue
        if isinstance(value, dict) and key != "mesh":
            items += [(f"{key}.{k}", v) for k, v in value.items()]
        else:
            items.append((key, value))
    return items


def panel_label(override: dict) -> str:
    """A panel's caption: its ``label``, else its overrides as ``key = value, ...``."""
    if not isinstance(override, dict):
        raise ParameterError("override", "a dict of scene keys (a [figure] panel)", type(override).__name__)
    if "label" in override:
        if not isinstance(override["label"], str):
            raise ParameterError("label", "the panel's caption (str)", override["label"])
        return override["label"]
    return ", ".join(f"{k} = {format_value(v)}" for k, v in _flatten(override)) or "base scene"


def scaled_size(value, scale):
    """A panel's own ``size`` value (W, H) scaled by ``scale`` (sx, sy), each side rounded, at
    least 1; anything else (not two numbers: the scene check names it) unchanged."""
    if scale is None or not (isinstance(value, list) and len(value) == 2 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        return value
    return [max(1, round(value[0] * scale[0])), max(1, round(value[1] * scale[1]))]


def figure_panel_data(data: dict, figure: dict, scale=None) -> list[tuple[str, dict, bool]]:
    """The panels of a validated ``figure`` (from :func:`softraster.scene.validate_figure`) over
    the scene ``data`` (parsed TOML): a list of (label, scene data, whether the panel sets
    ``size`` itself), row-major. With both ``panels`` and ``sweep``: panels x sweep values.
    scale: None, or (sx, sy) by which the panels' own sizes (an aspect sweep, a panel's ``size``)
    are scaled (:func:`scaled_size`) before they are labelled, so that a label says the size drawn."""
    if not isinstance(data, dict):
        raise ParameterError("data", "the parsed TOML of a scene file (a dict)", type(data).__name__)
    if not isinstance(figure, dict) or not {"panels", "sweep"} <= figure.keys():
        raise ParameterError("figure", "a validated [figure] table (a dict with panels and sweep: "
                             "softraster.scene.validate_figure)", figure if not isinstance(figure, dict) else sorted(figure))
    base = {key: value for key, value in data.items() if key not in ("figure", "name")}
    panels = figure["panels"] or [None]
    sweep = figure["sweep"]
    result = []
    for panel in panels:
        sets_size = panel is not None and "size" in panel
        if sets_size and scale is not None:
            panel = {**panel, "size": scaled_size(panel["size"], scale)}
        panel_data = merge_scene_data(base, panel) if panel is not None else base
        if sweep is None:
            result.append((panel_label(panel), panel_data, sets_size))
            continue
        for value in sweep["values"]:
            if sweep["parameter"] == "size":
                value = scaled_size(value, scale)
            label = sweep_label(sweep["parameter"], value, sweep["label"])
            if panel is not None:
                label = f"{panel_label(panel)}, {label}"
            result.append((label, set_scene_parameter(panel_data, sweep["parameter"], value),
                           sets_size or sweep["parameter"] == "size"))
    return result


def _default_columns(count: int) -> int:
    if count <= DEFAULT_MAX_COLUMNS:
        return count
    rows = math.ceil(count / DEFAULT_MAX_COLUMNS)
    return math.ceil(count / rows)


def load_figure(path, size=None) -> Figure:
    """Read a figure file and build every panel's Scene (validated like a scene file; errors
    name the file and the panel).

    size: optional (W, H) for every panel; a panel that sets its own ``size`` (an aspect sweep)
    is scaled by the same factors as the base size, so the sweep keeps its proportions.
    SceneError when the file has no [figure] table.
    """
    path = checked_path(path, "figure file", SceneError)
    return figure_from_data(load_scene_data(path), path, size)


def figure_from_data(data: dict, path, size=None) -> Figure:
    """:func:`load_figure` of a figure file already parsed: ``data`` (its TOML, from
    :func:`softraster.scene.load_scene_data`) read from ``path``."""
    if not isinstance(data, dict):
        raise ParameterError("data", "the parsed TOML of a figure file (a dict: softraster.scene.load_scene_data)",
                             type(data).__name__)
    path = checked_path(path, "figure file", SceneError)
    folder = os.path.dirname(os.path.abspath(path))
    name = os.path.splitext(os.path.basename(path))[0]
    base = scene_from_dict(data, path=path, folder=folder, name=name)
    if base.figure is None:
        raise SceneError(f"{path}: not a figure (no [figure] table)")
    scale = None
    if size is not None:
        from .conventions import validate_size

        size = validate_size(size)
        scale = (size[0] / base.size[0], size[1] / base.size[1])
    panels = []
    for index, (label, panel_data, sets_size) in enumerate(figure_panel_data(data, base.figure, scale)):
        where = f"{path} [figure] panel #{index + 1} ({shown(label)})"
        if scale is not None and not sets_size:  # (the panels' own sizes are scaled, and labelled so)
            panel_data = {**panel_data, "size": list(size)}
        scene = scene_from_dict(panel_data, path=where, folder=folder, name=f"{name}#{index + 1}")
        panels.append(Panel(label=label, scene=scene.replace(path=path)))
    overlay = base.figure.get("overlay")
    if overlay == "zfight_boundary":  # it draws where two objects may fight: a panel of one mesh has none
        single = [k + 1 for k, panel in enumerate(panels) if panel.scene.objects is None or len(panel.scene.objects) < 2]
        if single:
            raise SceneError(f"{path}: [figure] overlay = \"zfight_boundary\" draws the predicted z-fighting of two "
                             f"or more [[object]] tables; panel #{single[0]} has one mesh (nothing to draw)")
    columns = base.figure["columns"] or _default_columns(len(panels))
    return Figure(name=name, title=base.figure["title"] or name,
                  caption=base.figure["caption"], columns=min(columns, len(panels)),
                  panels=tuple(panels), path=path, overlay=overlay)


def default_scenes_folder() -> pathlib.Path:
    """The project's scenes/ folder (beside the package in a checkout), else ./scenes."""
    beside = pathlib.Path(__file__).resolve().parent.parent / "scenes"
    return beside if beside.is_dir() else pathlib.Path("scenes")


def is_figure_data(data: dict) -> bool:
    """Whether parsed scene-file TOML has a [figure] table (False for anything but a dict)."""
    return isinstance(data, dict) and isinstance(data.get("figure"), dict)


def is_figure_file(path) -> bool:
    """Whether a .toml file has a [figure] table (False for unreadable or malformed files)."""
    try:
        return is_figure_data(load_scene_data(path))
    except SceneError:
        return False


def list_scene_files(folder) -> list[str]:
    """The scene files of ``folder``: its ``*.toml`` files (not recursive), sorted by name, as
    paths under ``folder``. The one folder scanner of softraster (golden, compare, figures).
    SceneError naming ``folder`` when it is no path, or no folder."""
    folder = checked_path(folder, "scenes folder", SceneError)
    if not os.path.isdir(folder):
        raise SceneError(f"{folder}: " + ("is a file, not a scenes folder" if os.path.exists(folder)
                                         else "no such scenes folder"))
    return sorted(os.path.join(folder, name) for name in os.listdir(folder)
                  if name.lower().endswith(".toml") and os.path.isfile(os.path.join(folder, name)))


def find_figure_data(folder) -> dict[str, dict]:
    """{path: parsed TOML} of the figure files (.toml with a [figure] table) of ``folder``,
    sorted by name (unreadable or malformed files are not figures); each file is parsed once,
    for :func:`figure_from_data`."""
    found = {}
    for path in list_scene_files(folder):
        try:
            data = load_scene_data(path)
        except SceneError:
            continue
        if is_figure_data(data):
            found[path] = data
    return found


def find_figures(folder) -> list[str]:
    """The figure files (.toml with a [figure] table) of ``folder``, sorted by name."""
    return list(find_figure_data(folder))


def close_figure_names(wanted: str, stems: list[str], n: int = 3) -> list[str]:
    """The figure names (stems) ``wanted`` is a likely misspelling of, best first, at most ``n``:
    close to the whole name (difflib ratio >= 0.75), to its beginning of the same length (a
    mistyped prefix, 'fig3' for fig03_near; >= 0.75) or to one of its words ('monky' for
    fig10_monkey_shading; >= 0.85). [] when none is close ('nosuchfig'): then the caller lists
    the names instead of suggesting an unrelated one."""
    import difflib

    if not isinstance(wanted, str):
        raise ParameterError("wanted", "a figure name (str)", wanted)
    if not isinstance(stems, (list, tuple)) or not all(isinstance(stem, str) for stem in stems):
        raise ParameterError("stems", "a list of figure names (str)", stems)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ParameterError("n", "a whole number >= 1", n)

    def score(stem: str) -> float:
        ratio = lambda a, b: difflib.SequenceMatcher(None, wanted.lower(), b.lower()).ratio()  # noqa: E731
        candidates = [(ratio(wanted, stem), 0.75), (ratio(wanted, stem[: len(wanted)]), 0.75)]
        candidates += [(ratio(wanted, word), 0.85) for word in stem.split("_") if word]
        return max((value for value, cutoff in candidates if value >= cutoff), default=0.0)

    scored = sorted(((score(stem), stem) for stem in stems), key=lambda item: -item[0])
    return [stem for value, stem in scored if value > 0][:n]


def select_figures(paths: list[str], only, parameter: str = "only") -> list[str]:
    """The figure files whose name (file stem) matches one of ``only`` (a name, or a list of
    names; each may hold several separated by commas): the whole name or a prefix of it ('fig10'
    matches 'fig10_monkey_shading'). None selects all. SceneError for a name that matches nothing,
    with the close matches; ParameterError naming ``parameter`` (the option that gave ``only``:
    ``--only``) when ``only`` names no figure at all ('', ',' or [])."""
    if not isinstance(paths, (list, tuple)) or not all(isinstance(p, (str, os.PathLike)) for p in paths):
        raise ParameterError("paths", "a list of figure file paths (find_figures)", paths)
    if only is None:
        return list(paths)
    if isinstance(only, str):
        only = [only]
    if not isinstance(only, (list, tuple)) or not all(isinstance(item, str) for item in only):
        raise ParameterError(parameter, "figure names or prefixes (str, or a list of them; None selects all)", only)
    names = [w.strip() for item in only for w in item.split(",") if w.strip()]
    if not names:
        raise ParameterError(parameter, "a figure name or prefix, such as fig10 (leave it out to select every figure)",
                             ",".join(only))
    stems = {os.path.splitext(os.path.basename(p))[0]: p for p in paths}
    chosen = []
    for wanted in names:
        matches = [p for stem, p in stems.items() if stem == wanted] or [
            p for stem, p in stems.items() if stem.startswith(wanted)
        ]
        if not matches:
            close = close_figure_names(wanted, list(stems))
            hint = f"; did you mean {', '.join(close)}?" if close else f"; figures: {', '.join(stems)}"
            raise SceneError(f"no figure named '{wanted}'{hint}")
        chosen += [p for p in matches if p not in chosen]
    return sorted(chosen, key=paths.index)


# --- rendering and layout ---------------------------------------------------------------------


def text_font(size: int):
    """Pillow's default font at ``size`` pixels (its bitmap font where FreeType is missing): the
    one font of the contact sheets and of the stage pictures' labels."""
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except (TypeError, OSError, ImportError):  # Pillow < 10.1 or no FreeType: the bitmap font
        return ImageFont.load_default()


def _text_width(draw, text: str, font) -> int:
    left, _, right, _ = draw.textbbox((0, 0), text, font=font)
    return right - left


def _line_height(draw, font) -> int:
    _, top, _, bottom = draw.textbbox((0, 0), "Ag(|", font=font)
    return bottom - min(top, 0) + 3


def _wrap(draw, text: str, font, width: int) -> list[str]:
    """Greedy word wrap of ``text`` to lines at most ``width`` pixels wide (paragraphs kept)."""
    lines = []
    for paragraph in text.split("\n"):
        line = ""
        for word in paragraph.split():
            candidate = f"{line} {word}".strip()
            if line and _text_width(draw, candidate, font) > width:
                lines.append(line)
                line = word
            else:
                line = candidate
        lines.append(line)
    return lines if text else []


def _fit(draw, text: str, font, width: int) -> str:
    """``text`` cut with an ellipsis to fit ``width`` pixels."""
    if _text_width(draw, text, font) <= width:
        return text
    while text and _text_width(draw, text + "...", font) > width:
        text = text[:-1]
    return text + "..."


def panel_image(framebuffer_color: np.ndarray) -> np.ndarray:
    """A render's colour (H, W, 4) float -> (H, W, 3) uint8 as its PNG stores it (alpha dropped)."""
    image = to_unorm8(framebuffer_color)
    if image.ndim != 3 or image.shape[2] not in (3, 4):
        raise ParameterError("color", "an (H, W, 4) or (H, W, 3) colour array", image.shape)
    return image[..., :3]


def _sheet_image(index: int, image) -> np.ndarray:
    """``image`` as the (H, W, 3|4) uint8 panel ``images[index]`` of :func:`contact_sheet` ((H, W)
    gray repeated to RGB); ParameterError naming it unless its values are 8-bit levels: uint8, or
    whole numbers in [0, 255] of another type (a float colour in [0, 1] is :func:`panel_image`'s)."""
    name, expected = f"images[{index}]", ("an (H, W, 3), (H, W, 4) or (H, W) image of 8-bit values: uint8, or whole "
                                          "numbers in [0, 255] (panel_image converts a float colour in [0, 1])")
    try:
        array = np.asarray(image)
    except ValueError:  # a ragged nested list
        raise ParameterError(name, expected, f"a ragged {type(image).__name__}") from None
    if array.ndim == 2:
        array = array[..., None].repeat(3, axis=2)
    if array.ndim != 3 or array.shape[2] not in (3, 4):
        raise ParameterError(name, expected, f"an array of shape {array.shape}")
    if array.dtype == np.uint8:
        return array
    if array.dtype.kind not in "iuf":
        raise ParameterError(name, expected, f"an array of {array.dtype}")
    levels = (array >= 0) & (array <= 255) & (np.floor(array) == array)  # NaN is none (and warns of nothing)
    if not levels.all():
        raise ParameterError(name, expected, f"a value of {array[~levels].flat[0]!r}")
    return array.astype(np.uint8)


def contact_sheet(images, labels, title: str = "", caption: str = "", columns: int | None = None) -> Sheet:
    """Lay panels out in a labelled grid.

    images: sequence of (H_i, W_i, 3) uint8, row-major (sizes may differ: a column is as wide
    as its widest image, a row as tall as its tallest; each image is centred in its cell);
    labels: one caption per image, drawn under its cell; title above, caption below, both
    wrapped to the grid's width. Returns a Sheet (image and panel boxes). Deterministic.
    columns: None (up to :data:`DEFAULT_MAX_COLUMNS` a row) or a whole number >= 1.
    ParameterError naming the argument (``images[2]``, ``labels``, ...) for anything else.
    """
    from PIL import Image, ImageDraw

    if isinstance(images, (str, bytes)) or not hasattr(images, "__iter__"):
        raise ParameterError("images", "a list of images (H, W, 3) uint8", type(images).__name__)
    images = [_sheet_image(index, image) for index, image in enumerate(images)]
    if not images:
        raise ParameterError("images", "at least one image (H, W, 3) uint8", [])
    if not isinstance(labels, (list, tuple)) or len(labels) != len(images) or not all(
            isinstance(label, str) for label in labels):
        raise ParameterError("labels", f"a list of {len(images)} caption(s) (str), one per image",
                             labels if isinstance(labels, (list, tuple)) else type(labels).__name__)
    for name, text in (("title", title), ("caption", caption)):
        if not isinstance(text, str):
            raise ParameterError(name, "a text (str; '' for none)", text)
    if columns is not None and (isinstance(columns, bool) or not isinstance(columns, (int, np.integer)) or columns < 1):
        raise ParameterError("columns", "a whole number >= 1, or None", columns)
    columns = min(columns or _default_columns(len(images)), len(images))
    rows = math.ceil(len(images) / columns)
    column_w = [max(image.shape[1] for image in images[c::columns]) for c in range(columns)]
    row_h = [max(image.shape[0] for image in images[r * columns : (r + 1) * columns]) for r in range(rows)]
    title_font, label_font, caption_font = text_font(TITLE_FONT_SIZE), text_font(LABEL_FONT_SIZE), text_font(CAPTION_FONT_SIZE)
    measure = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    title_h, label_h, caption_h = (_line_height(measure, f) for f in (title_font, label_font, caption_font))
    # a column is at least as wide as its widest label (up to 1.5 x the widest image)
    for index, label in enumerate(labels):
        column = index % columns
        column_w[column] = max(column_w[column], min(_text_width(measure, label, label_font) + 4,
                                                     int(1.5 * max(column_w))))
    column_x = np.concatenate([[0], np.cumsum(np.array(column_w) + GAP)]) + MARGIN
    grid_w = int(sum(column_w) + (columns - 1) * GAP)
    title_lines = _wrap(measure, title, title_font, grid_w)
    caption_lines = _wrap(measure, caption, caption_font, grid_w)
    grid_top = MARGIN + (len(title_lines) * title_h + GAP if title_lines else 0)
    row_y = np.concatenate([[0], np.cumsum(np.array(row_h) + label_h + GAP)]) + grid_top
    caption_top = int(row_y[-1])
    width = grid_w + 2 * MARGIN
    height = caption_top + len(caption_lines) * caption_h + MARGIN
    sheet = np.empty((height, width, 3), np.uint8)
    sheet[...] = SHEET_BACKGROUND
    boxes = []
    for index, image in enumerate(images):
        row, column = divmod(index, columns)
        h, w = image.shape[:2]
        x0 = int(column_x[column]) + (column_w[column] - w) // 2
        y0 = int(row_y[row]) + (row_h[row] - h) // 2
        sheet[y0 : y0 + h, x0 : x0 + w] = image[..., :3]
        boxes.append((x0, y0, x0 + w, y0 + h))
    canvas = Image.fromarray(sheet)
    draw = ImageDraw.Draw(canvas)
    for number, line in enumerate(title_lines):
        draw.text((MARGIN + (grid_w - _text_width(draw, line, title_font)) // 2, MARGIN + number * title_h),
                  line, fill=TEXT_COLOR, font=title_font)
    for index, label in enumerate(labels):
        row, column = divmod(index, columns)
        text = _fit(draw, label, label_font, column_w[column])
        x = int(column_x[column]) + (column_w[column] - _text_width(draw, text, label_font)) // 2
        draw.text((x, int(row_y[row]) + row_h[row] + 2), text, fill=TEXT_COLOR, font=label_font)
    for number, line in enumerate(caption_lines):
        draw.text((MARGIN, caption_top + number * caption_h), line, fill=TEXT_COLOR, font=caption_font)
    return Sheet(image=np.asarray(canvas), boxes=tuple(boxes))


def render_panel(figure: Figure, panel) -> np.ndarray:
    """The colour (H, W, 4) of one panel. Its warnings name the figure and the panel; an empty
    panel (a figure may show one on purpose, as the report's near-plane sweep does) says why, without
    render's advice on framing the camera (figures has no --fit: the scene file is the figure)."""
    checked_figure(figure)
    if not isinstance(panel, Panel):
        raise ParameterError("panel", "a Panel of the figure (figure.panels)", type(panel).__name__)
    with warnings_named(f"{figure.name}, panel '{panel.label}'", empty_on_purpose=True):
        color = panel.scene.render().color
    return color


def render_figure(figure: Figure, progress=None) -> tuple[Sheet, list[np.ndarray]]:
    """Render every panel (numpy backend) and lay out the contact sheet.

    progress: optional :class:`softraster.progress.ProgressBar`, advanced once per panel. Returns the Sheet and the
    panel images, each (H, W, 3) uint8.
    """
    checked_figure(figure)
    images = []
    for panel in figure.panels:
        image = panel_image(render_panel(figure, panel))
        if figure.overlay == "zfight_boundary":
            image = zfight_boundary_overlay(image, panel.scene)
        images.append(image)
        if progress is not None:
            progress.step(f"{figure.name}: {panel.label}")
    sheet = contact_sheet(images, [p.label for p in figure.panels], figure.title, figure.caption, figure.columns)
    return sheet, images


#: Colour of the predicted z-fighting boundary drawn on a panel.
BOUNDARY_COLOR = (255, 255, 255)


def zfight_boundary_overlay(image: np.ndarray, scene: Scene) -> np.ndarray:
    """``image`` (H, W, 3) uint8 of ``scene`` with the predicted boundary of the z-fight drawn
    in :data:`BOUNDARY_COLOR`: the outline of the pixels where the nearer of the two nearest
    surfaces may lose, their exact window-depth gap within the quantisation plus both float32
    error bounds (:meth:`softraster.zfight.Prediction.boundary`), for the panel's format."""
    from .zfight import predict

    width, height = checked_scene(scene).size
    if not isinstance(image, np.ndarray) or image.shape != (height, width, 3) or image.dtype != np.uint8:
        raise ParameterError("image", f"the panel's (H, W, 3) uint8 image of its scene's size {width}x{height}",
                             np.shape(image))
    if scene.objects is None or len(scene.objects) < 2:
        return image
    prediction = predict(list(scene.objects), scene.camera, scene.size, scene.depth_format, scene.depth_mode)
    marked = image.copy()
    marked[prediction.boundary()] = BOUNDARY_COLOR
    return marked


def slug(text: str) -> str:
    """A name or label as a file name: runs of characters other than letters, digits, _ and -
    become _ ('fov 30 deg, Phong' -> 'fov_30_deg_Phong', 'fig#2' -> 'fig_2'), at most 80 of them.
    The one slug of softraster: golden outputs, compare's images, figure panels (lower case)."""
    if not isinstance(text, str):
        raise ParameterError("text", "a name or label (str)", text)
    return re.sub(r"[^A-Za-z0-9_\-]+", "_", text).strip("_")[:80] or "scene"


@dataclass(frozen=True)
class FigureOutput:
    """What :func:`write_figure` wrote: the sheet's ``path``, the ``sheet`` and the ``panel_paths``."""

    path: str
    sheet: Sheet
    panel_paths: tuple


def figure_paths(figure: Figure, folder, panels: bool = False) -> tuple[str, list[str]]:
    """The files :func:`write_figure` writes: ``folder/<name>.png`` and, with ``panels``, each
    panel's ``folder/<name>_<NN>_<label>.png`` (what a command declares before rendering)."""
    checked_figure(figure)
    folder = check_output_folder(folder, "folder")
    panel_paths = [os.path.join(folder, f"{figure.name}_{index:02d}_{slug(panel.label).lower()}.png")
                   for index, panel in enumerate(figure.panels, 1)] if panels else []
    return os.path.join(folder, f"{figure.name}.png"), panel_paths


def write_figure(figure: Figure, folder, progress=None, panels: bool = False, *,
                 outputs: OutputSet | None = None) -> FigureOutput:
    """Render ``figure`` and write ``folder/<name>.png`` (with ``panels``, also each panel as
    ``folder/<name>_<NN>_<label>.png``), all or nothing: the folder (created if missing) and the
    files are checked before rendering and renamed into place together (an
    :class:`~softraster.image_io.OutputSet`; ``outputs``, when given, is the caller's set, which
    declares and commits them)."""
    checked_figure(figure)
    with joined(outputs) as out:
        folder = out.folder(folder, "folder")
        path, panel_paths = figure_paths(figure, folder, panels)
        if outputs is None:
            out.add_all([*panel_paths, path])  # before any rendering (a caller's set has declared them)
        sheet, images = render_figure(figure, progress)
        for panel_path, image in zip(panel_paths, images):
            out.write(panel_path, png_bytes(image))
        out.write(path, png_bytes(sheet.image))
    return FigureOutput(path=path, sheet=sheet, panel_paths=tuple(panel_paths))
