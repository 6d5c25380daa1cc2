"""Executors: who runs a plan's tasks.

* ``local`` -- every task in this process, in plan order (dependencies first).
* ``ray`` -- every task a Ray task (``pip install 'medoe[ray]'``), submitted in plan order with the results of
  the tasks it reads from as arguments, so Ray starts it when they are done, on any node with the CPUs and
  GPUs that ``executor.resources`` asks for that kind of task. ``executor.address`` (or ``RAY_ADDRESS``)
  names the cluster; with neither, Ray starts on this machine. A task whose worker dies (a killed process, a
  lost node) is run again up to ``executor.max_retries`` times by Ray and resumes from its population's last
  checkpoint; a task that raises is not retried, and its error is raised here.

Files: every task reads and writes the zoo and the results folder by the paths in the curriculum
(``zoo``, ``out_dir``), so on a cluster they must be on a file system every node mounts at the same path
(NFS, a cloud file store, ...). Paths are made absolute before the tasks leave this process. Zoo entries,
checkpoints and summaries are written to a temporary name and renamed, so a task never reads half a file;
a population's ``summary.json`` is written last, and a task whose outputs exist does nothing, so running a
command again after any failure redoes only what did not finish.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import socket
import time
from pathlib import Path

from ..core.config import ConfigError
from .config import ExecutorConfig
from .tasks import Context, Task


def run_local(tasks: list[Task], ctx: Context) -> dict[str, dict]:
    results = {}
    for task in tasks:
        results[task.key] = task.run(ctx)
    return results


def _absolute(task: Task) -> Task:
    changes = {f: str(Path(getattr(task, f)).resolve()) for f in ("out", "zoo") if hasattr(task, f)}
    return dataclasses.replace(task, **changes)


def _run_remote(task: Task, progress: str | None, *dep_results) -> dict:
    """A task on a Ray worker: note who runs it (``task.json`` in its folder, for whoever debugs a cluster
    run), then run it."""
    folder = getattr(task, "dir", None) or (Path(task.out) if hasattr(task, "out") else None)
    try:
        import ray
        attempt = ray.get_runtime_context().get_task_id()      # the same for every retry of the task
    except Exception:          # noqa: BLE001 - only for the record
        attempt = None
    if folder is not None:
        from ..core.io import write_json
        write_json(Path(folder) / "task.json", {"task": task.key, "host": socket.gethostname(), "pid": os.getpid(),
                                                "ray_task_id": attempt, "started": time.time()})
    from ..core.io import set_lock_owner
    set_lock_owner(f"ray-task:{attempt}" if attempt else None)   # a retry, on any node, takes over the locks
    return task.run(Context(progress=progress, log=print))


def _ray():
    try:
        import ray
    except ImportError:
        raise ConfigError("executor.kind: got 'ray' but Ray is not installed; pip install 'medoe[ray]', or "
                          "use executor.kind: local") from None
    return ray


@contextlib.contextmanager
def ray_session(cfg: ExecutorConfig):
    """Connected to Ray for the block: to ``cfg.address``, else ``RAY_ADDRESS``, else a Ray started on this
    machine; a session that was open already is used and left open."""
    ray = _ray()
    if ray.is_initialized():
        yield ray
        return
    ray.init(address=cfg.address or os.environ.get("RAY_ADDRESS") or None, configure_logging=False)
    try:
        yield ray
    finally:
        ray.shutdown()


def run_ray(tasks: list[Task], cfg: ExecutorConfig, ctx: Context) -> dict[str, dict]:
    with ray_session(cfg) as ray:
        remote = ray.remote(_run_remote)
        refs: dict[str, object] = {}
        keys_of = {}
        for task in tasks:
            task = _absolute(task)
            res = cfg.resources_of(task.kind) if task.kind != "merge" else None
            options = {"num_cpus": res.cpus if res else 0, "num_gpus": res.gpus if res else 0,
                       "max_retries": cfg.max_retries, "retry_exceptions": False,
                       "name": f"medoe:{task.key}"[:200]}
            refs[task.key] = remote.options(**options).remote(task, ctx.progress, *[refs[d] for d in task.deps])
            keys_of[refs[task.key]] = task.key
        ctx.log(f"ray: {len(tasks)} tasks submitted to {ray.get_runtime_context().gcs_address}")
        results, pending = {}, list(refs.values())
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            key = keys_of[done[0]]
            try:
                results[key] = ray.get(done[0])
            except ray.exceptions.RayTaskError as err:
                cause = err.as_instanceof_cause()
                raise cause from None
            ctx.log(f"ray: [{len(results)}/{len(tasks)}] {key} done")
        return {t.key: results[t.key] for t in tasks}


def execute(tasks: list[Task], cfg: ExecutorConfig, ctx: Context) -> dict[str, dict]:
    if cfg.kind == "ray":
        return run_ray(tasks, cfg, ctx)
    return run_local(tasks, ctx)


__all__ = ["execute", "ray_session", "run_local", "run_ray"]
