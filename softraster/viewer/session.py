"""The viewer's renders, without imgui: which render is wanted for the current state, the
workers that make them, and the newest result of each panel.

Three :class:`~softraster.viewer.worker.LatestWorker` threads, newest request wins on each:

* ``gl``: the GL renders. softraster.gl's headless EGL context is current on the thread that
  made it, so every call of softraster's GL backend in a viewer process runs on one process-wide
  thread (:func:`gl_thread`), never on the GUI thread, whose current context is the window's;
* ``numpy``: the numpy renders, at 1 / REDUCED_FACTOR of the size while a control is being
  dragged (``interacting``) and at full size once it is released;
* ``compare``: the comparison (softraster.compare) of the GL and the full-size numpy render of
  the same revision, and its heat map.

The UI thread calls :meth:`ViewerSession.update` once a frame; it never waits.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from ..coverage import FRAMING_HINT
from .analysis import compare_panels, comparison_numbers, display_image
from .state import REDUCED_FACTOR, ViewerState, reduced_size
from .worker import LatestWorker


_GL_THREAD: LatestWorker | None = None
#: How much nicer than the window the render threads run (Linux ``nice`` steps; 0: the same):
#: on a machine whose cores the renders fill, the window's frames come first.
WORKER_NICE = 10
#: The same for the GL renders' threads (softraster.gl's context and the llvmpipe threads it starts).
GL_NICE = 5


def gl_thread() -> LatestWorker:
    """The process's one thread for softraster.gl (created on first use, lives as long as the
    process): run work there with ``gl_thread().call(job)``."""
    global _GL_THREAD
    if _GL_THREAD is None:
        _GL_THREAD = LatestWorker("softraster-gl-context", nice=GL_NICE)
    return _GL_THREAD


@dataclass(frozen=True, eq=False)
class Request:
    """What a worker was asked to render: the state ``revision`` and its ``scene``, GL input
    ``mode`` and comparison ``tolerances``, and whether the render is ``reduced``. Travels with
    the job and comes back with its result, so that a result always knows its own scene."""

    revision: int
    scene: Any
    mode: str
    tolerances: Any = None
    reduced: bool = False


@dataclass(frozen=True)
class PanelResult:
    """A render shown in a panel: the state ``revision`` it was made for, the Framebuffer (None
    with an ``error`` message), whether it is ``reduced``, the ``seconds`` it took, the
    :class:`Request` (scene, mode, tolerances) it was made from, the ``image`` its texture shows
    ((H, W, 4) uint8, analysis.display_image, made on the worker) and the ``warnings`` softraster
    gave while rendering it (their messages)."""

    revision: int
    framebuffer: Any
    reduced: bool
    seconds: float
    error: str | None = None
    request: Any = None
    image: Any = None
    warnings: tuple = ()

    @property
    def scene(self):
        """The Scene rendered (at the full size of the state, also for a reduced render)."""
        return self.request.scene


@dataclass(frozen=True)
class ComparisonResult:
    """The difference panel: revision, softraster.compare's SceneComparison, heat map (H, W, 3)
    uint8 and its scale, the numbers shown (analysis.comparison_numbers), seconds; or an error.
    ``image``: the heat map as its texture takes it (made on the worker)."""

    revision: int
    comparison: Any
    heat: Any
    scale: float
    numbers: dict | None
    seconds: float
    error: str | None = None
    request: Any = None
    image: Any = None

    @property
    def scene(self):
        return self.request.scene


@dataclass(frozen=True)
class Explanation:
    """softraster explain's derivation of a pinned ``pixel`` in state ``revision``: its report
    (softraster.explain.explain_pixel) and text (format_report), or an ``error``."""

    revision: int
    pixel: tuple
    report: dict | None
    text: str | None
    seconds: float
    error: str | None = None


def _explain(scene, pixel) -> tuple[dict, str]:
    from ..explain import explain_pixel, format_report

    report = explain_pixel(scene, pixel)
    return report, format_report(report)


def _render_shown(render) -> tuple:
    """(framebuffer, its display image, the seconds ``render()`` took): the image is made here, on
    the worker, so that the window's frame only copies it into a texture."""
    start = time.perf_counter()
    framebuffer = render()
    seconds = time.perf_counter() - start
    return framebuffer, display_image(framebuffer.color), seconds


def _compare_shown(*arguments) -> tuple:
    """compare_panels(*arguments) and the heat map's display image."""
    comparison, heat, scale = compare_panels(*arguments)
    return comparison, heat, scale, display_image(heat)


def _warm_up() -> None:
    try:
        import skimage.metrics  # noqa: F401  (PSNR and SSIM of softraster.compare)
    except ImportError:
        pass


class ViewerSession:
    """The renders of a :class:`ViewerState`: ``gl``, ``numpy`` and ``difference`` (the newest
    result of each, None before the first; each knows the scene it was made from)."""

    def __init__(self, state: ViewerState, reduced_factor: int = REDUCED_FACTOR):
        self.state = state
        self.reduced_factor = reduced_factor
        self.workers = {name: LatestWorker(f"softraster-{name}", nice=GL_NICE if name == "gl" else WORKER_NICE)
                        for name in ("gl", "numpy", "compare", "explain")}
        self.gl: PanelResult | None = None
        self.numpy: PanelResult | None = None
        self.difference: ComparisonResult | None = None
        self.explanation: Explanation | None = None
        self._requested = {"gl": None, "numpy": None, "compare": None, "explain": None}
        self.renders = {"gl": 0, "numpy": 0, "numpy_reduced": 0, "compare": 0}
        self.workers["compare"].submit(None, _warm_up)  # scikit-image's import, before the first comparison

    # -- per frame ---------------------------------------------------------------------------------

    def update(self, interacting: bool = False) -> set[str]:
        """Request what the current state lacks and collect finished results; returns the names
        of the panels that changed ("gl", "numpy", "difference")."""
        revision = self.state.revision
        scene, mode = self.state.scene, self.state.mode
        if self._requested["gl"] != revision:
            self._requested["gl"] = revision
            request = Request(revision, scene, mode, self.state.tolerances)
            self.workers["gl"].submit(request, lambda: _render_shown(
                lambda: gl_thread().call(lambda: scene.render(backend="gl", mode=mode))))
        wanted = (revision, bool(interacting))
        current = self._requested["numpy"]
        if current is None or current[0] != revision or (current[1] and not interacting):
            self._requested["numpy"] = wanted
            request = Request(revision, scene, mode, self.state.tolerances, bool(interacting))
            if interacting:
                small = scene.replace(size=reduced_size(scene.size, self.reduced_factor))
                self.workers["numpy"].submit(request, lambda: _render_shown(small.render))
            else:
                self.workers["numpy"].submit(request, lambda: _render_shown(scene.render))
        changed = set()
        for result in self.workers["gl"].poll():
            request = result.key
            framebuffer, image, seconds = result.value if result.value is not None else (None, None, result.seconds)
            self.gl = PanelResult(request.revision, framebuffer, False, seconds, result.error, request, image,
                                  result.warnings)
            self.renders["gl"] += 1
            changed.add("gl")
        for result in self.workers["numpy"].poll():
            request = result.key
            rev, reduced = request.revision, request.reduced
            if self.numpy is not None and not self.numpy.reduced and self.numpy.revision == rev and reduced:
                continue  # a late reduced render never replaces the full one of the same state
            framebuffer, image, seconds = result.value if result.value is not None else (None, None, result.seconds)
            self.numpy = PanelResult(rev, framebuffer, reduced, seconds, result.error, request, image, result.warnings)
            self.renders["numpy_reduced" if reduced else "numpy"] += 1
            changed.add("numpy")
        for result in self.workers["compare"].poll():
            if result.key is None:
                continue  # the warm-up
            request = result.key
            if result.error is not None:
                self.difference = ComparisonResult(request.revision, None, None, 0.0, None, result.seconds,
                                                   result.error, request)
            else:
                comparison, heat, scale, image = result.value
                self.difference = ComparisonResult(request.revision, comparison, heat, scale,
                                                   comparison_numbers(comparison), result.seconds, None, request, image)
            self.renders["compare"] += 1
            changed.add("difference")
        for result in self.workers["explain"].poll():
            revision, pixel = result.key
            report, text = result.value if result.value is not None else (None, None)
            self.explanation = Explanation(revision, pixel, report, text, result.seconds, result.error)
            changed.add("explanation")
        self._request_comparison()
        return changed

    def explain(self, pixel) -> None:
        """Ask for softraster explain's derivation of ``pixel`` (column, row from the top) in the
        current state (on its own worker; the newest pixel wins). None asks for nothing."""
        if pixel is None:
            return
        key = (self.state.revision, (int(pixel[0]), int(pixel[1])))
        if self._requested["explain"] == key:
            return
        self._requested["explain"] = key
        scene = self.state.scene
        self.workers["explain"].submit(key, lambda: _explain(scene, key[1]))

    def _request_comparison(self) -> None:
        gl, numpy = self.gl, self.numpy
        if gl is None or numpy is None or numpy.reduced or gl.revision != numpy.revision:
            return
        if self._requested["compare"] == gl.revision or gl.error or numpy.error:
            return
        request = gl.request
        self._requested["compare"] = gl.revision
        gl_fb, numpy_fb = gl.framebuffer, numpy.framebuffer
        self.workers["compare"].submit(request, lambda: _compare_shown(request.scene, request.mode, numpy_fb, gl_fb,
                                                                       request.tolerances))

    # -- questions ----------------------------------------------------------------------------------

    def settled(self) -> bool:
        """The current state is fully shown: GL and full-size numpy renders of this revision, and
        their comparison (or an error in one of them, which the window shows)."""
        revision = self.state.revision
        gl, numpy, difference = self.gl, self.numpy, self.difference
        if gl is None or numpy is None or gl.revision != revision or numpy.revision != revision or numpy.reduced:
            return False
        if gl.error or numpy.error:
            return True
        return difference is not None and difference.revision == revision

    def quiet(self) -> bool:
        """:meth:`settled`, and no worker runs, waits or holds an undelivered result (the pinned
        pixel's derivation included): nothing changes until the state does."""
        return self.settled() and all(worker.idle for worker in self.workers.values())

    def errors(self) -> list[str]:
        """The error messages of the panels now shown."""
        return [f"{name}: {panel.error}" for name, panel in (("OpenGL", self.gl), ("softraster", self.numpy),
                                                             ("difference", self.difference))
                if panel is not None and panel.error]

    def warnings(self) -> list[str]:
        """The SoftrasterWarnings of the renders now shown (e.g. "nothing covered"), each once, with
        the panels that gave it ("OpenGL and softraster: ..." when both did; the window shows them,
        not stderr), without the command line's advice on framing (the window has its own controls)."""
        panels: dict = {}
        for name, panel in (("OpenGL", self.gl), ("softraster", self.numpy)):
            for message in (panel.warnings if panel is not None else ()):
                panels.setdefault(message.replace(FRAMING_HINT, ""), []).append(name)
        return [f"{' and '.join(dict.fromkeys(names))}: {message}" for message, names in panels.items()]

    def wait_settled(self, timeout: float = 60.0, interval: float = 0.005) -> bool:
        """Call :meth:`update` until :meth:`settled` (for scripts and tests without a window)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.update(False)
            if self.settled():
                return True
            time.sleep(interval)
        return False

    def call_gl(self, job, timeout: float = 120.0):
        """Run ``job`` on the GL worker's thread and return its value: any other use of
        softraster.gl in a viewer process (the GL context is current on that thread only)."""
        return gl_thread().call(job, timeout)

    def close(self) -> None:
        for worker in self.workers.values():
            worker.close()
