"""The viewer's window (imgui-bundle: hello_imgui / immapp, GLFW, OpenGL 3+): draws the state of
:mod:`.state` and the results of :mod:`.session` and forwards input to them. The only module of
softraster that imports imgui.

Textures live in the window's own GL context, through a moderngl context made in
``post_init`` (``moderngl.create_context()`` attaches to the current context); softraster's own
GL renders never run on this thread (see :mod:`.session`).
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass

import numpy as np

from ..errors import SoftrasterError, warn
from ..image_io import OutputSet, joined, make_folder, png_bytes, save_png
from .analysis import depth_curves, display_image, pixel_at, pixel_values, state_document
from .session import ViewerSession
from .state import (FAR_RANGE, FOV_RANGE, LIGHT_RANGE, NEAR_RANGE, ROTATE_RANGE, SCALE_RANGE, SHININESS_RANGE,
                    TRANSLATE_RANGE, ViewerState, fit_size, panel_size, scene_toml, shadings)

#: The command that runs the viewer without a display (a virtual X server).
XVFB_HINT = "xvfb-run -a -s '-screen 0 1280x800x24' softraster view ..."
VIEWER_EXTRA_HINT = "install the viewer extra: pip install 'softraster[viewer]' (imgui-bundle, moderngl)"
#: Width of the controls column and height of the information row under the panels (pixels).
CONTROLS_WIDTH = 340
INFO_HEIGHT = 250
PANELS = ("gl", "softraster", "difference")
PANEL_TITLES = {"gl": "OpenGL", "softraster": "softraster (numpy)", "difference": "difference"}
#: Zoom: factor per wheel notch (the orbit's degrees per pixel: state.ORBIT_DEGREES_PER_PIXEL).
ZOOM_PER_NOTCH = 0.9
#: The frame rate the window is capped at (it would spin as fast as llvmpipe draws under Xvfb).
MAX_FPS = 60
#: While nothing is pending (both panels and the difference show the current state, no worker
#: runs, no control is held), hello_imgui may idle: after ``time_active_after_last_event`` (3 s)
#: without input it waits for the next event, or at most 1 / IDLE_FPS s, instead of drawing
#: MAX_FPS frames a second of an unchanged window. Input, a resize or a Ctrl+C wakes it.
IDLE_FPS = 9.0
#: Multisampling of the window's framebuffer. hello_imgui asks for 8 samples by default; Dear ImGui
#: anti-aliases its own shapes and text, so 8 samples change little on screen, but on Mesa's
#: llvmpipe (a software GL) they cost 3 times the window's drawing (docs/viewer.md, Speed).
ANTI_ALIASING_SAMPLES = 0
#: The window's background is the GL clear, and a panel's letterbox is its outline: each layer of
#: pixels over the whole window costs llvmpipe as much as the rest of a frame (docs/viewer.md,
#: Speed). False: Dear ImGui's window background and a filled rectangle under each image (as
#: before, for the benchmark's comparison).
FLAT_BACKGROUND = True
#: How long a Dear ImGui Test Engine test may run before the engine aborts it (its default: 60 s).
TEST_WATCHDOG_SECONDS = 600.0
#: The window's title (and the Test Engine's reference of its root window).
WINDOW = "softraster view"


class ViewerError(SoftrasterError, RuntimeError):
    """The viewer cannot run: no display, no imgui-bundle, no OpenGL context, or a headless run
    that did not settle."""


@dataclass
class Automation:
    """The headless run of ``softraster view --screenshot``: after ``frames`` frames and once the
    softraster panel holds the full-size render of the final state, write the window
    (``screenshot``), the panels (``panels_out``/gl.png, softraster.png, diff.png) and the state
    (``state_out``), then exit. ``timeout``: seconds before giving up (ViewerError)."""

    screenshot: str | None = None
    frames: int = 3
    panels_out: str | None = None
    state_out: str | None = None
    timeout: float = 120.0


def import_imgui():
    """(imgui, hello_imgui, immapp, implot), or ViewerError saying what to install."""
    try:
        from imgui_bundle import hello_imgui, imgui, immapp, implot
        import moderngl  # noqa: F401  (the textures)
    except ImportError as error:
        raise ViewerError(f"softraster view needs imgui-bundle and moderngl ({error}); {VIEWER_EXTRA_HINT}") from None
    return imgui, hello_imgui, immapp, implot


def check_display() -> None:
    """ViewerError with the Xvfb command when there is no display to open a window on (Linux): none
    set, or an X display (DISPLAY, no Wayland) that libX11's XOpenDisplay cannot open, which GLFW
    would report in a line of its own before failing."""
    if not sys.platform.startswith("linux"):
        return
    display = os.environ.get("DISPLAY")
    if not (display or os.environ.get("WAYLAND_DISPLAY")):
        raise ViewerError(f"no display (DISPLAY is not set) to open the viewer's window on; run it under a virtual "
                          f"X server: {XVFB_HINT} (Debian: apt-get install xvfb xauth)")
    if display and not os.environ.get("WAYLAND_DISPLAY") and x_display_opens(display) is False:
        raise ViewerError(f"the X display {display!r} (DISPLAY) cannot be opened: no X server answers there, or it "
                          f"refuses this user; run the viewer under a virtual X server: {XVFB_HINT}")


def x_display_opens(display: str) -> bool | None:
    """Whether libX11 opens X display ``display`` (closed again at once); None where libX11 cannot
    be loaded (GLFW then says what it finds)."""
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("X11")
    try:
        xlib = ctypes.CDLL(name or "libX11.so.6")
    except OSError:
        return None
    xlib.XOpenDisplay.restype = ctypes.c_void_p
    xlib.XOpenDisplay.argtypes = [ctypes.c_char_p]
    xlib.XCloseDisplay.argtypes = [ctypes.c_void_p]
    handle = xlib.XOpenDisplay(display.encode())
    if not handle:
        return False
    xlib.XCloseDisplay(handle)
    return True


class ViewerApp:
    """The window: ``state`` and ``session`` drawn every frame; ``automation`` for headless runs.

    What a test reads: ``inspected`` (the hovered or pinned pixel's values per panel),
    ``panel_rects`` (screen rectangles of the three images), ``frames``, ``saved`` (folders written),
    ``shown_warnings`` (softraster's warnings of the renders shown, as the window shows them)."""

    def __init__(self, state: ViewerState, session: ViewerSession, automation: Automation | None = None,
                 save_dir: str = "softraster_view", on_frame=None, idle: bool = False):
        self.on_frame = on_frame  # called with the app at the end of every frame (benchmarks, scripts)
        self.state = state
        self.session = session
        self.automation = automation
        self.save_dir = save_dir
        self.imgui, self.hello_imgui, self.immapp, self.implot = import_imgui()
        self.ctx = None
        self.textures: dict = {}
        self.texture_revisions: dict = {}
        self.frames = 0
        self.inspected: dict | None = None
        self.pinned: tuple | None = None
        self.panel_rects: dict = {}
        self.single_panel = False
        self.shown_panel = 0
        self.saved: list[str] = []
        self.shown_warnings: list[str] = []
        self.save_requested = False
        self.mesh_file = ""
        self.fps = 0.0
        self._frame_times: list[float] = []
        self._dragged = False
        self._finish_at: int | None = None
        self._previous_start: float | None = None
        self._curves_of: tuple | None = None
        self.automation_error: str | None = None
        self.outputs: OutputSet | None = None  # a headless run's files, committed once the screenshot is in
        self.exit_status = 0
        self.idle = bool(idle)  # whether the window may idle when quiet (interactive runs)
        self.interrupted = False  # set by run_viewer's SIGINT handler: the window closes next frame
        self._start = time.monotonic()

    # -- hello_imgui callbacks -------------------------------------------------------------------

    def post_init(self) -> None:
        import moderngl

        self.ctx = moderngl.create_context()  # the window's context, current on this thread

    def before_exit(self) -> None:
        for texture in self.textures.values():
            texture.release()
        self.textures.clear()

    def runner_params(self, window_size=(1280, 800)):
        """hello_imgui.RunnerParams and immapp.AddOnsParams of this window."""
        hello_imgui, immapp = self.hello_imgui, self.immapp
        params = hello_imgui.RunnerParams()
        params.app_window_params.window_title = WINDOW
        params.app_window_params.window_geometry.size = tuple(int(v) for v in window_size)
        params.imgui_window_params.default_imgui_window_type = hello_imgui.DefaultImGuiWindowType.no_default_window
        params.callbacks.show_gui = self.gui
        params.callbacks.post_init = self.post_init
        params.callbacks.before_exit = self.before_exit
        params.ini_disable = True
        params.fps_idling.enable_idling = False  # until quiet (:meth:`quiet`), frame by frame
        params.fps_idling.fps_idle = IDLE_FPS
        params.renderer_backend_options.open_gl_options.anti_aliasing_samples = ANTI_ALIASING_SAMPLES
        return params, immapp.AddOnsParams(with_implot=True)

    # -- textures ------------------------------------------------------------------------------------

    def upload(self, name: str, image: np.ndarray) -> None:
        """Show ``image`` ((H, W, 3|4) uint8, row 0 at the top; the session's results bring it as
        analysis.display_image made it, which this only copies) in panel ``name``."""
        import moderngl

        image = display_image(image)
        height, width = image.shape[:2]
        texture = self.textures.get(name)
        if texture is None or texture.size != (width, height):
            if texture is not None:
                texture.release()
            texture = self.ctx.texture((width, height), 4, dtype="f1")
            texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self.textures[name] = texture
        texture.write(image)

    def _upload_changed(self, changed: set) -> None:
        session = self.session
        if "gl" in changed and session.gl.image is not None:
            self.upload("gl", session.gl.image)
        if "numpy" in changed and session.numpy.image is not None:
            self.upload("softraster", session.numpy.image)
        if "difference" in changed and session.difference.image is not None:
            self.upload("difference", session.difference.image)
        for name, key in (("gl", "gl"), ("numpy", "softraster"), ("difference", "difference")):
            if name in changed:
                self.texture_revisions[key] = getattr(session, name).revision

    # -- the frame -----------------------------------------------------------------------------------

    def gui(self) -> None:
        imgui = self.imgui
        # at most MAX_FPS frames a second, from one frame's start to the next (the drawing of the
        # previous frame included): the GUI thread leaves the CPU (and the GIL) to the renders
        if self._previous_start is not None:
            spare = 1.0 / MAX_FPS - (time.perf_counter() - self._previous_start)
            if spare > 0:
                time.sleep(spare)
        now = self._previous_start = time.perf_counter()
        self._frame_times = [t for t in self._frame_times if now - t < 1.0] + [now]
        self.fps = len(self._frame_times) - 1 if len(self._frame_times) > 1 else 0.0
        if FLAT_BACKGROUND:
            # the window's background is the GL clear, of the colour Dear ImGui's WindowBg gave over
            # a clear of 0 before, not a quad over the whole window (the main window has
            # no_background); set every frame: hello_imgui's theme sets its own after post_init
            bg = imgui.get_style().color_(imgui.Col_.window_bg)
            self.hello_imgui.get_runner_params().imgui_window_params.background_color = (
                bg.x * bg.w, bg.y * bg.w, bg.z * bg.w, 1.0)
        viewport = imgui.get_main_viewport()
        imgui.set_next_window_pos(viewport.work_pos)
        imgui.set_next_window_size(viewport.work_size)
        flags = (imgui.WindowFlags_.no_decoration | imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_saved_settings
                 | imgui.WindowFlags_.no_bring_to_front_on_focus)
        if FLAT_BACKGROUND:
            flags |= imgui.WindowFlags_.no_background
        imgui.begin(WINDOW, None, flags)
        imgui.begin_child("controls", (CONTROLS_WIDTH, 0), imgui.ChildFlags_.borders)
        self.controls()
        imgui.end_child()
        imgui.same_line()
        imgui.begin_child("views", (0, 0))
        self.panels()
        self.information()
        imgui.end_child()
        imgui.end()
        if imgui.is_key_chord_pressed(imgui.Key.mod_ctrl | imgui.Key.s):
            self.save_requested = True
        self.session.explain(self.pinned)
        changed = self.session.update(interacting=imgui.is_any_item_active())
        if changed:
            self._upload_changed(changed)
        if self.save_requested and self.session.settled():
            self.save_requested = False
            try:
                self.saved.append(self.save())
            except SoftrasterError as error:
                self.state.message = f"save failed: {error}"
        self.frames += 1
        runner = self.hello_imgui.get_runner_params()
        if self.interrupted:
            runner.app_shall_exit = True
        if self.idle:
            runner.fps_idling.enable_idling = self.quiet()
        if self.automation is not None:
            self._automate()
        if self.on_frame is not None:
            self.on_frame(self)

    def quiet(self) -> bool:
        """Nothing to draw until the next input: the session shows the current state and its workers
        are idle (:meth:`ViewerSession.quiet`), no control is held, no save is waiting."""
        return not (self.save_requested or self.imgui.is_any_item_active()) and self.session.quiet()

    # -- controls --------------------------------------------------------------------------------------

    def controls(self) -> None:
        imgui, state = self.imgui, self.state
        scene = state.scene
        camera = scene.camera
        labels = [choice.label for choice in state.choices]
        changed, index = imgui.combo("model", state.model, labels)
        if changed and index != state.model:
            state.select_model(index)
        _, self.mesh_file = imgui.input_text("mesh file", self.mesh_file)
        imgui.same_line()
        if imgui.button("load"):
            state.load_file(self.mesh_file)
        programs = list(shadings())
        changed, index = imgui.combo("program", programs.index(scene.shading), programs)
        if changed:
            state.set_shading(programs[index])
        from ..compare import MODES

        modes = list(MODES)
        changed, index = imgui.combo("GL input", modes.index(state.mode), modes)
        if changed:
            state.set_mode(modes[index])
        from ..shading import PRECISIONS

        precisions = list(PRECISIONS)
        changed, index = imgui.combo("numpy precision", precisions.index(scene.precision), precisions)
        if changed:
            state.set_precision(precisions[index])
        from ..depth_buffer import DEPTH_FORMATS, DEPTH_MODES

        imgui.separator_text("depth buffer")
        formats, depth_modes = list(DEPTH_FORMATS), list(DEPTH_MODES)
        changed, index = imgui.combo("depth format", formats.index(scene.depth_format), formats)
        if changed:
            state.set_depth(depth_format=formats[index])
        changed, index = imgui.combo("depth mode", depth_modes.index(scene.depth_mode), depth_modes)
        if changed:
            state.set_depth(depth_mode=depth_modes[index])

        imgui.separator_text("camera")
        log = imgui.SliderFlags_.logarithmic | imgui.SliderFlags_.always_clamp
        changed, value = imgui.slider_float("fov (deg)", camera.fov_y, *FOV_RANGE, "%.1f", imgui.SliderFlags_.always_clamp)
        if changed:
            state.set_camera(fov_y=value)
        changed, value = imgui.slider_float("near", camera.near, *NEAR_RANGE, "%.3f", log)
        if changed:
            state.set_camera(near=value)
        changed, value = imgui.slider_float("far", camera.far, *FAR_RANGE, "%.2f", log)
        if changed:
            state.set_camera(far=value)
        changed, value = imgui.drag_float3("eye", list(camera.eye), 0.02)
        if changed:
            state.set_camera(eye=tuple(value))
        changed, value = imgui.drag_float3("target", list(camera.target), 0.02)
        if changed:
            state.set_camera(target=tuple(value))
        width, height = scene.size
        imgui.text(f"aspect {width / height:.4f} ({width}x{height})")
        changed, follow = imgui.checkbox("size follows the panel", state.follow_panel)
        if changed:
            state.follow_panel = follow
        if not state.follow_panel:
            changed, size = imgui.input_int2("size", [width, height])
            if changed:
                state.set_size(size)
        imgui.text_disabled("drag a panel: orbit; wheel: zoom")

        objects = getattr(scene, "objects", None)
        if objects is not None:  # a scene of [[object]] tables: each object has its own transform and material
            imgui.text_wrapped(f"{len(objects)} objects, each with its own model transform and material "
                               f"(from the scene file): those controls are off")
        imgui.begin_disabled(objects is not None)
        imgui.separator_text("model")
        model = scene.model_params
        changed, value = imgui.slider_float3("translate", list(model["translate"]), *TRANSLATE_RANGE, "%.2f")
        if changed:
            state.set_model_params(translate=value)
        changed, value = imgui.slider_float3("rotate (deg)", list(model["rotate_deg"]), *ROTATE_RANGE, "%.1f")
        if changed:
            state.set_model_params(rotate_deg=value)
        uniform = model["scale"] if not isinstance(model["scale"], tuple) else model["scale"][0]
        changed, value = imgui.slider_float("scale", float(uniform), *SCALE_RANGE, "%.3f", log)
        if changed:
            state.set_model_params(scale=value)

        imgui.separator_text("light and material")
        light = scene.lights[0]
        changed, value = imgui.slider_float3("light position", list(light.position), *LIGHT_RANGE, "%.2f")
        if changed:
            state.set_light(position=value)
        changed, value = imgui.color_edit3("light colour", list(light.color))
        if changed:
            state.set_light(color=value)
        material = scene.material
        for key in ("ambient", "diffuse", "specular"):
            changed, value = imgui.color_edit3(key, list(getattr(material, key)))
            if changed:
                state.set_material(**{key: tuple(value)})
        changed, value = imgui.slider_float("shininess", material.shininess, *SHININESS_RANGE, "%.1f")
        if changed:
            state.set_material(shininess=value)
        reflection = ["phong", "blinn_phong"]
        changed, index = imgui.combo("reflection", reflection.index(material.model), ["Phong", "Blinn-Phong"])
        if changed:
            state.set_material(model=reflection[index])
        imgui.end_disabled()

        imgui.separator()
        if imgui.button("reset"):
            state.reset()
        imgui.same_line()
        if imgui.button("save (Ctrl+S)"):
            self.save_requested = True
        imgui.same_line()
        changed, self.single_panel = imgui.checkbox("one panel", self.single_panel)
        if self.single_panel:
            _, self.shown_panel = imgui.combo("shown", self.shown_panel, [PANEL_TITLES[p] for p in PANELS])
        if self.saved:
            imgui.text_wrapped(f"saved {self.saved[-1]}")
        if state.message:
            imgui.push_style_color(imgui.Col_.text, (1.0, 0.45, 0.35, 1.0))
            imgui.text_wrapped(state.message)
            imgui.pop_style_color()
        for error in self.session.errors():
            imgui.push_style_color(imgui.Col_.text, (1.0, 0.3, 0.3, 1.0))
            imgui.text_wrapped(error.splitlines()[0])
            imgui.pop_style_color()
        self.shown_warnings = self.session.warnings()  # softraster's warnings: here, not on stderr
        for warning in self.shown_warnings:
            imgui.push_style_color(imgui.Col_.text, (1.0, 0.8, 0.3, 1.0))
            imgui.text_wrapped(f"warning: {warning}")
            imgui.pop_style_color()
        idling = self.hello_imgui.get_runner_params().fps_idling.is_idling
        imgui.text_disabled(f"{self.fps:.0f} fps" + (" (idle: nothing changes until the next input)" if idling else ""))

    # -- panels -------------------------------------------------------------------------------------

    def panels(self) -> None:
        imgui, state = self.imgui, self.state
        avail = imgui.get_content_region_avail()
        spacing = imgui.get_style().item_spacing.x
        label_height = imgui.get_text_line_height_with_spacing()
        shown = [PANELS[self.shown_panel]] if self.single_panel else list(PANELS)
        width = (avail.x - spacing * (len(shown) - 1)) / len(shown)
        height = max(1.0, avail.y - INFO_HEIGHT - label_height - imgui.get_style().item_spacing.y)
        if state.follow_panel and width >= 1 and height >= 1:
            state.set_size(panel_size(width, height))
        self.panel_rects = {}
        self.inspected = None  # set again below while a panel is hovered
        for position, name in enumerate(shown):
            if position:
                imgui.same_line()
            imgui.begin_group()
            imgui.text(self._panel_label(name))
            self._panel_image(name, width, height)
            imgui.end_group()

    def _panel_label(self, name: str) -> str:
        session = self.session
        if name == "gl":
            result = session.gl
            text = PANEL_TITLES[name]
            if result is not None and result.framebuffer is not None:
                text += f": {result.seconds * 1000:.0f} ms"
        elif name == "softraster":
            result = session.numpy
            text = PANEL_TITLES[name]
            if result is not None and result.framebuffer is not None:
                width, height = result.framebuffer.size
                text += f": {result.seconds * 1000:.0f} ms" + (f" (reduced {width}x{height})" if result.reduced else "")
        else:
            result = session.difference
            text = PANEL_TITLES[name]
            if result is not None and result.numbers is not None:
                text += f": white = {result.scale:.3g}, " + ("PASS" if result.numbers["passed"] else "FAIL")
        if result is not None and result.revision != self.state.revision:
            text += " ..."
        return text

    def _panel_image(self, name: str, width: float, height: float) -> None:
        imgui, state = self.imgui, self.state
        origin = imgui.get_cursor_screen_pos()
        imgui.invisible_button(f"##panel_{name}", (width, height))
        hovered, active = imgui.is_item_hovered(), imgui.is_item_active()
        io = imgui.get_io()
        if active and imgui.is_mouse_dragging(0, 1.0):
            self._dragged = True
            delta = io.mouse_delta
            if delta.x or delta.y:
                state.drag(delta.x, delta.y)
        if imgui.is_item_deactivated():
            if not self._dragged:
                self.pinned = self._pixel(io.mouse_pos, origin, width, height)
            self._dragged = False
        if hovered and io.mouse_wheel:
            state.zoom(ZOOM_PER_NOTCH ** io.mouse_wheel)
        shown_w, shown_h = fit_size(state.scene.size, (width, height))
        image_min = (origin.x + (width - shown_w) / 2, origin.y + (height - shown_h) / 2)
        image_max = (image_min[0] + shown_w, image_min[1] + shown_h)
        self.panel_rects[name] = (image_min, (shown_w, shown_h))
        draw = imgui.get_window_draw_list()
        texture = self.textures.get(name)
        letterbox = imgui.get_color_u32((0.1, 0.1, 0.12, 1.0))
        if texture is None or not FLAT_BACKGROUND:
            draw.add_rect_filled(origin, (origin.x + width, origin.y + height), letterbox)
        else:  # the panel's outline, not a rectangle under the image (FLAT_BACKGROUND)
            draw.add_rect(origin, (origin.x + width, origin.y + height), imgui.get_color_u32((0.3, 0.3, 0.34, 1.0)))
        if texture is not None:
            draw.add_image(imgui.ImTextureRef(texture.glo), image_min, image_max)
        if hovered:
            pixel = pixel_at((io.mouse_pos.x, io.mouse_pos.y), image_min, (shown_w, shown_h), state.scene.size)
            if pixel is not None:
                self.inspected = self.inspect(pixel)

    def _pixel(self, position, origin, width, height):
        shown_w, shown_h = fit_size(self.state.scene.size, (width, height))
        image_min = (origin.x + (width - shown_w) / 2, origin.y + (height - shown_h) / 2)
        return pixel_at((position.x, position.y), image_min, (shown_w, shown_h), self.state.scene.size)

    # -- inspector, numbers, curves -------------------------------------------------------------------

    def inspect(self, pixel) -> dict:
        """The inspector's values at framebuffer ``pixel`` (column, row) of the current size, for
        each render shown (a reduced numpy render is read at the same relative position)."""
        width, height = self.state.scene.size
        camera = self.state.scene.camera
        values = {"pixel": tuple(pixel)}
        for name, result in (("gl", self.session.gl), ("softraster", self.session.numpy)):
            if result is None or result.framebuffer is None:
                continue
            fb = result.framebuffer
            fw, fh = fb.size
            column, row = min(fw - 1, pixel[0] * fw // width), min(fh - 1, pixel[1] * fh // height)
            scene = result.scene
            values[name] = pixel_values(fb, column, row, scene.camera.near, scene.camera.far,
                                        getattr(scene, "depth_mode", "standard"))
            values[name]["revision"] = result.revision
            values[name]["reduced"] = result.reduced
        values["near"], values["far"] = camera.near, camera.far
        return values

    def information(self) -> None:
        imgui = self.imgui
        if not imgui.begin_table("information", 3, imgui.TableFlags_.borders_inner_v, (0, INFO_HEIGHT)):
            return
        height = INFO_HEIGHT - 2 * imgui.get_style().cell_padding.y
        for name, draw in (("inspector", self._inspector), ("numbers", self._numbers), ("curves", self._curves)):
            imgui.table_next_column()
            imgui.begin_child(name, (0, height))  # each cell scrolls on its own: the panels keep their size
            draw()
            imgui.end_child()
        imgui.end_table()

    def _inspector(self) -> None:
        imgui = self.imgui
        if self.pinned is not None:
            width, height = self.state.scene.size
            inside = (min(self.pinned[0], width - 1), min(self.pinned[1], height - 1))
            if inside != tuple(self.pinned):  # --inspect beyond the panel's frame, or a smaller window
                self.state.message = (f"pinned pixel {tuple(self.pinned)} is outside the {width}x{height} frame: "
                                      f"moved to {inside}")
                self.pinned = inside
            pinned = self.inspect(self.pinned)
            imgui.text(f"pinned pixel {pinned['pixel']} (click a panel to move it)")
            self._pixel_table(pinned)
            self._derivation()
            imgui.separator()
        values = self.inspected
        if values is None:
            imgui.text_disabled("hover a panel to inspect a pixel")
            return
        imgui.text(f"pixel (column, row) {values['pixel']}")
        self._pixel_table(values)

    def _derivation(self) -> None:
        """softraster explain's derivation of the pinned pixel (computed on its own worker)."""
        imgui = self.imgui
        explanation = self.session.explanation
        current = (explanation is not None and explanation.revision == self.state.revision
                   and explanation.pixel == tuple(self.pinned))
        if not imgui.tree_node("derivation (softraster explain)"):
            return
        if explanation is None:
            imgui.text_disabled("deriving ...")
        elif explanation.error:
            imgui.text_wrapped(explanation.error.splitlines()[0])
        else:
            if not current:
                imgui.text_disabled("(an earlier pixel or state; deriving the current one ...)")
            imgui.text_unformatted(explanation.text)
        imgui.tree_pop()

    def _pixel_table(self, values: dict) -> None:
        imgui = self.imgui
        rows = [("triangle id", lambda v: str(v["triangle_id"])), ("object id", lambda v: str(v["object_id"])),
                ("window depth", lambda v: f"{v['depth']:.9g}"),
                ("depth code", lambda v: "-" if v["depth_code"] is None else str(v["depth_code"])),
                ("distance z_e", lambda v: f"{v['distance']:.6g}"), ("Z' = z_e / far", lambda v: f"{v['z_prime']:.6g}"),
                ("colour", lambda v: ", ".join(f"{c:.4f}" for c in v["color"][:3])),
                ("8-bit", lambda v: ", ".join(str(c) for c in v["color8"][:3]))]
        if not imgui.begin_table("pixel", 3, imgui.TableFlags_.borders_inner_h):
            return
        imgui.table_setup_column("")
        imgui.table_setup_column("OpenGL")
        imgui.table_setup_column("softraster")
        imgui.table_headers_row()
        for label, show in rows:
            imgui.table_next_row()
            imgui.table_next_column()
            imgui.text(label)
            for name in ("gl", "softraster"):
                imgui.table_next_column()
                imgui.text_wrapped(show(values[name]) if name in values else "-")  # a narrow panel wraps, not clips
        imgui.end_table()

    def _numbers(self) -> None:
        imgui = self.imgui
        difference = self.session.difference
        imgui.text_wrapped(f"numpy vs OpenGL ({self.state.mode} tolerances of softraster compare)")
        if difference is None:
            imgui.text_disabled("waiting for both full-size renders")
            return
        if difference.error:
            imgui.text_wrapped(difference.error.splitlines()[0])
            return
        n = difference.numbers
        imgui.text(f"coverage mismatches   {n['coverage_mismatches']}")
        imgui.text(f"triangle-id mismatches {n['triangle_mismatches']} ({n['triangle_mismatches_tied']} depth ties)")
        imgui.text(f"depth max |diff|      {n['depth_max_abs']:.3g}")
        imgui.text(f"colour max |diff|     {n['color_max_abs']:.3g}")
        color = (0.4, 1.0, 0.4, 1.0) if n["passed"] else (1.0, 0.35, 0.35, 1.0)
        imgui.text_colored(color, "PASS" if n["passed"] else "FAIL")
        for failure in n["failures"]:
            imgui.text_wrapped(failure)
        imgui.text_disabled(f"compared in {difference.seconds * 1000:.0f} ms")

    def _curves(self) -> None:
        imgui, implot = self.imgui, self.implot
        scene = self.state.scene
        if scene.shading not in ("depth", "linear_depth"):
            imgui.push_text_wrap_pos(0.0)  # wrapped at the panel's edge, as text_wrapped
            imgui.text_disabled("depth curves: choose the depth or linear_depth program")
            imgui.pop_text_wrap_pos()
            return
        near, far = scene.camera.near, scene.camera.far
        depth_mode = getattr(scene, "depth_mode", "standard")
        if self._curves_of is None or self._curves_of[0] != (near, far, depth_mode):
            self._curves_of = ((near, far, depth_mode), depth_curves(near, far, depth_mode=depth_mode))
        curves = self._curves_of[1]  # made again only when near, far or the mode change
        if implot.begin_plot(f"depth, near {near:g}, far {far:g}", (-1, -1)):
            implot.setup_axes("distance from the eye", "value")
            implot.setup_axes_limits(0.0, far * 1.05, 0.0, 1.05, imgui.Cond_.always)
            # the legend above the plot, in a row: inside it covered the inspected pixel's points
            implot.setup_legend(implot.Location_.north, implot.LegendFlags_.outside | implot.LegendFlags_.horizontal)
            implot.plot_line("window depth (Fig. 5)" if depth_mode == "standard" else
                             {"reversed": "reversed depth", "reversed_infinite": "reversed depth, far at inf"}[depth_mode],
                             curves["distance"], curves["depth"])
            implot.plot_line("Z' (Fig. 6)", curves["distance"], curves["z_prime"])
            values = self.inspected
            if self.pinned is not None and not (values and values.get("softraster", {}).get("covered")):
                values = self.inspect(self.pinned)  # the hovered pixel when it shows the mesh, else the pinned one
            key = "softraster" if values and "softraster" in values else "gl"
            if values and key in values and values[key]["covered"]:
                point = values[key]
                implot.plot_scatter("inspected pixel", np.array([point["distance"]] * 2),
                                    np.array([point["depth"], point["z_prime"]]))
            implot.end_plot()

    # -- saving ---------------------------------------------------------------------------------------

    def save(self, folder: str | None = None) -> str:
        """Write the current view into ``folder`` (default: the next ``<save_dir>/<name>_NNN``):
        scene.toml (reproduced by softraster render / compare / golden), gl.png, softraster.png,
        diff.png and state.json. Returns the folder."""
        if folder is None:
            base = make_folder(self.save_dir, "save folder")
            stem = "".join(c if c.isalnum() or c in "-_" else "_" for c in self.state.scene.name)
            index = 1
            while os.path.exists(os.path.join(base, f"{stem}_{index:03d}")):
                index += 1
            folder = os.path.join(base, f"{stem}_{index:03d}")
        write_view(self.session, folder, scene_file=True)
        return folder

    # -- automation ---------------------------------------------------------------------------------

    def _automate(self) -> None:
        automation, session = self.automation, self.session
        if self._finish_at is None:
            uploaded = all(self.texture_revisions.get(name) == self.state.revision for name in PANELS)
            if self.frames >= automation.frames and session.settled() and (uploaded or session.errors()):
                self._finish_at = self.frames + 2  # two more frames: the window shows the final textures
            elif time.monotonic() - self._start > automation.timeout:
                self.automation_error = (f"the renders did not settle within {automation.timeout:g} s "
                                         f"(errors: {session.errors() or 'none'})")
                self.hello_imgui.get_runner_params().app_shall_exit = True
            return
        if self.frames < self._finish_at:
            return
        if session.errors():
            self.automation_error = "; ".join(e.splitlines()[0] for e in session.errors())
        else:
            self.outputs = OutputSet()  # the panels, the state and (after the window closed) the screenshot
            try:
                if automation.panels_out:
                    write_view(session, automation.panels_out, scene_file=False, outputs=self.outputs)
                if automation.state_out:
                    write_state(session, automation.state_out, self.outputs)
                self.exit_status = 0 if session.difference.numbers["passed"] else 1
            except SoftrasterError as error:
                self.outputs.abort()
                self.automation_error = str(error)
        self.hello_imgui.get_runner_params().app_shall_exit = True


def write_state(session: ViewerSession, path: str, outputs: OutputSet | None = None) -> dict:
    """Write the ``--state-out`` JSON of the settled session (analysis.state_document), into the
    caller's ``outputs`` when given (else on its own, atomically)."""
    scene = session.difference.scene
    document = state_document(scene, session.difference.comparison)
    with joined(outputs) as files:
        files.write(path, json.dumps(document, indent=2) + "\n")
    return document


def write_view(session: ViewerSession, folder: str, scene_file: bool, outputs: OutputSet | None = None) -> None:
    """gl.png, softraster.png and diff.png of the settled session into ``folder`` (created), each
    at the framebuffer's size; with ``scene_file`` also scene.toml and state.json. All or none
    (:class:`~softraster.image_io.OutputSet`: the caller's ``outputs`` when given)."""
    if not session.settled() or session.errors():
        raise ViewerError("the view is not fully rendered (or a render failed): nothing saved")
    scene = session.numpy.scene
    text = scene_toml(scene) if scene_file else None  # before any file: a bad scene writes nothing
    with joined(outputs) as files:
        folder = files.folder(folder, "save folder" if scene_file else "--panels-out")
        for name, image in (("gl.png", session.gl.framebuffer.color), ("softraster.png", session.numpy.framebuffer.color),
                            ("diff.png", session.difference.heat)):
            files.write(os.path.join(folder, name), png_bytes(image))
        if scene_file:
            files.write(os.path.join(folder, "scene.toml"), text)
            write_state(session, os.path.join(folder, "state.json"), files)


def run_viewer(state: ViewerState, automation: Automation | None = None, window_size=(1280, 800),
               save_dir: str = "softraster_view", test_function=None, pinned=None,
               on_frame=None, configure=None, idle: bool | None = None) -> tuple[int, "ViewerApp"]:
    """Open the window on ``state`` until it is closed (or the automation or ``test_function``, a
    Dear ImGui Test Engine test, is done). Returns (exit status, the app). ViewerError without a
    display, imgui-bundle or a GL context; the screenshot is written after the window closed.
    pinned: a pixel (column, row) the inspector starts pinned on. on_frame: called with the app
    after every frame (a script's hook; set ``app.hello_imgui.get_runner_params().app_shall_exit``
    to close the window). configure: called with the RunnerParams and AddOnsParams before the
    window opens (a benchmark's timers in their callbacks). idle: whether the window idles while
    quiet (:data:`IDLE_FPS`; default: only when neither ``automation`` nor ``test_function`` drives it).

    Ctrl+C (SIGINT, when called on the main thread) closes the window at the next frame and
    raises KeyboardInterrupt once it is closed and the workers stopped (the command line's
    "interrupted", exit status 130)."""
    import_imgui()
    check_display()
    if idle is None:
        idle = automation is None and test_function is None
    session = ViewerSession(state)
    previous_handler, installed, app = None, False, None
    try:
        app = ViewerApp(state, session, automation, save_dir, on_frame, idle=idle)
        # only over Python's own handler (not SIG_IGN: a background or nohup run keeps ignoring it)
        if threading.current_thread() is threading.main_thread() and callable(signal.getsignal(signal.SIGINT)):
            def interrupt(signum, frame):  # runs on the main thread, between two Python lines of a frame
                app.interrupted = True
                signal.signal(signal.SIGINT, previous_handler)  # a second Ctrl+C is the usual KeyboardInterrupt

            previous_handler = signal.signal(signal.SIGINT, interrupt)
            installed = True
        app.pinned = None if pinned is None else tuple(int(v) for v in pinned)
        params, add_ons = app.runner_params(window_size)
        if configure is not None:
            configure(params, add_ons)
        try:
            if test_function is not None:
                from imgui_bundle.immapp import testing

                def watchdog():  # the engine aborts a test after 60 s; a loaded machine's renders take longer
                    io = app.imgui.test_engine.get_io(app.hello_imgui.get_imgui_test_engine())
                    io.config_watchdog_warning = TEST_WATCHDOG_SECONDS
                    io.config_watchdog_kill_test = TEST_WATCHDOG_SECONDS

                params.callbacks.register_tests = watchdog

                testing.run(test_function=lambda ctx: test_function(ctx, app), runner_params=params,
                            add_ons_params=add_ons, run_speed=testing.TestRunSpeed.fast)
            else:
                app.immapp.run(params, add_ons)
        except RuntimeError as error:
            if "glfwInit" in str(error) or "glfw" in str(error).lower():
                raise ViewerError(f"cannot open a window ({str(error).strip()}); on a machine without a display run: "
                                  f"{XVFB_HINT}") from None
            if "OpenGL" in str(error) or "GL" in str(error):
                raise ViewerError(f"no OpenGL context for the window ({str(error).strip()}); install Mesa's GL "
                                  f"(Debian: libgl1-mesa-dri libglx-mesa0) or run under {XVFB_HINT}") from None
            raise
        if app.interrupted:
            raise KeyboardInterrupt
        if automation is not None:
            if app.automation_error:
                raise ViewerError(f"headless run failed: {app.automation_error}")
            if (automation.panels_out or automation.state_out) and app.outputs is None:
                raise ViewerError("headless run failed: the window closed before the renders settled (nothing written)")
            outputs = app.outputs if app.outputs is not None else OutputSet()
            with outputs:  # all the headless run's files, or none
                if automation.screenshot:
                    image = app.hello_imgui.final_app_window_screenshot()
                    if image is None or image.size == 0:
                        raise ViewerError("the window's screenshot is empty (no frame was rendered)")
                    asked = tuple(int(v) for v in window_size)
                    if (image.shape[1], image.shape[0]) != asked:  # the window manager's or the screen's size won
                        warn(f"--window {asked[0]}x{asked[1]}: the window opened at {image.shape[1]}x{image.shape[0]} "
                             f"(a smaller screen, or the display's scaling); the screenshot is that size")
                    save_png(np.ascontiguousarray(image), automation.screenshot, outputs=outputs)
        return app.exit_status, app
    finally:
        if app is not None and app.outputs is not None:
            app.outputs.abort()  # a run that failed or was interrupted leaves no file (harmless after the commit)
        if installed:
            signal.signal(signal.SIGINT, previous_handler)
        session.close()
