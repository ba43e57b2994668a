"""The networked commands of `rulec`: ``rulec node`` (one robot's monitor as a process) and the
``--transport`` of ``rulec simulate``. Zenoh is imported only when one of them runs."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rulec.cli import _metres, _seconds

EXIT_OK, EXIT_ERRORS, EXIT_USAGE = 0, 1, 2
TRANSPORTS = ("in-process", "zenoh")
CLAIMS = ("signed", "unsigned")  # rulec.node.CLAIMS
MAX_LIARS = 1000


def _rounds(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number of rounds >= 0, got {text!r}")
    return value


def _liars(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= MAX_LIARS:
        raise argparse.ArgumentTypeError(
            f"expected a whole number of liars from 0 to {MAX_LIARS}, got {text!r}"
        )
    return value


def add_node_parser(sub: Any) -> None:
    """The ``node`` subcommand."""
    p = sub.add_parser(
        "node",
        help="run one robot's monitor as a process, its team's consensus over Zenoh",
        description="Run one robot's monitor: its observations each period (put on "
        "rulec/TEAM/observations/ID by a world or an autopilot bridge, or replayed from track "
        "files), the consensus with its neighbours over Zenoh (peer mode, no multicast "
        "scouting), its verdicts put on rulec/TEAM/verdicts/ID and logged as JSON lines. Stops "
        "at the end-of-run message, SIGINT or SIGTERM. See docs/NETWORK.md.",
    )
    p.add_argument("ruleset", metavar="RULESET", help="ruleset file (.rules)")
    p.add_argument("--id", required=True, metavar="ID", help="this robot's id")
    p.add_argument("--team", default="rulec", metavar="NAME", help="the team (default: rulec)")
    p.add_argument(
        "--listen", action="append", default=[], metavar="ENDPOINT",
        help="Zenoh locator to listen on, e.g. tcp/0.0.0.0:7447; repeatable",
    )  # fmt: skip
    p.add_argument(
        "--connect", action="append", default=[], metavar="ENDPOINT",
        help="Zenoh locator of a peer to connect to, e.g. tcp/10.0.0.2:7447; repeatable",
    )  # fmt: skip
    p.add_argument(
        "--zenoh-config", default=None, metavar="FILE",
        help="a Zenoh configuration file (JSON5) for what the options do not set (TLS, ...)",
    )  # fmt: skip
    p.add_argument(
        "--no-gossip", action="store_true",
        help="do not learn of peers through connected peers: every link is a --connect",
    )  # fmt: skip
    p.add_argument(
        "--tracks", action="append", default=[], metavar="FILE",
        help="replay this robot's measurements from track files (default: observations over "
        "Zenoh); repeatable",
    )  # fmt: skip
    p.add_argument(
        "--type", action="append", default=[], metavar="[ID=]TYPE",
        help="with --tracks: agent type of a vehicle, or of all the others; repeatable",
    )  # fmt: skip
    p.add_argument(
        "--sigma", type=_metres, default=0.0, metavar="METRES",
        help="with --tracks: standard deviation of a measured position (default 0)",
    )  # fmt: skip
    p.add_argument(
        "--comm-range", type=_metres, default=None, metavar="METRES",
        help="with --tracks: the robots heard are those closer than this (default: the "
        "largest sensor reach)",
    )  # fmt: skip
    p.add_argument(
        "--peers", default="", metavar="ID,...",
        help="with --tracks: wait until these robots are heard before the first period",
    )  # fmt: skip
    p.add_argument(
        "--round-timeout", type=_seconds, default=2.0, metavar="SECONDS",
        help="how long a consensus round waits for a neighbour (default 2)",
    )  # fmt: skip
    p.add_argument(
        "--max-rounds", type=_rounds, default=None, metavar="N",
        help="at most N consensus rounds a period (default: team size - 1)",
    )  # fmt: skip
    p.add_argument(
        "--keys", default=None, metavar="DIR",
        help="the team's roster and this robot's private key (DIR/roster.toml, DIR/ID.key, "
        "as `rulec keys` writes them): the consensus floods signed claims",
    )  # fmt: skip
    p.add_argument(
        "--f", dest="f", type=_liars, default=0, metavar="N",
        help="liars tolerated besides the target (default 0); N >= 1 needs --keys or "
        "--claims unsigned",
    )  # fmt: skip
    p.add_argument(
        "--claims", choices=CLAIMS, default=None,
        help="signed: claims signed with --keys (the default with --keys); unsigned: f+1 "
        "agreeing neighbours, no keys (default without --keys: the plain consensus)",
    )  # fmt: skip
    p.add_argument(
        "--session", default="", metavar="NAME",
        help="with --keys, required: a name unique to the run, shared by the team, signed "
        "into every claim (claims of another run with the same session and keys could be "
        "replayed)",
    )  # fmt: skip
    p.add_argument(
        "--simulated", action="store_true",
        help="accept the fault and liar plans a simulated world sends; never on a robot",
    )  # fmt: skip
    p.add_argument(
        "--start-timeout", type=_seconds, default=30.0, metavar="SECONDS",
        help="with --peers: how long to wait for them (default 30)",
    )  # fmt: skip
    p.add_argument(
        "--data-timeout", type=_seconds, default=None, metavar="SECONDS",
        help="stop with an error after this long without observations (default: wait)",
    )  # fmt: skip
    p.add_argument(
        "-o", "--out", "--log", dest="log", default=None, metavar="FILE",
        help="append the verdicts as JSON lines to FILE (default: standard output)",
    )  # fmt: skip
    p.set_defaults(run=cmd_node)


def _types(items: list[str]) -> tuple[dict[str, str], str | None]:
    types: dict[str, str] = {}
    default = None
    for item in (p.strip() for t in items for p in t.split(",")):
        vid, eq, name = item.rpartition("=")
        if not eq:
            default = item
        elif not vid or not name:
            raise ValueError(f"--type: expected ID=TYPE or TYPE, got {item!r}")
        else:
            types[vid] = name
    return types, default


def cmd_node(args: argparse.Namespace) -> int:
    """``rulec node``: exit 0 after a clean stop, 1 for a ruleset with errors, 2 for bad options
    or inputs."""
    from rulec.diagnostics import RulecError, render_all
    from rulec.runtime import heap

    heap.keep()  # one period's arrays reused by the next (rulec.runtime.heap)

    def fail(message: str) -> int:
        print(f"rulec node: error: {message}", file=sys.stderr)
        return EXIT_USAGE

    ruleset = Path(args.ruleset)
    if not ruleset.is_file():
        return fail(f"{args.ruleset}: no such ruleset file")
    for f in args.tracks:
        if not Path(f).is_file():
            return fail(f"--tracks {f}: no such file")
    if args.zenoh_config is not None and not Path(args.zenoh_config).is_file():
        return fail(f"--zenoh-config {args.zenoh_config}: no such file")
    if not args.tracks and (args.type or args.peers or args.comm_range is not None):
        return fail("--type, --comm-range and --peers go with --tracks")
    if args.keys is not None and not Path(args.keys).is_dir():
        return fail(f"--keys {args.keys}: no such folder")
    try:
        from rulec.node import NodeError, NodeOptions, Stopped, resolve_claims, run_node
        from rulec.replay import ReplayError
        from rulec.runtime.zenoh_transport import Endpoints, NetworkError, check_chunk
        from rulec.tracks import TrackError
        from rulec.tracks.measure import StateError

        check_chunk(args.id, "--id")
        check_chunk(args.team, "--team")
        claims = resolve_claims(args.keys, args.f, args.claims, args.session)
        types, default = _types(args.type)
        peers = tuple(p.strip() for p in args.peers.split(",") if p.strip())
        for peer in peers:
            check_chunk(peer, "--peers")
    except ImportError as err:
        return fail(f"{err}; rulec node needs Zenoh: pip install 'rulec[zenoh]'")
    except (ValueError, NodeError) as err:
        return fail(str(err))
    options = NodeOptions(
        ruleset=str(ruleset),
        robot=args.id,
        team=args.team,
        endpoints=Endpoints(
            tuple(args.listen), tuple(args.connect), args.zenoh_config, not args.no_gossip
        ),
        tracks=tuple(args.tracks),
        types=types,
        default_type=default,
        sigma=args.sigma,
        comm_range=args.comm_range,
        peers=peers,
        start_timeout=args.start_timeout,
        data_timeout=args.data_timeout,
        round_timeout=args.round_timeout,
        max_rounds=args.max_rounds,
        log=args.log,
        keys=args.keys,
        f=args.f,
        claims=claims,
        session=args.session,
        simulated=args.simulated,
    )
    try:
        reason = run_node(options)
    except Stopped as stop:
        print(f"rulec node {args.id}: stopped by {stop}", file=sys.stderr)
        return EXIT_OK
    except RulecError as err:
        print(render_all(err.diagnostics, err.sources), file=sys.stderr)
        return EXIT_ERRORS
    except (NetworkError, NodeError, ReplayError, TrackError, StateError, OSError) as err:
        return fail(str(err))
    print(f"rulec node {args.id}: {reason}", file=sys.stderr)
    return EXIT_OK


def add_transport_option(parser: argparse.ArgumentParser) -> None:
    """``--transport`` of ``rulec simulate``."""
    parser.add_argument(
        "--transport",
        choices=TRANSPORTS,
        default="in-process",
        help="in-process (default): the whole team in one batch; zenoh: one `rulec node` "
        "process per robot, the consensus over Zenoh on 127.0.0.1 (docs/NETWORK.md)",
    )


def simulate_runner(
    args: argparse.Namespace,
) -> tuple[Callable[..., tuple[str, list[str]]], tuple[type[BaseException], ...]]:
    """The function that runs a scenario file into a report folder, for ``--transport``, and
    the errors of a run that it raises (reported as a failed scenario)."""
    from rulec.sim.run import run_scenario

    if getattr(args, "transport", "in-process") != "zenoh":
        return run_scenario, ()
    from rulec.runtime.zenoh_transport import NetworkError
    from rulec.sim.networked import NetworkRunError, run_scenario_networked

    return run_scenario_networked, (NetworkRunError, NetworkError)
