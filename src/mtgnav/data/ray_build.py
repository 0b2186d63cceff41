"""The dataset build on a Ray cluster: one task per world (or area), the driver keeps the rest.

``build_dataset(..., executor="ray")`` hands each world's job to ``run_on_ray``. A task does
exactly what a local worker process does (``builder._build_one``: resume check, simulation,
atomic checksummed shard under ``out/worlds``) and returns the shard's manifest entry; the
driver sorts the entries and writes the manifest, so the dataset and its id are the local
build's. Maps are loaded once by the driver and shipped to the tasks through Ray's object
store: a node needs the package (the driver's version) and ``out`` on a filesystem that every
node mounts at the same path, not the map files. Ray is an optional extra
(``pip install 'mtgnav[ray]'``) and imported only here.
"""

from __future__ import annotations

import logging
import socket
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import mtgnav
from mtgnav.config import ConfigError
from mtgnav.data.format import DatasetError
from mtgnav.errors import MtgnavError
from mtgnav.world.grid import SemanticMap

log = logging.getLogger(__name__)

INSTALL_HINT = "pip install 'mtgnav[ray]'"


def import_ray():
    """The ``ray`` module, or a ConfigError saying how to install it."""
    try:
        import ray
    except ImportError as e:
        raise ConfigError(
            f"--executor ray needs Ray, which is not installed ({e}); {INSTALL_HINT} "
            "(or drop --executor ray for the local process pool)"
        ) from e
    return ray


def _ray_world(
    job: tuple[Any, dict[str, Any], str, str], full_map: SemanticMap | None, version: str
) -> dict[str, Any]:
    """Body of one Ray task: build (or keep) one world's shard; its entry and the node's name."""
    from mtgnav.data.builder import _build_one, _worker_init

    node = socket.gethostname()
    if mtgnav.__version__ != version:
        raise DatasetError(
            f"Ray node {node} runs mtgnav {mtgnav.__version__}, the driver {version}: install "
            "the driver's version on every node (nothing was built there)"
        )
    _worker_init()
    return {"entry": _build_one(job, full_map), "node": node}


def _shipped_maps(ray, specs: list[Any]) -> dict[tuple[str, tuple], Any]:
    """One object-store reference per map file the specs crop from, loaded here by the driver
    (a bare copy: the map's cache of derived arrays stays behind)."""
    from mtgnav.world.io import load_map

    refs = {}
    for spec in specs:
        key = (spec.map_path, spec.map_kwargs)
        if spec.map_path is None or key in refs:
            continue
        m = load_map(spec.map_path, **dict(spec.map_kwargs))
        refs[key] = ray.put(SemanticMap(m.classes, m.resolution, m.origin, m.name))
    return refs


def _unreachable_message(address: str) -> str:
    where = f"--address {address}" if address else "Ray"
    return (
        f"{where}: cannot reach a Ray cluster; start one with `ray start --head` on the head "
        "node and `ray start --address HEAD:6379` on the others, then pass --address HEAD:6379 "
        "(or 'auto' on a cluster node)"
    )


def _probe(address: str, timeout: float = 5.0) -> None:
    """Fail in seconds, not minutes of Ray's retries, when a HOST:PORT address has no listener
    (other forms, 'auto', 'local', 'ray://...', are left to Ray)."""
    host, sep, port = address.rpartition(":")
    if not sep or not host or "/" in address or not port.isdigit():
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as e:
        raise DatasetError(f"{_unreachable_message(address)} ({e.strerror or e})") from e


def _connect(ray, address: str | None, workers: int | None) -> bool:
    """Join the cluster at ``address`` (None: ``RAY_ADDRESS`` or a new local instance of
    ``workers`` CPUs); True when this call started Ray (and must shut it down)."""
    if address:
        _probe(address)
    if ray.is_initialized():
        return False
    kwargs: dict[str, Any] = {"logging_level": logging.WARNING, "include_dashboard": False}
    if address is None and workers:
        kwargs["num_cpus"] = workers  # a new local instance: --workers sets its size
    try:
        ray.init(address=address, **kwargs)
    except (ConnectionError, RuntimeError, ValueError) as e:
        raise DatasetError(f"{_unreachable_message(address or '')} ({e})") from e
    return True


def _task_error(ray, e: Exception) -> Exception:
    """The error to raise for a failed task: a user error as itself (one line, no remote
    traceback), a node without the package as a DatasetError; anything else unchanged."""
    cause = getattr(e, "cause", None)
    if isinstance(cause, MtgnavError):
        return cause
    if isinstance(cause, ImportError) or isinstance(e, ray.exceptions.RaySystemError):
        return DatasetError(
            f"a Ray task failed on its node ({cause or e}); install mtgnav "
            f"{mtgnav.__version__} (the driver's) on every node"
        )
    return e


def check_shard_visible(out: Path, result: dict[str, Any]) -> None:
    """A shard a task wrote must be where the driver's manifest will point (``out`` on a
    filesystem shared by all nodes); ``result`` is a task's {"entry", "node"}."""
    entry = result["entry"]
    path = out / entry["file"]
    size = path.stat().st_size if path.is_file() else None
    if size != entry["bytes"]:
        seen = "missing" if size is None else f"{size} bytes, not {entry['bytes']},"
        raise DatasetError(
            f"{path}: the shard of {entry['name']} was written on Ray node {result['node']} "
            f"but is {seen} here on {socket.gethostname()}: put --out on a filesystem every "
            "node mounts at the same path"
        )


def run_on_ray(
    jobs: list[tuple[Any, dict[str, Any], str, str]],
    address: str | None = None,
    workers: int | None = None,
) -> Iterator[dict[str, Any]]:
    """Build ``jobs`` (``builder._build_one``'s tuples) as Ray tasks of 1 CPU each; yields
    each world's manifest entry as it finishes, once its shard is seen here.

    ``workers``: at most that many tasks at once (default: as many as the cluster's CPUs);
    without ``address`` and outside a running Ray session it also sizes the local instance.
    A failed task cancels the others; finished shards stay for the rerun.
    """
    ray = import_ray()
    started = _connect(ray, address, workers)
    try:
        from mtgnav.data.builder import PORTABLE_NUMPY

        # Workers started with the builder's NumPy environment, as the local pool's are.
        env = {"env_vars": PORTABLE_NUMPY}
        task = ray.remote(num_cpus=1, runtime_env=env)(_ray_world)
        maps = _shipped_maps(ray, [job[0] for job in jobs])
        out = Path(jobs[0][2]) if jobs else Path(".")
        todo = list(reversed(jobs))
        running: list[Any] = []
        limit = workers or len(jobs)
        try:
            while todo or running:
                while todo and len(running) < limit:
                    job = todo.pop()
                    spec = job[0]
                    full_map = maps.get((spec.map_path, spec.map_kwargs))
                    running.append(task.remote(job, full_map, mtgnav.__version__))
                done, running = ray.wait(running, num_returns=1)
                result = ray.get(done[0])
                check_shard_visible(out, result)
                yield result["entry"]
        except ray.exceptions.RayError as e:
            raise _task_error(ray, e) from e
        finally:  # after an error (none are left otherwise): finished shards stay for the rerun
            for ref in running:
                ray.cancel(ref)
    finally:
        if started:
            ray.shutdown()
