"""Golden sets on a Dask cluster: the executor behind ``--scheduler`` (see docs/golden.md, "On a cluster").

:func:`connect` returns a :class:`DaskExecutor`; :func:`softraster.golden.generate` and
:func:`softraster.golden.check` run their tasks on it instead of on their process pool
(:class:`softraster.golden.ProcessExecutor`). The tasks and what is done with their results are
the same on both (``golden.run_tasks``); only where a task runs differs, so the outputs and the
manifest are byte-identical to ``--jobs 1`` whatever the number of workers and the order in
which tasks finish (results are put back in task order; the manifest is sorted by name).

Workers need not share a file system with the client:

* **to a worker** goes each task's parameters. A :class:`~softraster.scene.Scene` in a task goes
  as its fields without the mesh (:class:`SceneFields`; the objects of a scene of several as
  :class:`ObjectFields`: model matrix, material, cull); each distinct mesh goes once per run, as
  its own Dask task named by the mesh's sha256 (:func:`build_mesh`): a built-in mesh as its
  :class:`~softraster.scene.MeshSpec` (the worker builds it and checks its sha256 against the
  client's), a mesh read from a file as its arrays (the worker needs no mesh file and no mesh
  path). A worker that dies is replaced and the mesh task recomputed from what the scheduler holds.
* **back to the client** comes what the task function returns: for ``generate`` the manifest
  entry and the encoded PNG and ``.npz`` bytes, which the client writes into the
  content-addressed folder before it writes the manifest, last, atomically; for ``check`` the
  fresh Framebuffer, which the client compares with the stored arrays it reads itself.

Faults: a worker that dies mid-task is replaced (its nanny restarts it) and the scheduler runs the
task again elsewhere, up to the scheduler's ``distributed.scheduler.allowed-failures`` (3 by
default); after that the run stops with a GoldenError and the manifest is untouched. A task that
raises a softraster error (bad input) returns it instead of raising, so it is not retried, and
the client raises that same error, as ``--jobs`` does; anything else a task raises is retried
:data:`RETRIES` times. A scheduler that cannot be reached within :data:`CONNECT_TIMEOUT_S` is a
GoldenError naming its address, raised before anything is written.

Dask is imported only here, and only when a scheduler is asked for: a softraster without the
``dask`` extra never imports it, and asking it for a scheduler is a GoldenError naming the extra.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import os
import threading
import time
import traceback
import uuid

from .errors import GoldenError, ParameterError, SoftrasterError
from .mesh import Mesh
from .scene import MeshSpec, Scene, load_scene_mesh, mesh_digest

#: The pip extra that installs Dask distributed.
EXTRA = "dask"
#: Seconds to wait for a scheduler to answer (short: a wrong address fails fast).
CONNECT_TIMEOUT_S = 5.0
#: Seconds to wait for the first worker of a scheduler that has none yet.
WORKER_TIMEOUT_S = 30.0
#: Dask retries of a task that raised something other than a softraster error (a worker that
#: dies is not an error of the task: the scheduler reschedules it, see the module docstring).
RETRIES = 2
#: The LocalCluster's scheduler, beside dashboard_address=None (no dashboard): its small HTTP
#: server (health checks) on a free port of 127.0.0.1 instead of 8787, which another cluster may hold.
LOCAL_SCHEDULER_OPTIONS = {"dashboard_address": "127.0.0.1:0"}
#: The LocalCluster's worker preload (Dask runs preload text as a module): Ctrl-C at a terminal
#: reaches the whole process group; the workers ignore it, as the --jobs pool's do, and the client
#: stops the cluster (exit status 130) instead of every worker printing a KeyboardInterrupt.
LOCAL_WORKER_PRELOAD = "import signal\nsignal.signal(signal.SIGINT, signal.SIG_IGN)  # the client handles Ctrl-C\n"
#: What ``--scheduler`` takes.
SCHEDULER_FORMS = ("tcp://HOST:PORT (a running Dask scheduler; HOST:PORT means the same), local (a LocalCluster "
                   "of one worker process per CPU for this run) or local:N (N worker processes)")

#: Batches in flight per worker thread: enough to keep every thread busy while results travel
#: back, few enough that a run of many scenes does not put a future per scene on the scheduler at
#: once (results are fetched and dropped as they finish; the next batch goes out then).
IN_FLIGHT_PER_THREAD = 4
#: Most scenes in one Dask task. Each task costs a few ms of scheduling (4 to 21 ms measured on
#: this VM), so small scenes go several to a task; batches stay small enough that every thread
#: still gets IN_FLIGHT_PER_THREAD of them (:func:`batch_size`).
MAX_BATCH = 16

_OK, _ERROR = "ok", "error"


def batch_size(tasks: int, threads: int) -> int:
    """Scenes per Dask task for ``tasks`` tasks on ``threads`` worker threads: 1 while there are
    fewer than ``4 * threads * IN_FLIGHT_PER_THREAD`` tasks, then growing so that each thread
    still gets at least 2 * IN_FLIGHT_PER_THREAD batches, up to MAX_BATCH."""
    return max(1, min(MAX_BATCH, tasks // (max(1, threads) * IN_FLIGHT_PER_THREAD * 2)))


def parse_scheduler(text) -> tuple[str, object]:
    """``("local", N)`` for ``local`` / ``local:N``, ``("address", "tcp://HOST:PORT")`` for an
    address (``HOST:PORT`` gets ``tcp://``); ParameterError("scheduler", ...) for anything else."""
    if not isinstance(text, str) or not text.strip():
        raise ParameterError("scheduler", SCHEDULER_FORMS, text)
    text = text.strip()
    if text == "local":
        return "local", os.cpu_count() or 1
    if text.startswith("local:"):
        count = text[len("local:"):]
        if not count.isdigit() or int(count) < 1:
            raise ParameterError("scheduler", "local:N with N a whole number >= 1", text)
        return "local", int(count)
    if "://" in text:
        scheme, _, rest = text.partition("://")
        if not (scheme.isidentifier() and rest):
            raise ParameterError("scheduler", SCHEDULER_FORMS, text)
        if scheme in ("tcp", "tls"):  # host:port, checked here: distributed's own parse fails half-way into a Client
            host, separator, port = rest.rpartition(":")
            if not (separator and host.strip("[]") and port.isdigit() and 0 < int(port) < 65536):
                raise ParameterError("scheduler", f"{scheme}://HOST:PORT with a port from 1 to 65535", text)
        return "address", text
    host, separator, port = text.rpartition(":")
    if separator and host and port.isdigit() and 0 < int(port) < 65536:
        return "address", f"tcp://{text}"
    raise ParameterError("scheduler", SCHEDULER_FORMS, text)


def _distributed(scheduler: str):
    """The ``distributed`` module, or a GoldenError naming the extra that installs it."""
    try:
        import distributed
    except ImportError as error:
        raise GoldenError(f"scheduler {scheduler}: Dask distributed is not installed ({error}); install "
                          f"softraster's '{EXTRA}' extra: pip install 'softraster[{EXTRA}]'") from None
    return distributed


def connect(scheduler: str, timeout: float | None = None) -> "DaskExecutor":
    """A :class:`DaskExecutor` on ``scheduler`` (see :func:`parse_scheduler`): ``local`` / ``local:N``
    starts a LocalCluster (N processes of one thread, on 127.0.0.1, no dashboard, its logging silenced)
    that lives as long as the executor; an address connects to a running scheduler within
    ``timeout`` seconds (default :data:`CONNECT_TIMEOUT_S`) and waits up to :data:`WORKER_TIMEOUT_S`
    for a worker. GoldenError naming the address when it cannot be reached. Use it as a context
    manager (or call ``close()``)."""
    kind, value = parse_scheduler(scheduler)
    distributed = _distributed(scheduler)
    timeout = CONNECT_TIMEOUT_S if timeout is None else timeout
    if kind == "local":
        try:
            cluster = distributed.LocalCluster(n_workers=value, threads_per_worker=1, processes=True,
                                               host="127.0.0.1", dashboard_address=None,
                                               worker_dashboard_address=None, silence_logs=logging.CRITICAL,
                                               scheduler_kwargs=LOCAL_SCHEDULER_OPTIONS,
                                               preload=[LOCAL_WORKER_PRELOAD])
        except (OSError, RuntimeError, TimeoutError) as error:
            raise GoldenError(f"scheduler {scheduler}: the LocalCluster of {value} worker process(es) did not "
                              f"start ({type(error).__name__}: {error})") from None
        try:
            client = distributed.Client(cluster, set_as_default=False)
        except BaseException:
            cluster.close()
            raise
        return DaskExecutor(client, scheduler, cluster)
    try:
        client = distributed.Client(value, timeout=timeout, set_as_default=False)
    except (OSError, ValueError, TimeoutError) as error:
        raise GoldenError(f"the Dask scheduler at {value} cannot be reached ({error}); start one there with "
                          f"'dask scheduler', or use --scheduler local:N / --jobs N on this machine") from None
    try:
        client.wait_for_workers(1, timeout=WORKER_TIMEOUT_S)
    except (OSError, TimeoutError):
        client.close()
        raise GoldenError(f"the Dask scheduler at {value} has no workers (waited {WORKER_TIMEOUT_S:g} s); start "
                          f"them with 'dask worker {value} --nthreads 1'") from None
    except BaseException:
        client.close()
        raise
    return DaskExecutor(client, scheduler, None)


# --- what travels to a worker ------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class SceneFields:
    """A Scene on its way to a worker: every field but the mesh (``fields``; a scene of several
    objects has its ``objects`` as :class:`ObjectFields`), and the index of its mesh in the task's
    list of meshes (``mesh``)."""

    fields: dict
    mesh: int


@dataclasses.dataclass(frozen=True)
class ObjectFields:
    """One object of a scene of several (softraster.Object) on its way: its class, every field but
    the mesh, and the index of its mesh in the task's list of meshes."""

    kind: type
    fields: dict
    mesh: int


def scene_fields(scene: Scene) -> dict:
    """Every field of ``scene`` but ``mesh``: parameters, no arrays (``Scene(mesh=m, **fields)``
    rebuilds it)."""
    return {f.name: getattr(scene, f.name) for f in dataclasses.fields(scene) if f.name != "mesh"}


def mesh_source(mesh: Mesh, spec: MeshSpec | None):
    """What a worker needs to have ``mesh``: its MeshSpec when it is a built-in mesh (the worker
    builds it), the Mesh itself when it was read from a file (a worker need not have the file)."""
    if isinstance(spec, MeshSpec) and spec.builtin is not None and spec.file is None:
        return spec
    return mesh


def build_mesh(source, digest: str):
    """On a worker: the Mesh of ``source`` (:func:`mesh_source`), checked against the client's
    sha256 ``digest``; a SoftrasterError is returned, not raised (it is not retried)."""
    try:
        if isinstance(source, MeshSpec):
            mesh, _ = load_scene_mesh(source, None)
        elif isinstance(source, Mesh):
            mesh = source
        else:
            raise ParameterError("mesh source", "a MeshSpec or a Mesh", type(source).__name__)
        found = mesh_digest(mesh)
        if found != digest:
            where = source.describe() if isinstance(source, MeshSpec) else "a mesh sent by the client"
            raise GoldenError(f"mesh {where}: this worker makes a different mesh (sha256 {found[:12]}..., the "
                              f"client's {digest[:12]}...): does it run another softraster version than the client?")
        return mesh
    except SoftrasterError as error:
        return error


#: One task at a time per worker process: a render records its SoftrasterWarnings with
#: warnings.catch_warnings, which is process-wide; a worker with several threads would mix them.
_TASK_LOCK = threading.Lock()


def run_task(function, task, meshes: list):
    """On a worker: ``function(task)`` with the task's SceneFields rebuilt into Scenes from
    ``meshes`` (what :func:`build_mesh` gave), one task at a time per process. Returns
    ``("ok", result)``, or ``("error", error)`` for a softraster error (bad input: not retried)."""
    try:
        if isinstance(task, dict):
            task = dict(task)
            for key, value in task.items():
                if isinstance(value, SceneFields):
                    failed = [mesh for mesh in meshes if isinstance(mesh, SoftrasterError)]
                    if failed:
                        return _ERROR, failed[0]
                    fields = dict(value.fields)
                    if fields.get("objects") is not None:
                        fields["objects"] = tuple(item.kind(mesh=meshes[item.mesh], **item.fields)
                                                  for item in fields["objects"])
                    task[key] = Scene(mesh=meshes[value.mesh], **fields)
        with _TASK_LOCK:
            return _OK, function(task)
    except SoftrasterError as error:
        return _ERROR, error
    except Exception as error:  # not bad input: Dask retries it, then the client raises it
        trace = "".join(traceback.format_exception(error, limit=-6))
        failure = RuntimeError(f"{type(error).__name__} in a golden task on a Dask worker: {error}\n{trace}")
    raise failure  # outside the handler: without the original (a deep traceback may not pickle)


def run_batch(function, batch: list, meshes: list) -> list:
    """On a worker: :func:`run_task` for each ``(task, positions)`` of ``batch``, the task's meshes
    being ``meshes[p]`` for p in positions (the batch's meshes, each sent once). Returns the
    outcomes in order; a softraster error is one task's outcome, anything else raised fails (and
    retries) the whole batch."""
    return [run_task(function, task, [meshes[p] for p in positions]) for task, positions in batch]


def outbound(task, meshes: dict, sources: list, digests: dict):
    """The task as it is sent, and the indices (into ``sources``) of the meshes it needs: each
    Scene value of a dict task becomes SceneFields (its objects ObjectFields) whose ``mesh``
    indexes that list. ``meshes`` maps a mesh's sha256 to its index in ``sources`` (the
    :func:`mesh_source` and sha256 of each distinct mesh, extended here); ``digests`` caches
    sha256 by id(Mesh)."""
    if not isinstance(task, dict):
        return task, []
    sent, needed = dict(task), []

    def need(mesh: Mesh, spec) -> int:
        digest = digests.get(id(mesh))
        if digest is None:
            digest = digests[id(mesh)] = mesh_digest(mesh)
        if digest not in meshes:
            meshes[digest] = len(sources)
            sources.append((mesh_source(mesh, spec), digest))
        if meshes[digest] not in needed:
            needed.append(meshes[digest])
        return needed.index(meshes[digest])

    for key, value in task.items():
        if isinstance(value, Scene):
            fields = scene_fields(value)
            if value.objects is not None:
                specs = value.object_specs or [None] * len(value.objects)
                fields["objects"] = tuple(
                    ObjectFields(type(item), {f.name: getattr(item, f.name) for f in dataclasses.fields(item)
                                              if f.name != "mesh"},
                                 need(item.mesh, spec.get("mesh") if isinstance(spec, dict) else None))
                    for item, spec in zip(value.objects, specs))
            sent[key] = SceneFields(fields, need(value.mesh, value.mesh_spec))
    return sent, needed


# --- the executor ------------------------------------------------------------------------------


class DaskExecutor:
    """Runs golden tasks on a Dask cluster (made by :func:`connect`). ``shares_files`` is False:
    golden.check then reads the folder itself and sends the workers the stored arrays to compare."""

    shares_files = False

    def __init__(self, client, scheduler: str, cluster=None):
        self.client = client
        self.scheduler = scheduler
        self.cluster = cluster
        self._distributed = _distributed(scheduler)

    @property
    def workers(self) -> int:
        """Workers connected to the scheduler now."""
        return len(self.client.nthreads())

    def describe(self) -> dict:
        """{executor, scheduler (as given), address (the scheduler's), workers, threads} now."""
        threads = self.client.nthreads()
        return {"executor": "dask", "scheduler": self.scheduler, "address": self.client.scheduler.address,
                "workers": len(threads), "threads": int(sum(threads.values()))}

    def __enter__(self) -> "DaskExecutor":
        return self

    def __exit__(self, *exception) -> None:
        self.close()

    def close(self) -> None:
        """Disconnect; stop the LocalCluster of ``local`` / ``local:N``."""
        with contextlib.suppress(OSError, TimeoutError, RuntimeError):
            self.client.close()
        if self.cluster is not None:
            with contextlib.suppress(OSError, TimeoutError, RuntimeError):
                self.cluster.close()

    def map(self, function, tasks: list, labels=None):
        """Yield ``(index, function(tasks[index]))`` as the tasks finish on the workers (any order).
        A task's softraster error is raised here as it is; a task whose workers died more often than
        the scheduler allows, or a run the scheduler cancelled, is a GoldenError. Stopping early
        (an error, Ctrl-C, the caller closing the generator) cancels what is left.

        The tasks go in batches of :func:`batch_size` (one Dask task each, :func:`run_batch`), at
        most IN_FLIGHT_PER_THREAD batches per worker thread at once: the next batch is submitted
        as one finishes, so the scheduler never holds a future per scene of a large run."""
        distributed = self._distributed
        labels = labels or [str(i) for i in range(len(tasks))]
        token = uuid.uuid4().hex[:12]
        meshes, sources, digests, sent = {}, [], {}, []
        for task in tasks:
            sent.append(outbound(task, meshes, sources, digests))
        mesh_futures = [self.client.submit(build_mesh, source, digest, key=f"softraster-mesh-{digest[:16]}-{token}",
                                           pure=False, retries=RETRIES)
                        for source, digest in sources]
        threads = max(1, int(sum(self.client.nthreads().values())))
        size = batch_size(len(sent), threads)
        batches = [list(range(start, min(start + size, len(sent)))) for start in range(0, len(sent), size)]
        pending, queued = {}, iter(enumerate(batches))

        def submit_next():
            number, indices = next(queued, (None, None))
            if indices is None:
                return None
            union = sorted({i for index in indices for i in sent[index][1]})
            batch = [(sent[index][0], [union.index(i) for i in sent[index][1]]) for index in indices]
            future = self.client.submit(run_batch, function, batch, [mesh_futures[i] for i in union],
                                        key=f"softraster-golden-{token}-{number}", pure=False, retries=RETRIES)
            pending[future] = indices
            return future

        first = [future for future in (submit_next() for _ in range(IN_FLIGHT_PER_THREAD * threads)) if future]
        try:
            finished = distributed.as_completed(first, loop=self.client.loop, with_results=True,
                                                raise_errors=False)  # results fetched as they finish
            for future, outcomes in finished:
                indices = pending.pop(future)
                label = labels[indices[0]] if len(indices) == 1 else f"{labels[indices[0]]} (and {len(indices) - 1} more)"
                if future.status == "cancelled":
                    raise GoldenError(f"{label}: cancelled by the Dask scheduler at {self.scheduler} (did "
                                      f"it stop?); the golden folder's manifest was not changed")
                if future.status == "error":
                    error = future.exception()
                    if isinstance(error, distributed.KilledWorker):
                        raise GoldenError(f"{label}: its worker died on every try ({error}); the run on "
                                          f"{self.scheduler} stopped and the golden folder's manifest was not "
                                          f"changed")
                    raise error
                del future
                following = submit_next()                                  # keep the threads busy
                if following is not None:
                    finished.add(following)
                for index, (status, value) in zip(indices, outcomes):
                    if status == _ERROR:
                        raise value
                    yield index, value
        finally:
            if pending:
                with contextlib.suppress(Exception):
                    self.client.cancel(list(pending), force=True)
            with contextlib.suppress(Exception):
                self.client.cancel(mesh_futures, force=True)
            pending.clear()


def wait_until_ready(address: str, workers: int = 1, timeout: float = 30.0) -> None:
    """Block until the scheduler at ``address`` has ``workers`` workers (for scripts and tests that
    start ``dask scheduler`` / ``dask worker`` themselves); GoldenError after ``timeout`` s."""
    distributed = _distributed(address)
    deadline = time.monotonic() + timeout
    while True:
        try:
            with distributed.Client(address, timeout=min(CONNECT_TIMEOUT_S, timeout), set_as_default=False) as client:
                client.wait_for_workers(workers, timeout=max(deadline - time.monotonic(), 0.1))
                return
        except (OSError, TimeoutError) as error:
            if time.monotonic() >= deadline:
                raise GoldenError(f"the Dask scheduler at {address} has not got {workers} worker(s) after "
                                  f"{timeout:g} s ({error})") from None
            time.sleep(0.2)
