"""Which dask scheduler runs a map: the threaded one, or a dask.distributed cluster."""

from __future__ import annotations

import logging

from .errors import InputError


def is_distributed(scheduler) -> bool:
    """True for ``local:N`` (a LocalCluster of N worker processes) or a scheduler address."""
    return isinstance(scheduler, str) and (scheduler.startswith("local:") or "://" in scheduler
                                           or (":" in scheduler and scheduler.split(":")[-1].isdigit()))


def client_for(scheduler):
    """A dask.distributed ``(Client, cluster or None)`` for ``local:N`` or a scheduler address."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - distributed is a dependency
        raise InputError(f"dask.distributed is not installed ({exc})", layer="scheduler") from None
    if scheduler.startswith("local:"):
        n = int(scheduler.split(":", 1)[1])
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
        return Client(cluster), cluster
    try:
        return Client(scheduler, timeout="20s"), None
    except OSError as exc:
        raise InputError(f"cannot reach the dask scheduler ({exc})", path=scheduler, layer="scheduler") from None
