"""Where a sweep's jobs run: a local spawn process pool (``process``, the default) or a Ray cluster (``ray``).

A sweep is a list of independent, deterministic jobs (rollouts of ``autoop eval``, ``autoop experiments
table``, ``autoop study simulate``; episodes of ``autoop data collect``) mapped by one function, optionally
after a per-worker initializer that fills a cache (the dataset, the robots, the loaded checkpoints).
:func:`imap_unordered` runs them on the chosen :class:`Backend` and yields the results as they finish
(:func:`in_order` gives them back in the jobs' order, for what a sweep writes):

* ``process``: ``multiprocessing``'s spawn pool of ``workers`` processes, each running the initializer
  once (what the sweeps always did).
* ``ray``: one Ray task per job (``ray.remote``, one CPU each), scheduled by Ray over the cluster it is
  connected to: ``ray.init(address=...)`` with the backend's address or ``RAY_ADDRESS``, else a local Ray
  started for this process (and stopped when it exits). A worker process runs the initializer before its
  first job of a sweep and keeps the cache for the sweep's later jobs. With ``workers`` given, at most that
  many jobs are in flight.

Jobs are seeded by their own fields, so both backends return the same results; only wall-clock
measurements (milliseconds per tick, real-time factors) differ, as they do between two runs on one backend.
See docs/scaling.md.
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing as mp
import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from autoop.errors import AutoOpError

#: The backends, the default first.
BACKENDS: tuple[str, ...] = ("process", "ray")


@dataclass(frozen=True)
class Backend:
    """Where jobs run: ``kind`` is ``"process"`` or ``"ray"``; ``address`` (ray only) is the cluster to
    connect to (``auto``, ``HOST:PORT``, ``ray://HOST:PORT``), default ``RAY_ADDRESS`` or a local Ray."""

    kind: str = "process"
    address: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in BACKENDS:
            raise AutoOpError(f"unknown backend {self.kind!r}; choose one of: {', '.join(BACKENDS)}")
        if self.address is not None and self.kind != "ray":
            raise AutoOpError(f"a Ray address ({self.address!r}) needs the ray backend (--backend ray)")
        if self.address is not None and not self.address.strip():
            raise AutoOpError("the Ray address is empty")


PROCESS = Backend()


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``--backend`` and ``--ray-address`` for a sweep command (read back with :func:`from_args`)."""
    parser.add_argument("--backend", choices=BACKENDS, default="process",
                        help="where the jobs run: 'process' (a local process pool, default) or 'ray' (Ray tasks; "
                             "needs pip install 'autoop[ray]'; docs/scaling.md)")
    parser.add_argument("--ray-address", default=None, metavar="ADDRESS",
                        help="with --backend ray: the cluster to connect to (auto, HOST:PORT, ray://HOST:PORT; "
                             "default: $RAY_ADDRESS, else a local Ray started for this command)")


def from_args(args: argparse.Namespace) -> Backend:
    """The :class:`Backend` of parsed :func:`add_arguments` flags."""
    if args.ray_address is not None and args.backend != "ray":
        raise AutoOpError("--ray-address needs --backend ray")
    return check(Backend(args.backend, args.ray_address))


def check(backend: Backend | None) -> Backend:
    """``backend`` (default: the process pool), after checking that it can run here (Ray installed), so
    that a command fails before its first job rather than after hours of training."""
    backend = backend or PROCESS
    if backend.kind == "ray":
        import_ray()
    return backend


def imap_unordered(fn: Callable[[Any], Any], items: Sequence[Any], workers: int | None = None,
                   backend: Backend | None = None, initializer: Callable[..., None] | None = None,
                   initargs: tuple = ()) -> Iterator[Any]:
    """``fn(item)`` for every item, yielded as they finish (in no fixed order), on ``backend``.

    ``fn`` and ``initializer`` must be module-level functions (they are sent to other processes by name);
    ``initializer(*initargs)`` runs in each worker process before its first item. ``workers``: processes of
    the pool (None or 0: the available cores), or for Ray the most jobs in flight (None or 0: as many as the
    cluster's CPUs take). Closing the iterator early (an error, Ctrl-C) stops the remaining jobs.
    """
    backend = backend or PROCESS
    if not items:
        return iter(())
    if backend.kind == "ray":
        return _ray_imap(fn, items, workers, backend, initializer, initargs)
    return _process_imap(fn, items, workers, initializer, initargs)


def in_order(results: Iterable[Any], order: Sequence[Any], key: Callable[[Any], Any]) -> Iterator[Any]:
    """Results that finish in any order (:func:`imap_unordered`) given back in ``order`` (the jobs' keys, as
    planned), each as soon as every one before it is there: what a sweep writes then does not depend on
    which worker finished first. ``key(result)`` is the result's job key; a key outside ``order``, or a
    result missing when the stream ends, is an error (a lost job must not pass unnoticed)."""
    want = list(order)
    planned = set(want)
    if len(planned) != len(want):
        raise ValueError("in_order: the order holds a job key twice")
    held: dict[Any, Any] = {}
    nxt = 0
    for r in results:
        k = key(r)
        if k not in planned:
            raise ValueError(f"in_order: a result of job {k!r}, which is not in the order")
        held[k] = r
        while nxt < len(want) and want[nxt] in held:
            yield held.pop(want[nxt])
            nxt += 1
    if nxt < len(want):
        raise AutoOpError(f"{len(want) - nxt} job(s) gave no result, the first {want[nxt]!r}")


def _process_imap(fn: Callable[[Any], Any], items: Sequence[Any], workers: int | None,
                  initializer: Callable[..., None] | None, initargs: tuple) -> Iterator[Any]:
    n = max(1, min(workers or os.cpu_count() or 1, len(items)))
    pool = mp.get_context("spawn").Pool(n, initializer=initializer, initargs=initargs)
    try:
        yield from pool.imap_unordered(fn, items)
    finally:
        pool.terminate()
        pool.join()


def import_ray() -> Any:
    """The ``ray`` module, or an AutoOpError saying how to install it."""
    try:
        import ray
    except ImportError as e:
        raise AutoOpError("the ray backend needs Ray, which is not installed: pip install 'autoop[ray]' "
                          f"({e})") from None
    return ray


def ensure_ray(backend: Backend, workers: int | None = None) -> Any:
    """Connect to (or start) Ray unless this process already is; returns the ``ray`` module."""
    ray = import_ray()
    if ray.is_initialized():
        return ray
    address = backend.address or os.environ.get("RAY_ADDRESS") or None
    try:
        if address is not None:
            ray.init(address=address)
        else:
            ray.init(num_cpus=max(1, workers) if workers else None, include_dashboard=False)  # local, ours
    except (ConnectionError, ValueError, RuntimeError) as e:
        where = f"the Ray cluster at {address!r}" if address else "a local Ray"
        raise AutoOpError(f"could not start or connect to {where}: {e}") from e
    return ray


#: In a Ray worker process: the initializer (and its arguments) whose cache the process holds now.
_RAY_INIT: tuple | None = None


def _ray_call(fn: Callable[[Any], Any], initializer: Callable[..., None] | None, initargs: tuple, item: Any) -> Any:
    """One job in a Ray worker: (re)run the initializer when this process last ran another one, then ``fn``."""
    global _RAY_INIT  # noqa: PLW0603 - one per worker process, like the process pool's initializer
    if initializer is not None:
        key = (initializer.__module__, initializer.__qualname__, initargs)
        if key != _RAY_INIT:
            initializer(*initargs)
            _RAY_INIT = key
    return fn(item)


def _ray_imap(fn: Callable[[Any], Any], items: Sequence[Any], workers: int | None, backend: Backend,
              initializer: Callable[..., None] | None, initargs: tuple) -> Iterator[Any]:
    ray = ensure_ray(backend, workers)
    task = ray.remote(num_cpus=1)(_ray_call)
    limit = max(1, workers) if workers else len(items)
    todo = iter(items)
    pending: list[Any] = []

    def submit(k: int) -> None:
        for item in _take(todo, k):
            pending.append(task.remote(fn, initializer, initargs, item))

    try:
        submit(limit)
        while pending:
            done, rest = ray.wait(pending, num_returns=1)
            pending[:] = rest
            submit(1)
            yield ray.get(done[0])
    finally:
        for ref in pending:
            with contextlib.suppress(Exception):  # finished meanwhile or already gone: nothing to stop
                ray.cancel(ref)


def _take(it: Iterator[Any], k: int) -> Iterable[Any]:
    for _ in range(k):
        try:
            yield next(it)
        except StopIteration:
            return
