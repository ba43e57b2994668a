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
import re
import socket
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


ADDRESS = re.compile(
    r"(?:(?P<scheme>tcp|tls)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(?P<port>[0-9]{1,5})"
)
"""A scheduler's address: [tcp:// or tls://]HOST:PORT, HOST a name, an IPv4 or a [IPv6]."""


def host_port(address: str) -> tuple[str, int]:
    """A scheduler's address → (host, port); SchedulerError if it is not [tcp://]HOST:PORT."""
    m = ADDRESS.fullmatch(address.strip())
    port = int(m["port"]) if m else 0
    if m is None or not 1 <= port <= 65535:
        raise SchedulerError(
            f"--scheduler must be the address of a Dask scheduler, such as tcp://HOST:8786, "
            f"not {address!r}"
        )
    return m["host"].strip("[]"), port


def _client(address: str) -> Any:
    """A Dask client of the scheduler at ``address``; MissingExtra without Dask, SchedulerError
    if the address is malformed or nothing answers at it (checked with a plain TCP connection
    first, so that no half-made Client is left behind)."""
    host, port = host_port(address)
    try:
        distributed: Any = importlib.import_module("distributed")
    except ImportError:
        raise MissingExtra(
            f"--scheduler runs the campaign on Dask, which is not installed: {EXTRA}"
        ) from None
    try:
        socket.create_connection((host, port), timeout=CONNECT_TIMEOUT).close()
    except OSError as err:
        reason = err.strerror or str(err) or type(err).__name__
        raise SchedulerError(f"cannot reach the Dask scheduler at {address}: {reason}") from None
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
                try:
                    summaries = future.result()
                except Exception as err:  # a worker died, or cannot run rulec's code
                    why = str(err).splitlines()[0] if str(err) else ""
                    raise SchedulerError(
                        f"a run failed on a Dask worker of {address}: "
                        f"{type(err).__name__}{': ' + why if why else ''}"
                    ) from None
                done.extend(summaries)
                if bar is not None:
                    bar.advance(len(summaries))
        except BaseException:
            client.cancel(futures)
            raise
        return threads, done
    finally:
        client.close()
