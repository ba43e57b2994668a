"""``rulec keys``: a team's Ed25519 key pairs and roster, made or checked (docs/CLI.md, the files
in docs/NETWORK.md "Keys and rosters"; the work in :mod:`rulec.keyfiles`)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

EXIT_OK, EXIT_ERRORS, EXIT_USAGE = 0, 1, 2


def add_keys_parser(sub: Any) -> None:
    """The ``keys`` subcommand."""
    from rulec.cli import _format_option, _out_option

    p = sub.add_parser(
        "keys",
        help="make a team's signing keys and roster, or check a folder of them",
        description="Make an Ed25519 key pair for each robot of a team: the private keys "
        "DIR/ID.key (mode 0600) and the roster DIR/roster.toml of their public keys, for "
        "`rulec node --keys`. TEAM names the team and --robots its robots; a scenario file "
        "(.toml) gives its agents as the robots. DIR must be new or empty; a folder of keys "
        "is replaced with --force only. --check DIR checks a roster and the key files beside "
        "it. See docs/NETWORK.md.",
    )
    p.add_argument(
        "team", nargs="?", default=None, metavar="TEAM|SCENARIO",
        help="the team's name, or a scenario file (.toml) whose agents are the robots",
    )  # fmt: skip
    p.add_argument("--robots", default=None, metavar="ID,...", help="with TEAM: the robots' ids")
    p.add_argument(
        "--team", dest="team_name", default=None, metavar="NAME",
        help="with a scenario: the team's name (default: sim, as `rulec simulate --transport "
        "zenoh` runs it); with --check: the team the roster must be of",
    )  # fmt: skip
    _out_option(p, "the folder of keys to write (default: keys)")
    p.add_argument(
        "--force", action="store_true",
        help="replace the roster and keys of a folder of keys (the old keys stop working)",
    )  # fmt: skip
    p.add_argument(
        "--check", default=None, metavar="DIR",
        help="check the roster DIR/roster.toml and every key file beside it; write nothing",
    )  # fmt: skip
    _format_option(p, "one object for the team made or checked")
    p.set_defaults(run=cmd_keys)


def cmd_keys(args: argparse.Namespace) -> int:
    """``rulec keys``: exit 0 done, 1 a scenario, roster or key file with errors, 2 usage or
    a folder that may not be written."""
    from rulec.cli import _say

    def fail(message: str) -> int:
        _say(f"rulec keys: error: {message}", sys.stderr)
        if args.format == "json":
            _emit({"ok": False, "error": message, "findings": []})
        return EXIT_USAGE

    if args.check is not None:
        extra = [o for o, given in _making_options(args) if given]
        if args.team is not None or extra:
            what = ", ".join(["TEAM" if args.team is not None else "", *extra]).strip(", ")
            return fail(f"--check takes a folder and --team only, not {what}")
        return _check(args)
    if args.team is None:
        return fail("name the team (TEAM --robots ID,...), a scenario file, or --check DIR")
    if args.team.endswith(".toml"):
        if args.robots is not None:
            return fail("a scenario gives the robots: --robots goes with a team's name")
        got = _scenario_robots(args)
        if isinstance(got, int):
            return got
        team, ids = got
    else:
        if args.robots is None:
            return fail(f"--robots ID,... names the robots of team {args.team!r}")
        if args.team_name is not None:
            return fail("--team goes with a scenario; here TEAM is the team's name")
        team = args.team
        ids = [i.strip() for i in args.robots.split(",") if i.strip()]
    return _make(args, team, ids, fail)


def _making_options(args: argparse.Namespace) -> list[tuple[str, bool]]:
    return [
        ("--robots", args.robots is not None),
        ("-o/--out", args.out is not None),
        ("--force", bool(args.force)),
    ]


def _emit(payload: dict[str, Any]) -> None:
    from rulec.cli import _emit as emit

    emit(payload)


def _scenario_robots(args: argparse.Namespace) -> tuple[str, list[str]] | int:
    """The team and robot ids of ``rulec keys SCENARIO``, or the exit status of a failure."""
    from rulec.cli import _print_diagnostics, _unreadable
    from rulec.keyfiles import SCENARIO_TEAM
    from rulec.sim.scenario import ScenarioError, load_scenario

    if _unreadable(args.team):
        if args.format == "json":
            _emit({"scenario": args.team, "ok": False, "error": "cannot be read", "findings": []})
        return EXIT_USAGE
    try:
        scenario, _ = load_scenario(args.team)
    except ScenarioError as err:
        if args.format == "json":
            from rulec.cli import _findings

            _emit({"scenario": args.team, "ok": False, "findings": _findings(err)})
        else:
            _print_diagnostics(err.diagnostics, err.sources)
        return EXIT_ERRORS
    return args.team_name or SCENARIO_TEAM, list(scenario.names)


def _make(args: argparse.Namespace, team: str, ids: list[str], fail: Callable[[str], int]) -> int:
    from rulec.cli import _say
    from rulec.keyfiles import keys_folder_problem, write_team

    name = "keys" if args.out is None else args.out
    if not name.strip():
        return fail(f"the folder name {name!r} is empty; name a folder")
    out = Path(name)
    problem = keys_folder_problem(out, args.force)
    if problem:
        return fail(f"{out}: {problem}")
    try:
        roster, keys = write_team(out, team, ids, force=args.force)
    except ValueError as err:
        return fail(str(err))
    except OSError as err:
        return fail(f"{out}: {err.strerror or err}")
    if args.format == "json":
        _emit(
            {
                "team": team,
                "ok": True,
                "roster": str(roster),
                "robots": [{"id": r, "key": str(p)} for r, p in keys.items()],
            }
        )
        return EXIT_OK
    files = ", ".join(str(p) for p in keys.values())
    _say(f"wrote {roster} (team {team}, {len(ids)} robots) and the private keys {files}")
    _say(
        f"give every robot {roster.name} and its own ID.key, and nobody else a key "
        "(`rulec node --keys DIR`)"
    )
    return EXIT_OK


def _check(args: argparse.Namespace) -> int:
    from rulec.cli import _print_diagnostics, _say
    from rulec.diagnostics import sort_key
    from rulec.keyfiles import ROSTER, check_team

    folder = Path(args.check)
    why = None
    if not folder.is_dir():
        why = "is not a folder" if folder.exists() else "no such folder"
    elif not (folder / ROSTER).is_file():
        why = f"no {ROSTER} in this folder (`rulec keys` writes one)"
    if why is not None:
        _say(f"rulec keys: error: {folder}: {why}", sys.stderr)
        if args.format == "json":
            _emit({"folder": str(folder), "ok": False, "error": why, "findings": []})
        return EXIT_USAGE
    result = check_team(folder, args.team_name)
    ok = not result.problems
    if args.format == "json":
        _emit(
            {
                "folder": str(folder),
                "ok": ok,
                "team": result.team,
                "robots": list(result.robots),
                "keys": list(result.ok),
                "absent": list(result.absent),
                "findings": [d.to_json() for d in sorted(result.problems, key=sort_key)],
            }
        )
    else:
        _print_diagnostics(result.problems, result.sources)
        if result.team is None:
            _say(f"{folder / ROSTER}: FAILED")
        else:
            verdict = "ok" if ok else "FAILED"
            keys = ", ".join(result.ok) or "none"
            _say(
                f"{folder / ROSTER}: team {result.team}, {len(result.robots)} robots; "
                f"private keys that match: {keys}"
                + (f"; without a key here: {', '.join(result.absent)}" if result.absent else "")
                + f": {verdict}"
            )
    return EXIT_OK if ok else EXIT_ERRORS
