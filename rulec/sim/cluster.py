"""Campaigns beyond one machine: a campaign's blocks of runs → the workers of a running Dask
scheduler → their RunSummaries.

    run_on_cluster(address, plan, blocks, bar) → (threads, summaries)

Every run draws its team, noise and culprit from ``numpy.random.default_rng([seed, i])`` alone,
so the summaries are those of a run on this machine, whatever the workers and the order they
finish in. The plan carries the ruleset's text: a worker whose file system does not hold the
same file compiles a copy (:func:`rulec.sim.campaign.ruleset_here`). Workers need the same
rulec (and numpy) as this machine. Dask is the optional extra ``rulec[dask]``; without it
:class:`MissingExtra` says how to install it.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from rulec.progress import Progress

if TYPE_CHECKING:
    from rulec.sim.campaign import Plan, RunSummary

EXTRA = "pip install 'rulec[dask]'"
CONNECT_TIMEOUT = 20.0  # seconds to reach the scheduler


class MissingExtra(RuntimeError):
    """Dask is not installed; the message names the extra."""


class SchedulerError(RuntimeError):
    """The scheduler cannot be reached, or has no workers; the message says which."""


def _client(address: str) -> Any:
    """A Dask client of the scheduler at ``address``; MissingExtra without Dask, SchedulerError
    if it does not answer."""
    try:
        distributed: Any = importlib.import_module("distributed")
    except ImportError:
        raise MissingExtra(
            f"--scheduler runs the campaign on Dask, which is not installed: {EXTRA}"
        ) from None
    try:
        return distributed.Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as err:
        raise SchedulerError(f"cannot reach the Dask scheduler at {address}: {err}") from None


def run_on_cluster(
    address: str, plan: Plan, blocks: Sequence[list[int]], bar: Progress | None = None
) -> tuple[int, list[RunSummary]]:
    """A scheduler's address, a campaign plan and its blocks of run indices → (the workers'
    threads when it started, the runs' summaries in completion order), one task per block."""
    from rulec.sim.campaign import _run_block

    client = _client(address)
    as_completed: Any = importlib.import_module("distributed").as_completed
    try:
        threads = sum(client.nthreads().values())
        if threads == 0:
            raise SchedulerError(f"the Dask scheduler at {address} has no workers")
        futures = [client.submit(_run_block, plan, block, pure=False) for block in blocks]
        done: list[RunSummary] = []
        try:
            for future in as_completed(futures, loop=client.loop):
                summaries = future.result()
                done.extend(summaries)
                if bar is not None:
                    bar.advance(len(summaries))
        except BaseException:
            client.cancel(futures)
            raise
        return threads, done
    finally:
        client.close()
