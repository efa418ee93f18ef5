"""Running independent tasks: in this process, on a local process pool, or on a Dask cluster.

Every study (``batch``, ``validate``) is a list of independent tasks whose seeds are fixed
before they are handed out, so the results do not depend on where they run. The process pool
is the default. ``scheduler`` is the address of a Dask distributed scheduler
(``tcp://host:8786``, or a ``distributed.LocalCluster``'s ``scheduler_address``); clusters on
Slurm, PBS or Kubernetes come from the usual Dask deployments (dask-jobqueue, dask-kubernetes),
which print such an address. Dask is optional: only the command line's studies import it, and
only when a scheduler is given; the extension never does.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any, TypeVar

from .errors import ErgoReachError

T = TypeVar("T")


#: A scheduler's address: ``[PROTOCOL://]HOST:PORT`` (HOST a name, an IPv4 or a bracketed IPv6
#: address, PROTOCOL one of Dask's network ones: tcp, tls, ws, wss, ucx, ucxx), as its schedulers
#: print it.
_ADDRESS = re.compile(
    r"^(?:(?:tcp|tls|ws|wss|ucx|ucxx)://)?(?:\[[0-9a-fA-F:.]+\]|[^\s:/\[\]]+):\d{1,5}$"
)


#: How long a client keeps trying to reach the scheduler before the study gives up (a Dask
#: duration: a cluster just submitted to a queue may take a while to come up).
CONNECT_TIMEOUT = "20s"


def _client(scheduler: str):
    if not _ADDRESS.match(scheduler):
        # checked here: a Client given such an address fails, and its clean-up then waits 40 s
        raise ErgoReachError(
            f"--scheduler {scheduler!r} is not a scheduler's address: give the one the cluster "
            "printed, PROTOCOL://HOST:PORT (e.g. tcp://10.0.0.5:8786)"
        )
    try:
        from distributed import Client
    except ImportError:
        raise ErgoReachError(
            f"--scheduler {scheduler}: Dask is not installed; install it with "
            "'pip install \"dask[distributed]\"', or leave --scheduler out to use local processes"
        ) from None
    try:
        return Client(scheduler, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ErgoReachError(
            f"--scheduler {scheduler}: cannot reach a Dask scheduler there ({exc}); give the "
            "address the cluster printed (tcp://HOST:PORT)"
        ) from None


def run_tasks(
    fn: Callable[[Any], T],
    tasks: Sequence[Any],
    *,
    jobs: int | None = None,
    scheduler: str | None = None,
) -> list[T]:
    """``[fn(t) for t in tasks]``, in order, on ``jobs`` local processes (default: the cores;
    1 runs here) or on the Dask cluster at ``scheduler``. ``fn`` must be a module-level
    function and the tasks picklable."""
    tasks = list(tasks)
    if scheduler:
        client = _client(scheduler)
        try:
            futures = client.map(fn, tasks, pure=False)
            return list(client.gather(futures))
        finally:
            client.close()
    n_jobs = jobs or os.cpu_count() or 1
    if n_jobs <= 1 or len(tasks) <= 1:
        return [fn(t) for t in tasks]
    with ProcessPoolExecutor(max_workers=n_jobs) as pool:
        return list(pool.map(fn, tasks, chunksize=max(1, len(tasks) // (4 * n_jobs))))
