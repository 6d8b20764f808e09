"""Where the recordings of a batch run: this process, local processes, or a Ray cluster.

A recording runs in one process with one thread (the recordings are what runs in
parallel): every worker gets :func:`worker_env`. On one machine several workers are local
processes (started fresh, "spawn": nothing of this process's state is shared); Ray, an
optional extra (``pip install 'handlfd[cluster]'``) imported here only when it runs,
joins a cluster (``address``) or, asked for, starts a local one.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Literal, TypeVar

from handlfd.errors import HandlfdError
from handlfd.workflow.taught import Say, _quiet

Engine = Literal["auto", "inline", "processes", "ray"]
#: auto: local processes (this process for one worker; the cluster at ``address`` when
#: given); inline: this process; processes: local processes; ray: a local Ray, or the
#: cluster at ``address``.
ENGINES: tuple[Engine, ...] = ("auto", "inline", "processes", "ray")
#: What every worker's environment sets: one thread each.
ONE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
RAY_WHAT = "handlfd batch on Ray"

T = TypeVar("T")
R = TypeVar("R")


@dataclass(frozen=True)
class Pool:
    """The engine chosen, its workers, and the results ``(index of the item, result)`` as
    they come (in the order they are done)."""

    engine: str
    workers: int
    results: Iterator[tuple[int, Any]]


def run_all(
    fn: Callable[[T], R],
    items: Sequence[T],
    *,
    workers: int | None = None,
    address: str | None = None,
    engine: Engine = "auto",
    crashed: Callable[[T, BaseException], R] | None = None,
    say: Say = _quiet,
) -> Pool:
    """``fn`` of every item, ``workers`` at a time (default: this machine's CPUs, or the
    cluster's with ``address``), on ``engine``. ``fn`` is a module-level function (it is
    sent to the workers by name); ``crashed(item, exc)`` is the result of an item whose
    worker died (without it, the exception is raised)."""
    chosen = _engine(engine, workers, address, say)
    if not items:  # nothing to run: no engine started
        return Pool(chosen, 0, iter(()))
    n = max(1, min(workers or os.cpu_count() or 1, len(items)))
    if chosen == "ray":
        return _ray(fn, items, workers if address is not None else n, address, crashed)
    if chosen == "inline":
        return Pool("inline", 1, ((i, fn(item)) for i, item in enumerate(items)))
    return Pool("processes", n, _processes(fn, items, n, crashed))


def _engine(engine: Engine, workers: int | None, address: str | None, say: Say) -> str:
    """The engine ``engine`` means with these ``workers`` and ``address`` (one sentence
    when they do not go together, or Ray is asked for and missing); without Ray, several
    workers on ``auto`` say once how to get it (for a cluster)."""
    from handlfd.extras import missing, require

    if engine not in ENGINES:
        raise HandlfdError(f"unknown engine {engine!r}; use one of {', '.join(ENGINES)}.")
    check_workers(workers)
    if address is not None:
        if engine in ("inline", "processes"):
            raise HandlfdError(
                f"--address joins a Ray cluster; it does not go with --engine {engine}."
            )
        if missing("ray", "cluster", RAY_WHAT) is not None:
            raise HandlfdError(
                f"--address {address} joins a Ray cluster, and Ray is not installed: "
                "pip install 'handlfd[cluster]'."
            )
        return "ray"
    if engine == "ray":
        require("ray", "cluster", RAY_WHAT)
    if engine != "auto":
        return engine
    n = workers or os.cpu_count() or 1
    if n == 1:
        return "inline"
    # On one machine local processes, not a local Ray: starting and stopping one costs
    # 4-5 s of every batch and its daemons a share of the CPUs (benchmarks/bench_batch.py:
    # 16 recordings, 2 workers, medians of 3: 1.81x with processes, 1.24x on a fresh Ray).
    absent = missing("ray", "cluster", RAY_WHAT)
    if absent is not None:
        say(f"running on {n} local processes; {absent} (to join a cluster with --address).")
    return "processes"


def check_workers(workers: int | None) -> None:
    """One sentence for a number of workers under 1 (None: the default)."""
    if workers is not None and workers < 1:
        raise HandlfdError(f"--workers must be 1 or more; got {workers}.")


def worker_env() -> dict[str, str]:
    """What a worker's environment sets: one thread (:data:`ONE_THREAD`), and MuJoCo
    rendering offscreen (EGL, unless this process's environment chose otherwise)."""
    return {**ONE_THREAD, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def _set_worker_env(env: dict[str, str]) -> None:
    """A worker's environment, as it starts."""
    os.environ.update(env)


@contextmanager
def _worker_env(env: dict[str, str]) -> Iterator[None]:
    """This process's environment with ``env`` while workers are started (they read it
    before any library does: a thread count is fixed as the library loads)."""
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _processes(
    fn: Callable[[T], R],
    items: Sequence[T],
    n: int,
    crashed: Callable[[T, BaseException], R] | None,
) -> Iterator[tuple[int, R]]:
    """The items on ``n`` local processes, started fresh ("spawn")."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    env = worker_env()
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        n, mp_context=context, initializer=_set_worker_env, initargs=(env,)
    ) as pool:
        with _worker_env(env):  # the workers start as the items are submitted
            futures = {pool.submit(fn, item): i for i, item in enumerate(items)}
        for future in as_completed(futures):
            i = futures[future]
            try:
                yield i, future.result()
            except Exception as exc:  # the worker died (the pool is broken)
                if crashed is None:
                    raise
                yield i, crashed(items[i], exc)


def _ray(
    fn: Callable[[T], R],
    items: Sequence[T],
    workers: int | None,
    address: str | None,
    crashed: Callable[[T, BaseException], R] | None,
) -> Pool:
    """The items as Ray tasks of one CPU each, at most ``workers`` at a time: on a local
    Ray of ``workers`` CPUs (no more than the items), or on the cluster at ``address`` (its
    CPUs without ``workers``). Ray is started here unless it runs in this process already."""
    import logging

    from handlfd.extras import require

    ray = require("ray", "cluster", RAY_WHAT)
    started = not ray.is_initialized()
    if started and address is not None:
        _check_reachable(address)
    n_local = workers or os.cpu_count() or 1
    if started:
        # A local Ray's workers inherit the environment its raylet starts with; a cluster's
        # get it as their runtime environment (which costs a local Ray 1-1.5 s more: its
        # workers are started for that environment, not taken from the ones it starts).
        env = worker_env()
        local = address is None
        try:
            with _worker_env(env if local else {}):
                ray.init(
                    address=address or "local",  # a new local Ray, not one found running
                    num_cpus=n_local if local else None,
                    runtime_env=None if local else {"env_vars": env},
                    include_dashboard=False,
                    log_to_driver=False,
                    logging_level=logging.WARNING,
                )
        except Exception as exc:
            where = f"the Ray cluster at {address}" if address else "a local Ray"
            raise HandlfdError(f"could not start or join {where}: {exc}.") from None
    n = workers or (int(ray.cluster_resources().get("CPU", 1)) if address else n_local)
    return Pool("ray", n, _ray_results(ray, fn, items, n, crashed, started))


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """One sentence when nothing answers at a cluster's ``HOST:PORT`` (``ray://`` too;
    "auto" is Ray's to find): Ray itself would try for minutes."""
    import socket

    host, _, port = address.removeprefix("ray://").rpartition(":")
    if address == "auto" or not host or not port.isdigit():
        return
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise HandlfdError(
            f"no Ray cluster answers at --address {address} ({exc.strerror or exc}); start "
            "one there (ray start --head) or give its HOST:PORT."
        ) from None


def _ray_results(  # type: ignore[no-untyped-def]
    ray,
    fn: Callable[[T], R],
    items: Sequence[T],
    n: int,
    crashed: Callable[[T, BaseException], R] | None,
    started: bool,
) -> Iterator[tuple[int, R]]:
    """The results of the items' tasks as they are done, ``n`` in flight; Ray shut down at
    the end when it was started for them."""
    remote = ray.remote(num_cpus=1)(fn)
    waiting = list(enumerate(items))[::-1]
    running: dict[Any, int] = {}
    try:
        while waiting or running:
            while waiting and len(running) < n:
                i, item = waiting.pop()
                running[remote.remote(item)] = i
            (done,), _ = ray.wait(list(running), num_returns=1)
            i = running.pop(done)
            try:
                yield i, ray.get(done)
            except Exception as exc:  # the task's worker died
                if crashed is None:
                    raise
                yield i, crashed(items[i], exc)
    finally:
        if started:
            ray.shutdown()
