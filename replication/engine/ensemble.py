"""Run one function over the members of an ensemble, spread over every core or a Dask
cluster, with a progress bar; the results come back in member order.

Receding-horizon runs and open-loop optima are one Python loop per member (their inner
solves are compiled but single-run), so unlike :func:`~replication.engine.integrate.simulate`
they cannot spread a batch over numba's threads.  :func:`map_members` spreads the
members instead, over processes (``spawn``: numba's threads do not survive a fork) or,
with ``dask_address``, over the workers of a Dask scheduler through :func:`dask_map`,
the Dask map the sweeps use too (:mod:`replication.engine.sweep`).  Each member is a
pure function of its own arguments, so the results, and the bytes of any log written
from them, do not depend on the worker count, the order the members finish in, or
where they ran (``tests/test_ensemble.py``).
"""
from __future__ import annotations

import multiprocessing
import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Callable, Optional, Sequence

from . import validate as _validate


#: by default, processes are started only when each gets at least this many members: a
#: spawned worker is a fresh interpreter that imports numpy, numba and the package (about
#: 2 s of CPU); a quick ensemble of 2 members took 11.8 s in a pool and 0.4 s in process
MEMBERS_PER_PROCESS = 2


def workers_default() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


def map_members(fn: Callable, items: Sequence, *, workers: Optional[int] = None,
                dask_address: Optional[str] = None, progress: Optional[bool] = None,
                desc: str = "members") -> list:
    """``[fn(item) for item in items]``, computed in parallel.

    ``fn`` must be importable by name (a module-level function) and ``items``
    picklable.  ``workers``: processes (default: the usable cores, or this process alone
    when there are fewer than :data:`MEMBERS_PER_PROCESS` members per core; 1 runs in
    this process, without a pool); ``dask_address``: a Dask scheduler instead (needs the
    ``dask`` extra).  ``progress``: a tqdm bar (default: on a terminal).
    """
    items = list(items)
    if workers is None:
        workers = workers_default()
        if len(items) < MEMBERS_PER_PROCESS * workers:
            workers = 1
    else:
        workers = _validate.integer("workers", workers, low=1)
    from tqdm import tqdm
    out: list = [None] * len(items)
    with tqdm(total=len(items), unit="member", desc=desc,
              disable=(not sys.stderr.isatty()) if progress is None else not progress) as bar:
        if dask_address:
            for k, value in dask_map(fn, items, dask_address):
                out[k] = value
                bar.update(1)
        elif workers == 1 or len(items) <= 1:
            for k, item in enumerate(items):
                out[k] = fn(item)
                bar.update(1)
        else:
            ctx = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(min(workers, len(items)), mp_context=ctx) as pool:
                futures = {pool.submit(fn, item): k for k, item in enumerate(items)}
                for fut in as_completed(futures):
                    out[futures[fut]] = fut.result()
                    bar.update(1)
    return out


def _indexed(fn, k, item):
    return k, fn(item)


def dask_map(fn: Callable, items: Sequence, address: str, timeout: float = 30.0):
    """Yield ``(k, fn(items[k]))`` for every item, as the workers of the Dask scheduler
    at ``address`` finish them (in completion order: the caller places each by ``k``).
    Waits at most ``timeout`` seconds for a first worker.  The one Dask map of the
    engine: :func:`map_members` and the sweeps (:mod:`~replication.engine.sweep`) use it.
    An unreachable scheduler, one without workers, or a missing ``distributed`` is a
    ``ValueError`` that says which."""
    try:
        from distributed import Client, as_completed as dask_completed
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ValueError("--dask needs the optional dependency 'distributed' "
                         "(pip install 'replication[dask]')") from exc
    try:
        client = Client(address, timeout="5s", set_as_default=True)
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"dask scheduler at {address!r} is unreachable: {exc}") from None
    try:
        try:
            client.wait_for_workers(1, timeout=timeout)
        except (TimeoutError, OSError):
            raise ValueError(f"dask scheduler at {address!r} has no workers (waited "
                             f"{timeout:g} s); start one with: dask worker {address}") from None
        futures = [client.submit(_indexed, fn, k, item, pure=False)
                   for k, item in enumerate(items)]
        for fut in dask_completed(futures):
            yield fut.result()
    finally:
        client.close()
