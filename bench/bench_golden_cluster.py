"""Golden sets on a Dask cluster against the process pool: the overhead per task of ``--scheduler``.

    python bench/bench_golden_cluster.py [--scenes 200] [--repeat 3] [--json bench/results/golden_cluster.json]

Writes --scenes small scene files (an icosphere of 80 triangles, 32 x 24, phong, each turned by
another angle) into a temporary folder and generates their golden set, into a fresh folder each
time, with

* ``jobs 1``: one process (what one task costs: render, encode, write);
* ``jobs 2``: golden.ProcessExecutor(2), a pool started for the run (what ``--jobs 2`` costs);
* ``local:2 cold``: golden_cluster.connect("local:2") + the run + close: what
  ``--scheduler local:2`` costs on the command line, LocalCluster start and stop included;
* ``local:2 warm``: the run alone on a LocalCluster of 2 processes started before (a running
  cluster: what ``--scheduler tcp://...`` costs once connected);
* ``local:2 warm, 1 a task``: the same with one scene per Dask task (golden_cluster.batch_size
  forced to 1: how runs went before batching), for the A/B in the same minutes.

Each is the median of --repeat runs (wall clock). The overhead per task is
(local:2 warm - jobs 2) / scenes. All outputs are compared byte for byte with jobs 1's.
A measurement, not a test: nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import platform
import shutil
import statistics
import sys
import tempfile
import time

from softraster import golden, golden_cluster

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import bench_gl  # noqa: E402  (its results writer)

SCENE = """\
size = [32, 24]
shading = "phong"
[mesh]
builtin = "icosphere"
subdivisions = 1
[model]
rotate_deg = [10.0, {angle}, 0.0]
[camera]
eye = [0.0, 0.0, 3.5]
"""


def write_scenes(folder: pathlib.Path, count: int) -> pathlib.Path:
    folder.mkdir(parents=True)
    for index in range(count):
        (folder / f"s{index:04d}.toml").write_text(SCENE.format(angle=index * 360.0 / count))
    return folder


def folder_bytes(folder: pathlib.Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def timed(run, out: pathlib.Path) -> float:
    shutil.rmtree(out, ignore_errors=True)
    start = time.perf_counter()
    run(out)
    return time.perf_counter() - start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=200, help="how many scenes")
    parser.add_argument("--repeat", type=int, default=3, help="runs of each configuration (median reported)")
    parser.add_argument("--json", default=os.path.join(HERE, "results", "golden_cluster.json"),
                        help="where to write the results")
    arguments = parser.parse_args(argv)
    root = pathlib.Path(tempfile.mkdtemp(prefix="bench-golden-cluster-"))
    try:
        scenes = write_scenes(root / "scenes", arguments.scenes)
        times = {}

        def record(name, run):
            times[name] = [timed(run, root / name) for _ in range(arguments.repeat)]
            print(f"  {name:<14} median {statistics.median(times[name]):.3f} s  (runs "
                  f"{', '.join(f'{t:.3f}' for t in times[name])})", file=sys.stderr)

        record("jobs 1", lambda out: golden.generate([scenes], out, jobs=1))
        record("jobs 2", lambda out: golden.generate([scenes], out, jobs=2))

        def cold(out):
            with golden_cluster.connect("local:2") as executor:
                golden.generate([scenes], out, executor=executor)

        record("local:2 cold", cold)
        start = time.perf_counter()
        with golden_cluster.connect("local:2") as executor:
            started = time.perf_counter() - start
            record("local:2 warm", lambda out: golden.generate([scenes], out, executor=executor))
            batched = golden_cluster.batch_size
            golden_cluster.batch_size = lambda tasks, threads: 1
            try:
                record("local:2 warm, 1 a task", lambda out: golden.generate([scenes], out, executor=executor))
            finally:
                golden_cluster.batch_size = batched
            start = time.perf_counter()
        stopped = time.perf_counter() - start
        reference = folder_bytes(root / "jobs 1")
        identical = {name: folder_bytes(root / name) == reference for name in times}
    finally:
        shutil.rmtree(root, ignore_errors=True)
    median = {name: statistics.median(values) for name, values in times.items()}
    count = arguments.scenes
    result = {
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform(),
                    "load_average": list(os.getloadavg())},
        "scenes": count,
        "seconds": times,
        "median_seconds": median,
        "ms_per_scene": {name: 1000 * value / count for name, value in median.items()},
        "overhead_ms_per_task_warm_vs_jobs_2": 1000 * (median["local:2 warm"] - median["jobs 2"]) / count,
        "overhead_ms_per_task_warm_unbatched_vs_jobs_2":
            1000 * (median["local:2 warm, 1 a task"] - median["jobs 2"]) / count,
        "batch_size": golden_cluster.batch_size(count, 2),
        "overhead_ms_per_task_cold_vs_jobs_2": 1000 * (median["local:2 cold"] - median["jobs 2"]) / count,
        "local_cluster_start_s": started,
        "local_cluster_stop_s": stopped,
        "identical_to_jobs_1": identical,
    }
    bench_gl.save_results(arguments.json, result)
    print(f"{count} scenes: per scene {', '.join(f'{k} {v:.2f} ms' for k, v in result['ms_per_scene'].items())}")
    print(f"overhead per task of local:2 against jobs 2: warm {result['overhead_ms_per_task_warm_vs_jobs_2']:+.2f} ms, "
          f"warm one scene a task {result['overhead_ms_per_task_warm_unbatched_vs_jobs_2']:+.2f} ms, "
          f"cold {result['overhead_ms_per_task_cold_vs_jobs_2']:+.2f} ms (LocalCluster start {started:.2f} s, "
          f"stop {stopped:.2f} s); bytes identical to jobs 1: {all(identical.values())}")
    print(f"-> {arguments.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
