"""Golden sets on a Dask cluster (issue 15): ``--scheduler`` gives the bytes of ``--jobs 1``.

Everything runs on the loopback address (127.0.0.1): a LocalCluster of 2 worker processes (one
thread each, no dashboard), and a scheduler and a worker started as separate processes with the
venv's ``dask scheduler`` / ``dask worker`` commands on a free port. The worker gets a preload
module written by the tests (never part of softraster) that can make its process exit in the
middle of a render, once or every time, when a file of the test says so.
"""

from __future__ import annotations

import json
import logging
import os
import pathlib
import pickle
import signal
import socket
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import softraster as sr
from softraster import golden, golden_cluster
from softraster.cli import main

SIZE = (32, 24)


# --- scenes ------------------------------------------------------------------------------------

#: A mesh file of the tests' own (not a shared mesh): a quad and a triangle, and one triangle
#: with a NaN vertex, which the renderer drops with a SoftrasterWarning (kept in the manifest).
MESH_OBJ = """\
v -0.8 -0.6 0.1
v 0.8 -0.5 0.0
v 0.1 0.8 -0.2
v -0.5 0.7 0.3
v nan 0.0 0.0
f 1 2 3
f 1 3 4
f 2 5 3
"""


def scene_text(shading="phong", mesh='builtin = "icosphere"\nsubdivisions = 1', rotate_y=0.0, size=SIZE,
               extra="") -> str:
    return (f"size = [{size[0]}, {size[1]}]\nshading = \"{shading}\"\n[mesh]\n{mesh}\n"
            f"[model]\nrotate_deg = [10.0, {rotate_y}, 0.0]\n[camera]\neye = [0.0, 0.0, 3.5]\n{extra}")


def write_scenes(folder: pathlib.Path, turn: float = 0.0) -> pathlib.Path:
    """Seven goldens from six files: a larger scene first (it finishes after the small ones that
    follow it), built-in meshes in four shadings, a mesh file of the folder, a figure file of
    two panels (sharing one mesh), and a scene of two objects (a built-in plane and the mesh file)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "a_big.toml").write_text(scene_text(mesh='builtin = "icosphere"\nsubdivisions = 3', size=(160, 120),
                                                  rotate_y=turn))
    (folder / "ball.toml").write_text(scene_text(rotate_y=20.0 + turn))
    (folder / "ring.toml").write_text(scene_text("gouraud", 'builtin = "torus"\nmajor_segments = 12\nminor_segments = 6',
                                                 rotate_y=turn))
    (folder / "quad.obj").write_text(MESH_OBJ)
    (folder / "quad.toml").write_text(scene_text("flat", 'file = "quad.obj"', rotate_y=turn))
    (folder / "panels.toml").write_text(scene_text("depth", rotate_y=35.0 + turn) + textwrap.dedent("""\
        [figure]
        title = "two panels"
        panels = [{ label = "depth" }, { label = "normals", shading = "normals" }]
        """))
    (folder / "pair.toml").write_text(textwrap.dedent(f"""\
        size = [{SIZE[0]}, {SIZE[1]}]
        shading = "phong"
        [camera]
        eye = [0.0, 0.0, 3.5]
        [[object]]
        mesh = {{ builtin = "plane" }}
        model = {{ translate = [0.0, 0.0, -0.5], scale = 1.5 }}
        material = {{ diffuse = [0.9, 0.2, 0.1] }}
        [[object]]
        mesh = {{ file = "quad.obj" }}
        model = {{ rotate_deg = [0.0, {20.0 + turn}, 0.0] }}
        """))
    return folder


def folder_bytes(folder: pathlib.Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def run_cli(capsys, *args) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    return write_scenes(tmp_path_factory.mktemp("dask") / "scenes")


@pytest.fixture(scope="module")
def reference(scenes):
    """The goldens of ``--jobs 1``: what every cluster run must write, byte for byte."""
    out = scenes.parent / "reference"
    golden.generate([scenes], out)
    return folder_bytes(out)


def fresh_folder(scenes, name: str) -> pathlib.Path:
    """An output folder beside ``reference`` (the manifest's scene paths are relative to it)."""
    return scenes.parent / name


@pytest.fixture(scope="module")
def local_cluster():
    """One LocalCluster executor (2 processes, 1 thread each) shared by the tests that need one."""
    with golden_cluster.connect("local:2") as executor:
        yield executor


class Recorder:
    """A progress bar that records what it was told."""

    def __init__(self):
        self.total, self.steps = None, []

    def step(self, text=""):
        self.steps.append(text)


# --- a LocalCluster ----------------------------------------------------------------------------


def test_local_cluster_generate_then_check_gives_the_bytes_of_jobs_1(scenes, reference, capsys):
    out = fresh_folder(scenes, "local")
    code, stdout, stderr = run_cli(capsys, "golden", "generate", scenes, "--out", out, "--scheduler", "local:2", "--json")
    assert code == 0, stderr
    summary = json.loads(stdout)
    assert summary["scenes"] == 7 and len(summary["written"]) == 14 and summary["removed"] == []
    assert summary["run"]["executor"] == "dask" and summary["run"]["scheduler"] == "local:2"
    assert summary["run"]["workers"] == 2 and summary["run"]["seconds"] > 0
    written = folder_bytes(out)
    assert sorted(written) == sorted(reference)
    assert written == reference  # every PNG, npz and the manifest, byte for byte
    manifest = json.loads(written["manifest.json"])
    quad = next(e for e in manifest["scenes"] if e["name"] == "quad")
    assert any(w.startswith("mesh 'quad.obj': 1 triangle(s) with NaN or infinite vertices dropped")
               for w in quad["warnings"]), quad["warnings"]
    code, stdout, stderr = run_cli(capsys, "golden", "check", out, "--scheduler", "local:2", "--json")
    assert code == 0, stdout + stderr
    report = json.loads(stdout)
    assert report["passed"] and report["summary"] == {"scenes": 7, "passed": 7, "failed": 0}
    assert report["run"]["executor"] == "dask" and report["run"]["workers"] == 2


def test_batch_sizes():
    """One scene a task for small runs; several to a task once each thread has enough batches."""
    per = golden_cluster.IN_FLIGHT_PER_THREAD
    assert golden_cluster.batch_size(1, 2) == 1 and golden_cluster.batch_size(4 * 2 * per - 1, 2) == 1
    assert golden_cluster.batch_size(40 * 2 * per, 2) == min(20, golden_cluster.MAX_BATCH)
    assert golden_cluster.batch_size(10**6, 8) == golden_cluster.MAX_BATCH
    assert golden_cluster.batch_size(10, 0) == 1  # no thread reported yet: as one


def test_many_scenes_go_in_batches_with_a_bounded_number_in_flight(tmp_path, local_cluster, monkeypatch):
    """40 small scenes on 2 worker threads with at most 1 batch per thread in flight and 3 scenes
    a batch: the scheduler never holds more than 2 golden tasks at once (counted at every
    submit), 14 tasks carry the 40 scenes, and the folder is byte for byte that of --jobs 1."""
    folder = tmp_path / "many"
    folder.mkdir()
    for k in range(40):
        (folder / f"s{k:02d}.toml").write_text(scene_text("phong" if k % 2 else "depth", rotate_y=9.0 * k, size=(16, 12)))
    expected = tmp_path / "jobs1"
    golden.generate([folder], expected)
    monkeypatch.setattr(golden_cluster, "IN_FLIGHT_PER_THREAD", 1)
    monkeypatch.setattr(golden_cluster, "batch_size", lambda tasks, threads: 3)
    client = local_cluster.client
    submitted, in_flight = [], []
    real_submit = client.submit

    def counting_submit(function, *args, **kwargs):
        future = real_submit(function, *args, **kwargs)
        if function is golden_cluster.run_batch:
            submitted.append(future)
            in_flight.append(sum(not f.done() for f in submitted))
        return future

    monkeypatch.setattr(client, "submit", counting_submit)
    out = tmp_path / "cluster"
    golden.generate([folder], out, executor=local_cluster)
    assert len(submitted) == 14 and max(in_flight) <= 2
    assert folder_bytes(out) == folder_bytes(expected)


def test_a_cluster_check_finds_what_a_local_check_finds(scenes, local_cluster, tmp_path):
    """A check on the cluster reads the folder in this process and has the workers render and
    compare: a changed scene, changed stored files and a scene file gone fail there as with --jobs,
    with the same metrics."""
    copy = write_scenes(tmp_path / "scenes")
    out = tmp_path / "goldens"
    golden.generate([copy], out, executor=local_cluster)
    (copy / "ball.toml").write_text(scene_text(rotate_y=25.0))  # another render, and another sha256
    (copy / "ring.toml").unlink()
    manifest = json.loads((out / "manifest.json").read_text())
    quad = next(e for e in manifest["scenes"] if e["name"] == "quad")
    (out / quad["outputs"]["png"]["file"]).write_bytes(b"not the golden")
    panel = next(e for e in manifest["scenes"] if e["name"] == "panels#2")
    (out / panel["outputs"]["npz"]["file"]).write_bytes(b"not the golden either")
    local = golden.check(out)
    recorder = Recorder()
    cluster = golden.check(out, executor=local_cluster, progress=recorder)
    assert cluster.to_json() == local.to_json()
    failed = {scene["name"]: {f["kind"] for f in scene["failures"]} for scene in cluster.failed}
    assert failed["ball"] >= {"scene_changed", "parameters_changed", "tolerance"}
    assert failed["ring"] == {"scene_missing"} and failed["quad"] == {"output_changed"}
    assert failed["panels#2"] == {"output_changed"} and len(cluster.failed) == 4
    assert {s["name"]: s["metrics"] is not None for s in cluster.scenes} == {
        "a_big": True, "ball": True, "pair": True, "panels#1": True, "panels#2": False, "quad": True, "ring": False}
    assert recorder.total == 7 and sorted(recorder.steps) == sorted(e["name"] for e in manifest["scenes"])


def test_progress_advances_once_per_scene_as_futures_complete(scenes, reference, local_cluster):
    out = fresh_folder(scenes, "progress")
    recorder = Recorder()
    result = golden.generate([scenes], out, executor=local_cluster, progress=recorder)
    assert recorder.total == 7 and sorted(recorder.steps) == sorted(e["name"] for e in result.entries)
    assert folder_bytes(out) == reference


def test_a_softraster_error_in_a_task_is_raised_as_with_jobs(local_cluster):
    from softraster.conventions import validate_size

    tasks = [(8, 8), (0, 0), (4, 4)]
    with pytest.raises(sr.ParameterError) as with_jobs:
        golden.run_tasks(validate_size, tasks, jobs=2)
    with pytest.raises(sr.ParameterError) as on_cluster:
        golden.run_tasks(validate_size, tasks, executor=local_cluster)
    assert str(on_cluster.value) == str(with_jobs.value) and on_cluster.value.got == (0, 0)
    assert golden.run_tasks(validate_size, [(8, 8), (4, 4)], executor=local_cluster) == [(8, 8), (4, 4)]


def test_an_unexpected_exception_in_a_task_is_retried_then_raised(local_cluster):
    """Not bad input (a bug): retried, then raised here without its traceback of 1000 frames (which
    would not pickle): a RuntimeError naming the original."""
    def deep(n):
        return deep(n + 1)

    with pytest.raises(RuntimeError, match="RecursionError in a golden task on a Dask worker"):
        golden.run_tasks(deep, [0, 1], executor=local_cluster)


@pytest.mark.gl
def test_a_scene_that_fails_to_render_on_a_worker_is_the_one_line_error_of_jobs(tmp_path, local_cluster, capsys):
    """Nine lights pass the scene loader but not the GL backend (at most 8): the worker's
    ParameterError is the command's one-line error (status 2), as with --jobs 2; nothing written."""
    folder = tmp_path / "scenes"
    folder.mkdir()
    lights = "".join(f"[[light]]\nposition = [{k}.0, 5.0, 4.5]\n" for k in range(9))
    (folder / "lights.toml").write_text(scene_text() + lights)
    (folder / "ball.toml").write_text(scene_text())
    address = local_cluster.describe()["address"]
    outcomes = []
    for option in (("--jobs", "2"), ("--scheduler", address)):
        out = tmp_path / f"goldens{len(outcomes)}"
        outcomes.append(run_cli(capsys, "golden", "generate", folder, "--out", out, "--backend", "gl", *option,
                                "--no-progress"))
        assert not (out / "manifest.json").exists()
    assert outcomes[0] == outcomes[1]
    code, stdout, stderr = outcomes[1]
    assert code == 2 and stdout == ""
    assert stderr.startswith("softraster golden") and len(stderr.strip().splitlines()) == 1
    assert stderr.strip().endswith(": error: light: expected at most 8 lights on the GL backend, got 9")


# --- what travels to a worker ------------------------------------------------------------------


def arrays_in(value) -> list:
    if isinstance(value, np.ndarray):
        return [value]
    if isinstance(value, dict):
        return [a for item in value.values() for a in arrays_in(item)]
    if isinstance(value, (list, tuple)):
        return [a for item in value for a in arrays_in(item)]
    if isinstance(value, (golden_cluster.SceneFields, golden_cluster.ObjectFields)):
        return arrays_in(value.fields)
    return []


@pytest.mark.filterwarnings("ignore::softraster.errors.SoftrasterWarning")  # quad.obj's NaN vertex
def test_tasks_carry_parameters_and_each_mesh_goes_once(tmp_path):
    """A task's Scene travels as its fields (no arrays); a built-in mesh as its spec, a mesh file
    as its arrays, each distinct mesh once. A worker rebuilds the scene without the mesh file."""
    folder = write_scenes(tmp_path / "scenes")
    loaded = golden.load_scenes(golden.find_scene_files([folder]))
    tasks = [{"scene": scene, "backend": "numpy", "label": label} for _, _, scene, label in loaded]
    meshes, sources, digests = {}, [], {}
    sent = [golden_cluster.outbound(task, meshes, sources, digests) for task in tasks]
    # no arrays but the 4 x 4 model matrices of the two objects of 'pair'
    assert sorted(a.shape for task, _ in sent for a in arrays_in(task)) == [(4, 4), (4, 4)]
    kinds = sorted(type(source).__name__ for source, _ in sources)
    assert kinds == ["Mesh", "MeshSpec", "MeshSpec", "MeshSpec", "MeshSpec"]  # icosphere 3 and 1, torus, plane; quad.obj
    assert len({digest for _, digest in sources}) == 5
    pair = next(payload for (payload, _), task in zip(sent, tasks) if task["scene"].name == "pair")
    assert [type(item).__name__ for item in pair["scene"].fields["objects"]] == ["ObjectFields", "ObjectFields"]
    (folder / "quad.obj").unlink()  # the worker side needs no mesh file
    built = [golden_cluster.build_mesh(*pickle.loads(pickle.dumps(source))) for source in sources]
    for task, (payload, needed) in zip(tasks, sent):
        status, framebuffer = golden_cluster.run_task(lambda t: t["scene"].render(), pickle.loads(pickle.dumps(payload)),
                                                      [built[i] for i in needed])
        assert status == "ok"
        expected = task["scene"].render()
        for name, array in expected.arrays().items():
            np.testing.assert_array_equal(framebuffer.arrays()[name], array, err_msg=f"{task['scene'].name}: {name}")


def test_a_worker_that_builds_another_mesh_says_so():
    spec = sr.scene.MeshSpec(builtin="icosphere", parameters={"subdivisions": 1})
    error = golden_cluster.build_mesh(spec, "0" * 64)
    assert isinstance(error, sr.GoldenError) and "icosphere(subdivisions=1)" in str(error)
    assert "another softraster version" in str(error)
    status, value = golden_cluster.run_task(lambda t: t, {"scene": golden_cluster.SceneFields({}, 0)}, [error])
    assert status == "error" and value is error


# --- a scheduler and a worker of their own -----------------------------------------------------


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


PRELOAD = '''\
"""Test-only worker preload: makes this worker process exit in the middle of a golden render when
{arm} holds 'once' (the first render only, marked by {fired}) or 'always'."""
import os

import softraster.golden_generate as golden  # where generate's tasks look render_golden up

_render = getattr(golden.render_golden, "original", golden.render_golden)  # this file may be run twice


def render_golden(scene, backend="numpy"):
    mode = open({arm!r}).read().strip() if os.path.exists({arm!r}) else ""
    if mode == "always" or (mode == "once" and _first()):
        with open({deaths!r}, "a") as log:
            log.write(scene.name + "\\n")
        os._exit(13)
    return _render(scene, backend)


def _first():
    try:
        os.close(os.open({fired!r}, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        return True
    except FileExistsError:
        return False


render_golden.original = _render
golden.render_golden = render_golden
'''


class Switch:
    """The files of the preload: ``arm`` (what to do), ``fired`` (the one 'once' exit happened),
    ``deaths`` (one line per exit: the scene being rendered)."""

    def __init__(self, folder: pathlib.Path):
        self.arm, self.fired, self.deaths = folder / "arm", folder / "fired", folder / "deaths"
        self.preload = folder / "exit_preload.py"
        self.preload.write_text(PRELOAD.format(arm=str(self.arm), fired=str(self.fired), deaths=str(self.deaths)))

    def set(self, mode: str | None) -> None:
        for path in (self.arm, self.fired, self.deaths):
            path.unlink(missing_ok=True)
        if mode:
            self.arm.write_text(mode)

    def died_in(self) -> list[str]:
        return self.deaths.read_text().split() if self.deaths.exists() else []


def stop(process: subprocess.Popen) -> None:
    """End a process we started, and its children (its own session), by its id."""
    if process.poll() is None:
        try:
            os.killpg(process.pid, signal.SIGTERM)
            process.wait(10)
        except ProcessLookupError:
            pass
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(10)


@pytest.fixture(scope="module")
def external(tmp_path_factory):
    """A ``dask scheduler`` and a ``dask worker`` (nanny, 2 threads, the exit preload) on 127.0.0.1 and
    a free port, run from an empty folder; both stopped at the end, whatever happened."""
    folder = tmp_path_factory.mktemp("external")
    switch = Switch(folder)
    dask = os.path.join(os.path.dirname(sys.executable), "dask")
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    log = open(folder / "dask.log", "w")
    processes = []
    environment = dict(os.environ, DASK_DISTRIBUTED__LOGGING__DISTRIBUTED="error")
    environment.pop(sr.scene.MESH_PATH_VARIABLE, None)  # meshes travel with the tasks
    try:
        # --idle-timeout and --death-timeout: gone by themselves if this process dies before its finally
        for command in ([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard",
                         "--idle-timeout", "120"],
                        [dask, "worker", address, "--host", "127.0.0.1", "--nworkers", "1", "--nthreads", "2",
                         "--no-dashboard", "--death-timeout", "60", "--preload", str(switch.preload)]):
            processes.append(subprocess.Popen(command, cwd=folder, stdout=log, stderr=subprocess.STDOUT,
                                              env=environment, start_new_session=True))
        try:
            golden_cluster.wait_until_ready(address, workers=1, timeout=60)
        except sr.GoldenError as error:
            log.flush()
            pytest.fail(f"{error}\n{(folder / 'dask.log').read_text()[-3000:]}")
        yield address, switch
    finally:
        for process in reversed(processes):
            stop(process)
        log.close()


def test_an_external_scheduler_and_worker_give_the_bytes_of_jobs_1(scenes, reference, external, capsys):
    address, switch = external
    switch.set(None)
    out = fresh_folder(scenes, "external")
    code, stdout, stderr = run_cli(capsys, "golden", "generate", scenes, "--out", out, "--scheduler", address,
                                   "--no-progress")
    assert code == 0, stderr
    assert folder_bytes(out) == reference
    code, stdout, stderr = run_cli(capsys, "golden", "check", out, "--scheduler", address, "--json")
    assert code == 0, stdout + stderr
    report = json.loads(stdout)
    assert report["passed"] and report["run"] == {"executor": "dask", "scheduler": address, "address": address,
                                                  "workers": 1, "threads": 2, "seconds": report["run"]["seconds"],
                                                  "connect_seconds": report["run"]["connect_seconds"]}


def test_a_worker_that_dies_mid_run_is_replaced_and_its_task_retried(scenes, reference, external, capsys):
    address, switch = external
    switch.set("once")
    out = fresh_folder(scenes, "retried")
    code, stdout, stderr = run_cli(capsys, "golden", "generate", scenes, "--out", out, "--scheduler", address,
                                   "--no-progress")
    assert len(switch.died_in()) == 1, "the worker process did not exit in a render"
    assert code == 0, stderr
    assert folder_bytes(out) == reference
    assert golden.check(out).passed
    golden_cluster.wait_until_ready(address, workers=1, timeout=30)  # the nanny replaced it


def test_a_worker_that_dies_on_every_try_fails_cleanly(scenes, tmp_path):
    """The scheduler gives a task up after its workers died allowed-failures + 1 times (0 + 1 here):
    a GoldenError naming the scene; the previous golden set is intact and checks clean."""
    import dask

    switch = Switch(tmp_path)
    old = write_scenes(tmp_path / "old_scenes", turn=7.0)
    out = tmp_path / "goldens"
    golden.generate([old], out)
    before = folder_bytes(out)
    switch.set("always")
    from distributed import LocalCluster

    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                          silence_logs=logging.CRITICAL, preload=[str(switch.preload)],
                          scheduler_kwargs=golden_cluster.LOCAL_SCHEDULER_OPTIONS) as cluster:
            with pytest.raises(sr.GoldenError, match="its worker died on every try") as raised:
                golden.generate([scenes], out, scheduler=cluster.scheduler_address)
    assert switch.died_in() and "manifest was not changed" in str(raised.value)
    assert str(raised.value).split(":")[0] in {"a_big", "ball", "ring", "quad", "panels#1", "panels#2", "pair"}
    assert json.loads((out / "manifest.json").read_bytes()) == json.loads(before["manifest.json"])
    assert all((out / name).read_bytes() == data for name, data in before.items())
    assert golden.check(out).passed


def test_ctrl_c_on_a_local_cluster_exits_130_and_leaves_the_previous_set(scenes, tmp_path):
    """Ctrl-C (SIGINT to the process group, as a terminal sends it) after the first scene: status
    130, one line and no worker's traceback, the previous manifest intact and checking clean, and
    no process of the run left (the LocalCluster's workers stopped)."""
    out = tmp_path / "goldens"
    golden.generate([scenes], out)
    before = folder_bytes(out)
    many = tmp_path / "many"
    many.mkdir()
    for index in range(80):
        (many / f"s{index:02d}.toml").write_text(scene_text(mesh='builtin = "icosphere"\nsubdivisions = 3',
                                                            size=(128, 96), rotate_y=4.5 * index))
    command = [sys.executable, "-m", "softraster", "golden", "generate", str(many), "--out", str(out),
               "--scheduler", "local:2"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    try:
        first = process.stderr.readline()  # the progress bar's first line: a scene is done
        assert first.startswith("golden ["), first + process.stderr.read()
        os.killpg(process.pid, signal.SIGINT)
        _, stderr = process.communicate(timeout=60)
    finally:
        stop(process)
    assert process.returncode == 130, stderr
    lines = [line for line in stderr.splitlines() if not line.startswith("golden [")]
    assert len(lines) == 1 and lines[0].startswith("softraster golden") and lines[0].endswith(": interrupted"), stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    assert (out / "manifest.json").read_bytes() == before["manifest.json"]
    assert all((out / name).read_bytes() == data for name, data in before.items())
    assert golden.check(out).passed
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            os.killpg(process.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.2)
    else:
        pytest.fail("processes of the interrupted run are still alive")


# --- bad input ---------------------------------------------------------------------------------


def test_an_unreachable_scheduler_is_a_clear_error_and_writes_nothing(scenes, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(golden_cluster, "CONNECT_TIMEOUT_S", 1.0)
    address = f"tcp://127.0.0.1:{free_port()}"  # nothing listens there
    out = tmp_path / "new" / "goldens"
    code, stdout, stderr = run_cli(capsys, "golden", "generate", scenes, "--out", out, "--scheduler", address)
    assert code == 2 and stdout == ""
    assert f": error: the Dask scheduler at {address} cannot be reached" in stderr
    assert len(stderr.strip().splitlines()) == 1
    assert not (tmp_path / "new").exists()
    existing = tmp_path / "existing"
    golden.generate([scenes], existing)
    before = folder_bytes(existing)
    code, stdout, stderr = run_cli(capsys, "golden", "check", existing, "--scheduler", address.removeprefix("tcp://"))
    assert code == 2 and address in stderr and folder_bytes(existing) == before


def test_scheduler_addresses(scenes, tmp_path, capsys):
    parse = golden_cluster.parse_scheduler
    assert parse("local:3") == ("local", 3) and parse("local") == ("local", os.cpu_count() or 1)
    assert parse("tcp://10.0.0.1:8786") == ("address", "tcp://10.0.0.1:8786")
    assert parse("10.0.0.1:8786") == ("address", "tcp://10.0.0.1:8786")
    assert parse("tcp://[::1]:8786") == ("address", "tcp://[::1]:8786")
    for bad in ("", "local:0", "local:two", "nowhere", "tcp://", "://x:1", "tcp://:", "tcp://host:", "tcp://:8786",
                "tcp://host:99999", "tcp://host:0", "host:0", "host:70000"):  # checked before a Client is made
        with pytest.raises(sr.ParameterError, match="scheduler"):
            parse(bad)
    out = tmp_path / "goldens"
    code, stdout, stderr = run_cli(capsys, "golden", "generate", scenes, "--out", out, "--scheduler", "local:0")
    assert code == 2 and "scheduler: expected local:N with N a whole number >= 1, got 'local:0'" in stderr
    code, stdout, stderr = run_cli(capsys, "golden", "generate", scenes, "--out", out, "--scheduler", "local:2",
                                   "--jobs", "2")
    assert code == 2 and "jobs: expected 1 (the default) with a scheduler" in stderr
    assert not out.exists()


def test_without_the_dask_extra(scenes, tmp_path, monkeypatch):
    """A bare install never imports dask (--jobs runs without it), and asking it for a scheduler is
    an error naming the extra, before anything is written."""
    code = textwrap.dedent(f"""\
        import sys
        from softraster.cli import main
        assert main(["golden", "generate", {str(scenes)!r}, "--out", {str(tmp_path / "bare")!r}, "--jobs", "2",
                     "--no-progress"]) == 0
        loaded = sorted(name for name in sys.modules if name.split(".")[0] in ("dask", "distributed"))
        assert not loaded, loaded
        """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    monkeypatch.setitem(sys.modules, "distributed", None)  # what a failing import looks like
    out = tmp_path / "goldens"
    with pytest.raises(sr.GoldenError, match=r"install softraster's 'dask' extra: pip install 'softraster\[dask\]'"):
        golden.generate([scenes], out, scheduler="local:2")
    assert not out.exists()
