"""In-process experiment runs on a local process pool (``coop faults beacons``, ``coop faults maps``)."""

from __future__ import annotations

import signal
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any, TypeVar

from coop_actors.campaign.report import CampaignProgress, Finished

__all__ = ["run_pool"]

R = TypeVar("R", bound=Finished)


def _quiet() -> None:
    """Log warnings and worse only: the world logs each join at info, not wanted per run."""
    from coop_actors.logs import configure_logging

    configure_logging(json_lines=False, level=30)


def _worker_init() -> None:
    _quiet()
    # A terminal's Ctrl-C reaches the whole process group: only the parent should act on it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_pool(fn: Callable[..., R], calls: Sequence[tuple[Any, ...]], workers: int, prog: CampaignProgress) -> list[R]:
    """fn(*args) for each args of calls, on `workers` processes (1: in this one), in order; each result recorded."""
    results: list[R] = []
    if workers == 1:
        _quiet()
        for args in calls:
            results.append(fn(*args))
            prog.record(results[-1])
        return results
    with ProcessPoolExecutor(max_workers=workers, initializer=_worker_init) as pool:
        futures: list[Future[R]] = [pool.submit(fn, *args) for args in calls]
        try:
            for f in futures:
                results.append(f.result())
                prog.record(results[-1])
        except KeyboardInterrupt:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
    return results
