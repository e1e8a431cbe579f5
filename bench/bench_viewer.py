"""Viewer benchmark (issue 10): the UI's frame rate while numpy renders in the background, and
the time from releasing a slider to the full-size numpy panel.

    python bench/bench_viewer.py [--seconds 5] [--rounds 2] [--trials 10] [--json bench/results/viewer.json]

Scene: the report's monkey (suzanne.obj, scenes/fig10's camera and light), Phong, 640 x 480.

* ``frame_rate``: the window (under $DISPLAY, or under ``xvfb-run`` started here when none is
  set), 1280 x 800, each run in a process of its own, for ``--seconds`` from the first settled
  frame: ``idle`` (nothing changes) and ``changing`` (the fov changes every 5th frame, so that
  the numpy, GL and comparison workers are always busy). Each run reports frames per second,
  the median and 95th percentile frame (from one frame's end to the next), and where a frame's
  time goes: the Python of the frame (``gui_ms``, the app's 60 fps cap's sleep included), the
  drawing and swap (``draw_swap_ms``: from hello_imgui's before_swap to after_swap callback;
  llvmpipe draws the frame there), the time from after_swap to the next frame's Python
  (``between_ms``: GLFW's events and the wait for the GIL), and the CPU time per frame of
  the llvmpipe threads (the window's and the GL panel's EGL context's) and of the others
  (the GUI thread and the workers). Four configurations, interleaved, in ``--rounds`` rounds
  (the same minutes): ``empty`` (a small Dear ImGui window with one line of text in the window,
  the same size and GL settings as ``after``: the floor), ``bare`` (hello_imgui's window over the
  whole window with that line: the baseline the docs first measured), ``before`` (the window as it was: hello_imgui's 8 samples of
  multisampling, Dear ImGui's window background and a rectangle under each image, the workers at
  the window's priority) and ``after`` (the viewer as it is). The viewer's fixed 640 x 480 image
  is letterboxed in panels about 310 x 520. ``cpu_probe``: the cores two
  busy processes got in one second, before each round (how much of the machine other jobs
  left).
* ``release_to_full``: without a window (ViewerSession, the viewer's worker threads): a slider
  drag (5 changes with interacting=True, reduced renders) then its release; the time from the
  release (the first update with interacting=False) to the full-size numpy render of the released
  state in the session, best and median of --trials; beside it the plain numpy render time of
  the same state and the GL render of that state, in the same run.

A measurement, not a test: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import shutil
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

CONFIGURATIONS = ("empty", "bare", "before", "after")
WINDOW_SIZE = (1280, 800)


def monkey_scene():
    from softraster.scene import load_scene

    scene = load_scene(os.path.join(HERE, "..", "scenes", "fig10_monkey_shading.toml"))
    return scene.replace(size=(640, 480), shading="phong", figure=None)


def thread_cpu() -> dict[str, float]:
    """CPU seconds of each thread of this process ({"name:tid": seconds}; Linux /proc)."""
    tick, out = os.sysconf("SC_CLK_TCK"), {}
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/comm") as stream:
                name = stream.read().strip()
            with open(f"/proc/self/task/{tid}/stat") as stream:
                fields = stream.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        out[f"{name}:{tid}"] = (int(fields[11]) + int(fields[12])) / tick
    return out


def _burn(seconds, queue):
    start, cpu = time.time(), time.process_time()
    while time.time() - start < seconds:
        pass
    queue.put(time.process_time() - cpu)


def cpu_probe(seconds: float = 1.0) -> float:
    """The CPU seconds per second that two busy processes got: 2.0 on an idle 2-core machine."""
    queue = multiprocessing.Queue()
    workers = [multiprocessing.Process(target=_burn, args=(seconds, queue)) for _ in range(2)]
    for worker in workers:
        worker.start()
    for worker in workers:
        worker.join()
    return sum(queue.get() for _ in workers) / seconds


class FrameClock:
    """Timestamps of each frame's phases and the threads' CPU time over the measured frames."""

    def __init__(self):
        self.marks = {"gui0": [], "gui1": [], "before_swap": [], "after_swap": []}
        self.start = self.end = None

    def configure(self, params, add_ons=None):
        params.callbacks.before_swap = lambda: self.marks["before_swap"].append(time.perf_counter())
        params.callbacks.after_swap = lambda: self.marks["after_swap"].append(time.perf_counter())

    def begin(self):
        self.start = (time.perf_counter(), thread_cpu(), len(self.marks["gui1"]))

    def finish(self):
        self.end = (time.perf_counter(), thread_cpu(), len(self.marks["gui1"]))

    def summary(self) -> dict:
        (t0, cpu0, i0), (t1, cpu1, i1) = self.start, self.end
        gui0, gui1 = self.marks["gui0"][i0:i1], self.marks["gui1"][i0:i1]
        before, after = self.marks["before_swap"][i0:i1], self.marks["after_swap"][i0:i1]
        ends = gui1
        deltas = [b - a for a, b in zip(ends, ends[1:])]
        frames = len(deltas)
        used = {key: cpu1[key] - cpu0.get(key, 0.0) for key in cpu1}
        llvmpipe = sum(v for k, v in used.items() if k.startswith("llvmpipe"))
        others = sum(v for k, v in used.items() if not k.startswith("llvmpipe"))

        def ms(values, q=0.5):
            return 1000 * sorted(values)[int(q * (len(values) - 1))] if values else float("nan")

        return {
            "seconds": ends[-1] - ends[0],
            "frames": frames,
            "fps": frames / (ends[-1] - ends[0]),
            "frame_ms_median": 1000 * statistics.median(deltas),
            "frame_ms_p95": ms(deltas, 0.95),
            "gui_ms_median": ms([b - a for a, b in zip(gui0, gui1)]),
            "draw_swap_ms_median": ms([b - a for a, b in zip(before, after)]),
            "between_ms_median": ms([b - a for a, b in zip(after, gui0[1:])]),
            "between_ms_p95": ms([b - a for a, b in zip(after, gui0[1:])], 0.95),
            "llvmpipe_cpu_ms_per_frame": 1000 * llvmpipe / frames,
            "other_cpu_ms_per_frame": 1000 * others / frames,
            "process_cores": (llvmpipe + others) / (t1 - t0),
        }


def bare_window(seconds: float, empty: bool = False) -> dict:
    """A Dear ImGui window with one line of text, the viewer's size and GL settings: hello_imgui's
    window over the whole window (the baseline docs/viewer.md first measured), or with ``empty``
    a small one (the floor: the GL clear, Xvfb's copy and a few triangles)."""
    from imgui_bundle import hello_imgui, imgui, immapp

    from softraster.viewer.app import ANTI_ALIASING_SAMPLES

    clock, count = FrameClock(), [0]

    def gui():
        clock.marks["gui0"].append(time.perf_counter())
        if empty:
            imgui.begin("empty")
        imgui.text("a bare Dear ImGui window")
        if empty:
            imgui.end()
        count[0] += 1
        if count[0] == 20:
            clock.begin()
        clock.marks["gui1"].append(time.perf_counter())
        if clock.start and time.perf_counter() - clock.start[0] > seconds:
            clock.finish()
            hello_imgui.get_runner_params().app_shall_exit = True

    params = hello_imgui.RunnerParams()
    params.app_window_params.window_geometry.size = WINDOW_SIZE
    params.callbacks.show_gui = gui
    params.ini_disable = True
    params.fps_idling.enable_idling = False
    params.renderer_backend_options.open_gl_options.anti_aliasing_samples = ANTI_ALIASING_SAMPLES
    if empty:
        params.imgui_window_params.default_imgui_window_type = hello_imgui.DefaultImGuiWindowType.no_default_window
    clock.configure(params)
    immapp.run(params)
    return {"configuration": "empty" if empty else "bare", "changing": False, **clock.summary()}


def frame_rate(seconds: float, changing: bool, configuration: str = "after") -> dict:
    """Run the window on the monkey for ``seconds``; the fov changes every 5th frame if ``changing``.
    configuration "before": the window's drawing and the workers' priority as before the fix."""
    from softraster.viewer import app as app_module
    from softraster.viewer import session as session_module
    from softraster.viewer.state import ViewerState

    if configuration == "before":
        app_module.ANTI_ALIASING_SAMPLES = 8  # hello_imgui's default
        app_module.FLAT_BACKGROUND = False
        session_module.WORKER_NICE = 0
    state = ViewerState(monkey_scene(), follow_panel=False)
    clock = FrameClock()
    gui = app_module.ViewerApp.gui

    def timed_gui(self):
        clock.marks["gui0"].append(time.perf_counter())
        gui(self)
        clock.marks["gui1"].append(time.perf_counter())

    app_module.ViewerApp.gui = timed_gui
    measured = {"frames": 0}

    def on_frame(app):  # called at the end of gui(), before timed_gui's mark
        if clock.start is None:
            if app.session.settled() and app.frames > 20:
                clock.begin()  # from the first settled frame: start-up excluded
            return
        measured["frames"] += 1
        if changing and measured["frames"] % 5 == 0:
            state.set_camera(fov_y=40.0 + (measured["frames"] // 5) % 20)
        if time.perf_counter() - clock.start[0] > seconds:
            clock.finish()
            app.hello_imgui.get_runner_params().app_shall_exit = True

    try:
        # idle=False: the window's cost a frame is what is measured ("idle" is a state that does
        # not change, not hello_imgui's idling, which an interactive window enters once quiet)
        _, app = app_module.run_viewer(state, window_size=WINDOW_SIZE, on_frame=on_frame, configure=clock.configure,
                                       idle=False)
    finally:
        app_module.ViewerApp.gui = gui
    return {"configuration": configuration, "changing": changing, **clock.summary(),
            "numpy_renders": app.session.renders["numpy"], "gl_renders": app.session.renders["gl"],
            "comparisons": app.session.renders["compare"], "max_fps_cap": app_module.MAX_FPS,
            "anti_aliasing_samples": app_module.ANTI_ALIASING_SAMPLES, "flat_background": app_module.FLAT_BACKGROUND,
            "worker_nice": session_module.WORKER_NICE}


def release_to_full(trials: int) -> dict:
    from softraster.viewer.session import ViewerSession
    from softraster.viewer.state import ViewerState

    state = ViewerState(monkey_scene(), follow_panel=False)
    session = ViewerSession(state)
    try:
        session.wait_settled(120)
        timings, plain, gl = [], [], []
        for trial in range(trials):
            for step in range(5):  # the drag: reduced renders while the slider is held
                state.set_camera(fov_y=40.0 + trial + step * 0.1)
                session.update(interacting=True)
                time.sleep(0.02)
            released = time.perf_counter()
            session.update(interacting=False)
            while not (session.numpy is not None and session.numpy.revision == state.revision
                       and not session.numpy.reduced):
                time.sleep(0.0005)
                session.update(interacting=False)
            timings.append(time.perf_counter() - released)
            session.wait_settled(120)
            start = time.perf_counter()
            state.scene.render()
            plain.append(time.perf_counter() - start)
            start = time.perf_counter()
            session.call_gl(lambda: state.scene.render(backend="gl", mode=state.mode))
            gl.append(time.perf_counter() - start)
        return {"trials": trials, "release_to_full_ms_best": 1000 * min(timings),
                "release_to_full_ms_median": 1000 * statistics.median(timings),
                "numpy_render_ms_best": 1000 * min(plain), "numpy_render_ms_median": 1000 * statistics.median(plain),
                "gl_render_ms_median": 1000 * statistics.median(gl), "faces": state.scene.mesh.face_count,
                "size": list(state.scene.size)}
    finally:
        session.close()


def run_frames(seconds: float, configuration: str, changing: bool) -> dict:
    """One frame-rate run in a process of its own (under xvfb-run when there is no display)."""
    command = [sys.executable, os.path.abspath(__file__), "--worker", configuration, "--seconds", str(seconds)]
    if changing:
        command.append("--changing")
    if not os.environ.get("DISPLAY"):
        if shutil.which("xvfb-run") is None:
            sys.exit("no DISPLAY and no xvfb-run (Debian: apt-get install xvfb xauth)")
        command = ["xvfb-run", "-a", "-s", f"-screen 0 {WINDOW_SIZE[0]}x{WINDOW_SIZE[1]}x24", *command]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode:
        sys.exit(f"frame-rate run {configuration} failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="seconds of each frame-rate run")
    parser.add_argument("--rounds", type=int, default=2, help="rounds of the interleaved frame-rate runs")
    parser.add_argument("--trials", type=int, default=10, help="slider releases timed")
    parser.add_argument("--json", default=os.path.join(HERE, "results", "viewer.json"), help="where to write the results")
    parser.add_argument("--worker", choices=CONFIGURATIONS, help=argparse.SUPPRESS)
    parser.add_argument("--changing", action="store_true", help=argparse.SUPPRESS)
    arguments = parser.parse_args(argv)
    if arguments.worker:  # in the display's process
        if arguments.worker in ("bare", "empty"):
            result = bare_window(arguments.seconds, arguments.worker == "empty")
        else:
            result = frame_rate(arguments.seconds, arguments.changing, arguments.worker)
        print(json.dumps(result))
        return 0
    runs, probes = [], []
    for _ in range(arguments.rounds):
        probes.append(cpu_probe())
        runs.append(run_frames(arguments.seconds, "empty", False))
        runs.append(run_frames(arguments.seconds, "bare", False))
        for configuration in ("before", "after"):
            for changing in (False, True):
                runs.append(run_frames(arguments.seconds, configuration, changing))
    release = release_to_full(arguments.trials)
    result = {"scene": "suzanne (scenes/fig10_monkey_shading.toml), phong, 640x480", "window": list(WINDOW_SIZE),
              "frame_rate": runs, "cpu_probe_cores": probes, "release_to_full": release,
              "load_average": os.getloadavg(), "cpus": os.cpu_count()}
    from bench_gl import save_results

    save_results(arguments.json, result)
    print(f"{'window':8s} {'':8s} {'fps':>5s} {'median':>7s} {'p95':>6s} {'python':>7s} {'draw+swap':>9s} "
          f"{'between':>8s} {'llvmpipe':>9s} {'others':>7s} {'cores':>5s} {'numpy':>5s}")
    for run in runs:
        print(f"{run['configuration']:8s} {'changing' if run['changing'] else 'idle':8s} {run['fps']:5.1f} "
              f"{run['frame_ms_median']:6.1f}  {run['frame_ms_p95']:5.0f}  {run['gui_ms_median']:6.1f} "
              f"{run['draw_swap_ms_median']:9.1f} {run['between_ms_median']:8.1f} "
              f"{run['llvmpipe_cpu_ms_per_frame']:9.1f} {run['other_cpu_ms_per_frame']:7.1f} "
              f"{run['process_cores']:5.2f} {run.get('numpy_renders', ''):>5}")
    print("(ms: frame median and p95, the Python of a frame, draw+swap, between frames; CPU ms per frame: "
          "llvmpipe threads, others; cores the process used; numpy renders finished)")
    print(f"cores two busy processes got before each round: {', '.join(f'{p:.2f}' for p in probes)} of {os.cpu_count()}")
    print(f"release -> full numpy panel: best {release['release_to_full_ms_best']:.0f} ms, median "
          f"{release['release_to_full_ms_median']:.0f} ms (numpy render alone: best {release['numpy_render_ms_best']:.0f} ms, "
          f"median {release['numpy_render_ms_median']:.0f} ms; GL {release['gl_render_ms_median']:.0f} ms)")
    print(f"load average {result['load_average'][0]:.2f} on {result['cpus']} CPUs; {arguments.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
