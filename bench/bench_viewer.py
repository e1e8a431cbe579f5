"""Viewer benchmark (issue 10): the UI's frame rate while numpy renders in the background, and
the time from releasing a slider to the full-size numpy panel.

    python bench/bench_viewer.py [--seconds 8] [--trials 10] [--json bench/results/viewer.json]

Scene: the report's monkey (suzanne.obj, scenes/fig10's camera and light), Phong, 640 x 480.

* ``frame_rate``: the window (under $DISPLAY, or under ``xvfb-run`` started here when none is
  set) while the fov changes every 5th frame, so that the numpy worker is always rendering:
  frames per second, median and 95th percentile frame time, numpy renders finished. The window
  is capped at softraster.viewer.app.MAX_FPS. The same window with nothing changing (idle) is
  measured first, for comparison.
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
import os
import shutil
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)


def monkey_scene():
    from softraster.scene import load_scene

    scene = load_scene(os.path.join(HERE, "..", "scenes", "fig10_monkey_shading.toml"))
    return scene.replace(size=(640, 480), shading="phong", figure=None)


def frame_rate(seconds: float, changing: bool) -> dict:
    """Run the window on the monkey for ``seconds``; the fov changes every 5th frame if ``changing``."""
    from softraster.viewer.app import MAX_FPS, run_viewer
    from softraster.viewer.state import ViewerState

    state = ViewerState(monkey_scene(), follow_panel=False)
    times: list[float] = []
    start = {}

    def on_frame(app):
        now = time.perf_counter()
        if not start and app.session.settled():
            start["t"] = now  # measure from the first settled frame: start-up excluded
        if "t" not in start:
            return
        times.append(now)
        if changing and len(times) % 5 == 0:
            state.set_camera(fov_y=40.0 + (len(times) // 5) % 20)
        if now - start["t"] > seconds:
            app.hello_imgui.get_runner_params().app_shall_exit = True

    _, app = run_viewer(state, window_size=(1280, 800), on_frame=on_frame)
    deltas = [b - a for a, b in zip(times, times[1:])]
    return {
        "changing": changing,
        "seconds": times[-1] - times[0],
        "frames": len(times),
        "fps": (len(times) - 1) / (times[-1] - times[0]),
        "frame_ms_median": 1000 * statistics.median(deltas),
        "frame_ms_p95": 1000 * sorted(deltas)[int(0.95 * (len(deltas) - 1))],
        "numpy_renders": app.session.renders["numpy"],
        "numpy_reduced_renders": app.session.renders["numpy_reduced"],
        "max_fps_cap": MAX_FPS,
    }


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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=8.0, help="seconds of each frame-rate run")
    parser.add_argument("--trials", type=int, default=10, help="slider releases timed")
    parser.add_argument("--json", default=os.path.join(HERE, "results", "viewer.json"), help="where to write the results")
    parser.add_argument("--worker", choices=("frames",), help=argparse.SUPPRESS)
    arguments = parser.parse_args(argv)
    if arguments.worker == "frames":  # in the display's process
        print(json.dumps([frame_rate(arguments.seconds, False), frame_rate(arguments.seconds, True)]))
        return 0
    command = [sys.executable, os.path.abspath(__file__), "--worker", "frames", "--seconds", str(arguments.seconds)]
    if not os.environ.get("DISPLAY"):
        if shutil.which("xvfb-run") is None:
            sys.exit("no DISPLAY and no xvfb-run (Debian: apt-get install xvfb xauth)")
        command = ["xvfb-run", "-a", "-s", "-screen 0 1280x800x24", *command]
    frames = json.loads(subprocess.run(command, capture_output=True, text=True, check=True).stdout.splitlines()[-1])
    release = release_to_full(arguments.trials)
    result = {"scene": "suzanne (scenes/fig10_monkey_shading.toml), phong, 640x480", "frame_rate": frames,
              "release_to_full": release, "load_average": os.getloadavg(), "cpus": os.cpu_count()}
    from bench_gl import save_results

    save_results(arguments.json, result)
    for run in frames:
        print(f"UI {'while numpy renders' if run['changing'] else 'idle':22s}: {run['fps']:.1f} fps, frame median "
              f"{run['frame_ms_median']:.1f} ms, p95 {run['frame_ms_p95']:.1f} ms; numpy renders {run['numpy_renders']}")
    print(f"release -> full numpy panel: best {release['release_to_full_ms_best']:.0f} ms, median "
          f"{release['release_to_full_ms_median']:.0f} ms (numpy render alone: best {release['numpy_render_ms_best']:.0f} ms, "
          f"median {release['numpy_render_ms_median']:.0f} ms; GL {release['gl_render_ms_median']:.0f} ms)")
    print(f"load average {result['load_average'][0]:.2f} on {result['cpus']} CPUs; {arguments.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
