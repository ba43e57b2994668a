"""The `rulec` command: argument parsing only; every command calls the API.

Exit status, the same for every command (docs/CLI.md): 0 done and nothing failed; 1 an input has
errors (a ruleset, a scenario) or an outcome it states did not happen (a test, an expectation); 2
the command could not do its work (usage, a missing file, an output it may not write).
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from rulec import __version__
from rulec.diagnostics import Diagnostic, render_all

if TYPE_CHECKING:
    from rulec.sim.generate import Layout

EXIT_OK, EXIT_ERRORS, EXIT_USAGE = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="rulec",
        description="Compile, check and run cooperation rules for robot "
        "teams, and detect the robots that break them.",
    )
    p.add_argument("-V", "--version", action="version", version=f"rulec {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    c = sub.add_parser(
        "check",
        help="check rulesets: static errors and Z3 proofs",
        description="Check rulesets: static errors, consistency of the rules "
        "(Z3), dead rules, unreachable modes, chattering, properties.",
    )
    c.add_argument("files", nargs="+", metavar="FILE", help="ruleset files (.rules)")
    _format_option(c, "one JSON object per file")
    c.add_argument("--static-only", action="store_true", help="skip the Z3 checks")
    c.add_argument(
        "--timeout",
        type=_seconds,
        default=60.0,
        metavar="SECONDS",
        help="time limit of the Z3 checks of each file (default 60); what is not decided by then "
        "is reported as solver-unknown",
    )
    c.set_defaults(run=cmd_check)

    d = sub.add_parser(
        "dump",
        help="print the semantic model of a ruleset",
        description="Print the semantic model of a ruleset readably.",
    )
    d.add_argument("file", metavar="FILE")
    d.add_argument(
        "--stage",
        choices=("ast", "model"),
        default="model",
        help="which intermediate result to print",
    )
    d.set_defaults(run=cmd_dump)

    k = sub.add_parser("compile", help="compile a ruleset into a monitor package",
                       description="Compile a ruleset into a Python package (numpy and "
                       "rulec.runtime only): encoder, automaton, predictor, verifier.")  # fmt: skip
    k.add_argument("file", metavar="FILE", help="ruleset file (.rules)")
    _out_option(k, "package directory", required=True, also=("--output",))
    k.set_defaults(run=cmd_compile)

    t = sub.add_parser("test", help="run the test blocks of rulesets",
                       description="Run the `test` blocks of rulesets against their generated "
                       "monitors; exit status 1 if any fails.")  # fmt: skip
    t.add_argument("files", nargs="+", metavar="FILE", help="ruleset files (.rules)")
    _format_option(t, "one JSON object per ruleset")
    t.add_argument("--junit", metavar="FILE", help="also write the outcomes as JUnit XML")
    t.set_defaults(run=cmd_test)
    g = sub.add_parser(
        "graph",
        help="draw the mode automaton of a ruleset",
        description="Write the mode automaton of a ruleset, in the one format the output's "
        "suffix names: DOT text, or an SVG, PNG or PDF image drawn by Graphviz `dot` if it is "
        "on PATH, else by matplotlib (the command then says so).",
    )
    g.add_argument("file", metavar="FILE", help="ruleset file (.rules)")
    _out_option(
        g,
        "a .dot, .svg, .png or .pdf file, in the format its suffix names",
        required=True,
        metavar="FILE",
        also=("--output",),
    )
    g.set_defaults(run=cmd_graph)

    m = sub.add_parser(
        "simulate",
        help="run scenarios: a team, its monitors, consensus and verdicts",
        description="Simulate scenarios (TOML): robots of the ruleset's agent types, some "
        "misbehaving, a monitor on every robot, the logical consensus between them. Writes "
        "verdicts.json, log.jsonl, plots and report.html; exit status 1 if a scenario's [expect] "
        "does not hold.",
    )
    m.add_argument("files", nargs="+", metavar="SCENARIO", help="scenario files (.toml)")
    _format_option(m, "one JSON object per scenario")
    _out_option(m, "output folder (one subfolder per scenario if several; default: out)", "out")
    m.add_argument(
        "--resilience",
        choices=("signed", "unsigned", "off"),
        default=None,
        help="run the consensus with signed claims, unsigned reports or plain eq. (8) (off), "
        "whatever the scenario's [resilience] says (its f and liars stay): e.g. off shows what "
        "its liars do without resilience",
    )
    _verification_options(m)
    _networked_options(sub, m)
    m.set_defaults(run=cmd_simulate)

    r = sub.add_parser(
        "campaign",
        help="run many random scenarios of a ruleset: false alarms, detection, latency",
        description="Simulate many random scenarios of a ruleset (random teams, geometries, "
        "noise levels, one misbehaving robot of each behaviour or none) on all cores, and print "
        "the false alarms, the detection rate and latency per behaviour and the share of "
        "verdicts decided by consensus; with --out, also campaign.json and PNG plots.",
    )
    r.add_argument("ruleset", metavar="RULESET", help="ruleset file (.rules)")
    r.add_argument("--runs", type=int, default=100, metavar="N", help="number of runs (100)")
    r.add_argument("--seed", type=int, default=0, metavar="S", help="campaign seed (0)")
    r.add_argument("--jobs", type=int, default=None, metavar="J", help="workers (all cores)")
    r.add_argument(
        "--noise-max",
        type=float,
        default=None,
        metavar="SIGMA",
        help="largest noise std-dev (default: the ruleset's accuracy / 10)",
    )
    r.add_argument(
        "--agents",
        metavar="N|LO-HI",
        default=None,
        help="robots in a team: N, or from LO to HI (default 2-5)",
    )
    r.add_argument(
        "--area",
        type=float,
        default=None,
        metavar="SIDE",
        help="side of the square the robots' tracks meet in (default: the regions' reach)",
    )
    r.add_argument(
        "--geometry",
        default=None,
        metavar="G",
        help="how the first two robots meet: head-on, crossing, overtaking, random (every robot "
        "on its own track) or mixed (default: one of the first three per run); any of --agents, "
        "--area, --geometry replaces the preset teams of planet and example1",
    )
    r.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on the workers of a Dask scheduler (tcp://HOST:PORT); needs rulec[dask]",
    )
    _verification_options(r)
    _out_option(r, "write campaign.json and plots into this folder")
    _liar_options(r)
    r.set_defaults(run=cmd_campaign)
    _replay_parser(sub)
    f = sub.add_parser(
        "fmt",
        help="write rulesets in the canonical layout, comments kept",
        description="Rewrite rulesets in the canonical layout, keeping their comments. A file "
        "that does not parse is reported and left as it is. `-` reads standard input and writes "
        "standard output.",
    )
    f.add_argument("files", nargs="+", metavar="FILE", help="ruleset files (.rules), or -")
    f.add_argument(
        "--check",
        action="store_true",
        help="change nothing; list the files that would change and exit 1 if there are any",
    )
    f.set_defaults(run=cmd_fmt)
    _init_parser(sub)
    _keys_parser(sub)
    return p


def _keys_parser(sub: Any) -> None:
    """``rulec keys`` (rulec/cli_keys.py)."""
    from rulec.cli_keys import add_keys_parser

    add_keys_parser(sub)


def _init_parser(sub: Any) -> None:
    """``rulec init NAME`` (docs/CLI.md)."""
    p = sub.add_parser(
        "init",
        help="start a ruleset: a folder with a ruleset and a scenario to check, test, simulate",
        description="Create the folder NAME with NAME.rules, a ruleset with one of each construct "
        "of the language, and NAME.toml, a scenario of it, ready for `rulec check`, `rulec test` "
        "and `rulec simulate`. The folder must be new or empty.",
    )
    p.add_argument("name", metavar="NAME", help="the folder to create; it names the ruleset")
    p.set_defaults(run=cmd_init)


def cmd_init(args: argparse.Namespace) -> int:
    from rulec.init import InitError, init

    try:
        written = init(args.name)
    except InitError as err:
        _say(f"rulec: error: {err}", sys.stderr)
        return EXIT_USAGE
    _say(f"wrote {', '.join(str(w) for w in written)}")
    import shlex

    rules, scenario = (shlex.quote(w.name) for w in written)
    _say(
        f"next: cd {shlex.quote(args.name)} && rulec check {rules} && rulec test {rules} && "
        f"rulec simulate {scenario}"
    )
    return EXIT_OK


def _replay_parser(sub: Any) -> None:
    """The options of ``rulec replay`` (docs/REPLAY.md)."""
    p = sub.add_parser(
        "replay",
        help="run a ruleset's monitors on recorded tracks (AIS, ADS-B, CSV, Parquet)",
        description="Replay recorded tracks (AIS as MarineCadastre publishes it, ADS-B samples of "
        "the traffic library, or any CSV, JSON or Parquet file of positions) through the "
        "monitors of a ruleset: each vehicle observes the others in its sensor footprint (or "
        "one --station observes everyone). Writes verdicts.json, log.jsonl, map.png and "
        "report.html, and prints a summary. See docs/REPLAY.md.",
    )
    p.add_argument("ruleset", metavar="RULESET", help="ruleset file (.rules)")
    p.add_argument(
        "tracks", nargs="+", metavar="TRACKS", help="track files (.csv, .json[.gz], .parquet)"
    )
    _out_option(p, "output folder (default: out)", "out")
    _format_option(p, "one JSON object for the run")
    p.add_argument(
        "--columns",
        default="",
        metavar="Q=COL,...",
        help="which column holds each quantity: id, t, lat, lon (or x, y), course, "
        "speed, alt (default: detected from the header)",
    )
    p.add_argument(
        "--units",
        default="",
        metavar="Q=UNIT,...",
        help="units of the columns: x, y, alt in m, ft, km, NM; speed in m/s, kt, "
        "km/h; t (numbers) in s or ms",
    )
    p.add_argument(
        "--max-gap",
        type=_seconds,
        default=None,
        metavar="SECONDS",
        help="cut a track where two fixes are further apart (default: 180 for AIS, "
        "20 for ADS-B, 60 otherwise)",
    )
    p.add_argument(
        "--start", default=None, metavar="TIME", help="first instant (ISO 8601 or epoch seconds)"
    )
    p.add_argument(
        "--end", default=None, metavar="TIME", help="last instant (ISO 8601 or epoch seconds)"
    )
    p.add_argument("--ids", default=None, metavar="ID,...", help="replay only these vehicles")
    p.add_argument(
        "--type",
        action="append",
        default=[],
        metavar="[ID=]TYPE",
        help="agent type of a vehicle (ID=TYPE), or of all the others (TYPE); repeatable",
    )
    p.add_argument(
        "--state",
        action="append",
        default=[],
        metavar="STATE=QUANTITY",
        help="fill a ruleset state from x, y, heading, speed or alt; repeatable",
    )
    p.add_argument(
        "--station",
        action="store_true",
        help="one monitor that sees every vehicle, instead of each vehicle observing",
    )
    p.add_argument(
        "--comm-range",
        type=_metres,
        default=None,
        metavar="METRES",
        help="links between observers closer than this (default: the largest sensor reach)",
    )
    p.add_argument(
        "--sigma",
        type=_metres,
        default=0.0,
        metavar="METRES",
        help="standard deviation of a measured position on each axis (default 0)",
    )
    p.set_defaults(run=cmd_replay)  # fmt: skip


def _format_option(parser: argparse.ArgumentParser, what: str) -> None:
    """``--format text|json``; json prints ``what`` on a line each (docs/CLI.md)."""
    parser.add_argument(
        "--format",
        choices=("text", "json"),
        default="text",
        help=f"output format; json: {what} (default: text)",
    )


def _out_option(
    parser: argparse.ArgumentParser,
    help: str,
    default: str | None = None,
    *,
    required: bool = False,
    metavar: str = "DIR",
    also: tuple[str, ...] = (),
) -> None:
    """``-o/--out``, the one spelling of where a command writes (``also``: older spellings)."""
    parser.add_argument(
        "-o",
        "--out",
        *also,
        dest="out",
        default=default,
        required=required,
        metavar=metavar,
        help=help,
    )


def _seconds(text: str) -> float:
    """A positive, finite number of seconds (for --timeout)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0 < value < math.inf:
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text!r}")
    return value


def _metres(text: str) -> float:
    """A finite distance ≥ 0 in metres (for --comm-range, --sigma)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0 <= value < math.inf:
        raise argparse.ArgumentTypeError(f"expected a distance in metres (0 or more), got {text!r}")
    return value


def _unreadable(file: str) -> bool:
    """Say so and return True if ``file`` is not there, is a folder or a device (a file or a
    pipe is read)."""
    path = Path(file)
    if path.is_file() or path.is_fifo():
        return False
    why = "is a folder" if path.is_dir() else "no such file"
    why = "is not a regular file" if path.exists() and not path.is_dir() else why
    _say(f"rulec: error: {file}: {why}", sys.stderr)
    return True


def _say(
    text: str, stream: TextIO | None = None, colour: Callable[[str], str] | None = None
) -> None:
    """Print ``text`` with its control characters escaped (a name or a string of a file cannot
    drive the terminal), coloured by ``colour`` (a function of rulec.style) on a terminal."""
    from rulec.dump import printable
    from rulec.style import colour_wanted

    stream = stream or sys.stdout
    text = printable(text)
    if colour is not None and colour_wanted(stream):
        text = colour(text)
    print(text, file=stream)


def _print_warnings(diags: Sequence[Diagnostic], sources: dict[str, str]) -> None:
    """Warnings go to standard error, so that standard output stays the report."""
    from rulec.style import diagnostics

    if diags:
        _say(render_all(diags, sources), sys.stderr, diagnostics)


def _print_diagnostics(diags: Sequence[Diagnostic], sources: dict[str, str]) -> None:
    from rulec.style import diagnostics

    if diags:
        _say(render_all(diags, sources), colour=diagnostics)


def _emit(payload: dict[str, Any]) -> None:
    """One JSON object on one line of standard output (``--format json``: docs/CLI.md)."""
    from rulec.report.json_outputs import json_safe

    print(json.dumps(json_safe(payload), allow_nan=False), flush=True)


def _not_read(file: str, key: str = "file") -> dict[str, Any]:
    """The JSON object of an input file that could not be read (its reason is on stderr)."""
    return {key: file, "ok": False, "error": "cannot be read", "findings": []}


def _findings(err: Any) -> list[dict[str, Any]]:
    from rulec.diagnostics import sort_key

    return [d.to_json() for d in sorted(err.diagnostics, key=sort_key)]


@contextmanager
def _long_lived() -> Iterator[None]:
    """The modules imported in the block load with the cyclic garbage collector paused, then are
    moved out of its reach (:func:`gc.freeze`): their objects live as long as the process, and the
    full collections that their allocation triggered traversed them all, finding nothing (~25 ms
    of a ``rulec check``)."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        gc.freeze()
        if enabled:
            gc.enable()


def _import_lark() -> None:
    """Import lark with the third-party ``regex`` module hidden, if neither is loaded yet: lark
    imports it (~10 ms) only in case a grammar asks for it, and rulec's grammar does not (its
    lexer is lark's ``re`` one); ``regex`` stays importable afterwards."""
    if "lark" in sys.modules or "regex" in sys.modules:
        return
    sys.modules["regex"] = None  # type: ignore[assignment]  # `import regex` raises ImportError
    try:
        import lark  # noqa: F401
    finally:
        del sys.modules["regex"]


def cmd_check(args: argparse.Namespace) -> int:
    with _long_lived():
        _import_lark()
        from rulec.api import check_file
        from rulec.checker.context import CheckOptions
        from rulec.style import diagnostics

        if not args.static_only:
            from rulec.checker import load_stages

            load_stages()
    status = EXIT_OK
    for file in args.files:
        if _unreadable(file):
            status = EXIT_USAGE
            if args.format == "json":
                _emit(_not_read(file))
            continue
        report = check_file(file, args.static_only, CheckOptions(time_limit=args.timeout))
        if not report.ok and status != EXIT_USAGE:
            status = EXIT_ERRORS
        if args.format == "json":
            _emit(report.to_json())
        else:
            _say(report.to_text(), colour=diagnostics)
    return status


def cmd_dump(args: argparse.Namespace) -> int:
    from rulec.dump import dump_ast, dump_model
    from rulec.pipeline import front_end

    if _unreadable(args.file):
        return EXIT_USAGE
    fe = front_end(args.file)
    if args.stage == "ast" and fe.tree is not None:
        _say(dump_ast(fe.tree))
    elif fe.model is not None and fe.ok:
        _say(dump_model(fe.model))
    if not fe.ok:
        _print_diagnostics(fe.diagnostics, fe.sources)
        return EXIT_ERRORS
    return EXIT_OK


def cmd_fmt(args: argparse.Namespace) -> int:
    from rulec.syntax.fmt import format_text, write_atomically
    from rulec.syntax.parser import decode

    status, changed, unchanged = EXIT_OK, 0, 0
    for file in args.files:
        if file != "-" and (_unreadable(file) or not _rewritable(file)):
            status = EXIT_USAGE
            continue
        try:
            data = sys.stdin.buffer.read() if file == "-" else Path(file).read_bytes()
        except OSError as e:
            _say(f"rulec: error: {file}: cannot read it: {e.strerror or e}", sys.stderr)
            status = EXIT_USAGE
            continue
        text, problem = decode(data, file)
        done = format_text(text, file) if text is not None else None
        if done is None or done.text is None:
            found = done.diagnostics if done is not None else (problem,) if problem else ()
            _say(render_all(found, {file: text or ""}), sys.stderr)
            status = max(status, EXIT_ERRORS)
            continue
        if file == "-" and not args.check:
            sys.stdout.write(done.text)
            continue
        if data == done.text.encode("utf-8"):
            unchanged += 1
            continue
        if args.check:
            _say(f"would reformat {file}")
            changed, status = changed + 1, max(status, EXIT_ERRORS)
            continue
        try:
            write_atomically(Path(file), done.text)
        except OSError as e:
            _say(f"rulec: error: {file}: cannot write it: {e.strerror or e}", sys.stderr)
            status = EXIT_USAGE
            continue
        changed += 1
        _say(f"reformatted {file}", sys.stderr)
    if changed + unchanged:
        verb = "would be reformatted" if args.check else "reformatted"
        _say(f"rulec fmt: {changed} {verb}, {unchanged} already formatted", sys.stderr)
    return status


def _rewritable(file: str) -> bool:
    """Say so and return False if ``file`` is not a regular file (a pipe cannot be rewritten)."""
    if Path(file).is_file():
        return True
    _say(f"rulec: error: {file}: is not a regular file", sys.stderr)
    return False


def cmd_compile(args: argparse.Namespace) -> int:
    from rulec.api import compile_file
    from rulec.diagnostics import RulecError

    if _unreadable(args.file):
        return EXIT_USAGE
    if not args.out.strip():
        _say(f"rulec: error: the output folder name {args.out!r} is empty", sys.stderr)
        return EXIT_USAGE
    from rulec.codegen import OutputError

    try:
        written = compile_file(args.file, args.out)
    except RulecError as err:
        _print_diagnostics(err.diagnostics, err.sources)
        return EXIT_ERRORS
    except (OutputError, OSError) as err:
        reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        _say(f"rulec: error: {args.out}: {reason}", sys.stderr)
        return EXIT_USAGE
    _say(f"{args.file}: wrote {len(written)} files to {args.out}")
    return EXIT_OK


def cmd_test(args: argparse.Namespace) -> int:
    from rulec.style import verdicts
    from rulec.testing.suites import Suite, junit_xml, run_suite

    status, suites = EXIT_OK, list[Suite]()
    if args.junit is not None and not _writable_file(args.junit):
        return EXIT_USAGE
    for file in args.files:
        if _unreadable(file):
            status = EXIT_USAGE
            if args.format == "json":
                _emit(_not_read(file))
            continue
        suite = run_suite(file)
        suites.append(suite)
        if not suite.ok:
            status = max(status, EXIT_ERRORS)
        if args.format == "json":
            _emit(suite.to_json())
            continue
        if not suite.compiled:
            _print_diagnostics(suite.diagnostics, suite.sources)
        for o in suite.outcomes:
            _say(o.report(), colour=verdicts)
    if args.format == "text":
        passed, failed = sum(s.passed for s in suites), sum(s.failed for s in suites)
        _say(f"{passed} passed, {failed} failed", colour=verdicts)
    if args.junit is not None:
        try:
            Path(args.junit).write_text(junit_xml(suites), encoding="utf-8")
        except OSError as err:
            _say(f"rulec: error: {args.junit}: {err.strerror or err}", sys.stderr)
            return EXIT_USAGE
    return status


def _writable_file(file: str) -> bool:
    """Say so and return False if ``file`` cannot be an output file: an empty name, a folder, a
    file in a folder that does not exist."""
    path = Path(file)
    why = (
        "the name is empty"
        if not file.strip()
        else "is a folder"
        if path.is_dir()
        else "its folder does not exist"
        if not path.parent.is_dir()
        else None
    )
    if why is not None:
        _say(f"rulec: error: {file!r}: {why}", sys.stderr)
    return why is None


def cmd_graph(args: argparse.Namespace) -> int:
    from rulec.automaton import write_graph
    from rulec.pipeline import front_end

    if _unreadable(args.file):
        return EXIT_USAGE
    from rulec.automaton import GRAPH_FORMATS

    if Path(args.out).suffix.lower().lstrip(".") not in GRAPH_FORMATS:
        _say(f"rulec: error: {args.out}: use a .dot, .svg, .png or .pdf output", sys.stderr)
        return EXIT_USAGE
    fe = front_end(args.file)
    if fe.model is None or not fe.ok:
        _print_diagnostics(fe.diagnostics, fe.sources)
        return EXIT_ERRORS
    try:
        written, how = write_graph(fe.model, args.out)
    except OSError as err:
        _say(f"rulec: error: {args.out}: {err.strerror or err}", sys.stderr)
        return EXIT_USAGE
    _say(f"wrote {' and '.join(str(w) for w in written)}, {how}")
    return EXIT_OK


def _output_folders(files: Sequence[str], out: Path) -> list[Path]:
    """One output folder per scenario: ``out`` itself for one, else a subfolder per file stem
    (numbered where two files share a stem)."""
    if len(files) == 1:
        return [out]
    stems = [Path(f).stem for f in files]
    seen: dict[str, int] = {}
    folders = []
    for stem in stems:
        seen[stem] = seen.get(stem, 0) + 1
        name = stem if stems.count(stem) == 1 else f"{stem}-{seen[stem]}"
        folders.append(out / name)
    return folders


def _output_problem(out: str, folders: Sequence[Path]) -> bool:
    """Say so and return True if rulec may not write into ``out`` or one of ``folders`` (its
    subfolders), before any work: an empty name, a file, a folder that rulec did not write."""
    from rulec.report.folders import OutputError, check_folder

    if not out.strip():
        _say(f"rulec: error: the output folder name {out!r} is empty; name a folder", sys.stderr)
        return True
    for folder in dict.fromkeys([Path(out), *folders]):
        try:
            check_folder(folder)
        except OutputError as err:
            _say(f"rulec: error: {folder}: {err}", sys.stderr)
            return True
    return False


def _verification_options(parser: argparse.ArgumentParser) -> None:
    """``--window``, ``--distance`` and ``--integration`` of ``rulec simulate`` and ``rulec
    campaign``."""
    parser.add_argument(
        "--window",
        default=None,
        metavar="N",
        help="verify the last N periods together, 1 to 20, whatever the ruleset's `window` says "
        "(LANGUAGE.md §4.9)",
    )
    parser.add_argument(
        "--distance",
        default=None,
        metavar="D",
        help="compare predicted and measured paths by the aligned or the hausdorff distance, "
        "whatever the ruleset's `distance` says",
    )
    parser.add_argument(
        "--integration",
        default=None,
        metavar="I",
        help="integrate the predictions by the controlled scheme or the reference RK4, whatever "
        "the ruleset's `integration` says (LANGUAGE.md §4, item 4)",
    )


def _verification_problem(args: argparse.Namespace) -> str | None:
    """What is wrong with ``--window``, ``--distance`` and ``--integration``; ``args.window``
    becomes a number."""
    from rulec.model.ir import INTEGRATIONS, MAX_WINDOW
    from rulec.runtime.verify import DISTANCES

    if args.window is not None:
        try:
            args.window = int(args.window)
        except ValueError:
            return (
                f"--window takes a whole number of periods, 1 to {MAX_WINDOW}, not {args.window!r}"
            )
        if not 1 <= args.window <= MAX_WINDOW:
            return f"--window must be from 1 to {MAX_WINDOW} periods, not {args.window}"
    if args.distance is not None and args.distance not in DISTANCES:
        return f"--distance must be one of {', '.join(DISTANCES)}, not {args.distance!r}"
    if args.integration is not None and args.integration not in INTEGRATIONS:
        return f"--integration must be one of {', '.join(INTEGRATIONS)}, not {args.integration!r}"
    return None


def _networked_options(sub: Any, simulate: argparse.ArgumentParser) -> None:
    """``rulec node`` and ``rulec simulate --transport`` (rulec/cli_node.py)."""
    from rulec.cli_node import add_node_parser, add_transport_option

    add_transport_option(simulate)
    add_node_parser(sub)


def cmd_simulate(args: argparse.Namespace) -> int:
    from rulec.cli_node import simulate_runner
    from rulec.diagnostics import RulecError
    from rulec.report.folders import OutputError, claim
    from rulec.runtime import heap
    from rulec.sim.run import ScenarioRun, execute_scenario
    from rulec.sim.run import run_scenario as in_process
    from rulec.style import verdicts

    heap.keep()  # a period's large arrays reused by the next one (rulec.runtime.heap)
    problem = _verification_problem(args)
    networked = getattr(args, "transport", "in-process") != "in-process"
    settings = (args.window, args.distance, args.integration)
    if problem is None and networked and settings != (None, None, None):
        problem = (
            "--window, --distance and --integration need the in-process transport, "
            "not --transport zenoh"
        )
    if problem is not None:
        _say(f"rulec: error: {problem}", sys.stderr)
        return EXIT_USAGE
    try:
        run_scenario, network_errors = simulate_runner(args)
    except ImportError as err:
        print(
            f"rulec simulate: error: {err}; --transport zenoh needs Zenoh: "
            "pip install 'rulec[zenoh]'",
            file=sys.stderr,
        )
        return EXIT_USAGE
    status = EXIT_OK
    outs = _output_folders(args.files, Path(args.out))
    if _output_problem(args.out, outs):
        return EXIT_USAGE
    as_json = args.format == "json"
    for file, out in zip(args.files, outs, strict=True):
        if _unreadable(file):
            status = EXIT_USAGE
            if as_json:
                _emit(_not_read(file, "scenario"))
            continue
        bar = _PeriodBar(Path(file).name)
        try:
            run: ScenarioRun | None = None
            if run_scenario is in_process:
                run = execute_scenario(
                    file,
                    out,
                    _print_warnings,
                    bar,
                    args.resilience,
                    window=args.window,
                    distance=args.distance,
                    integration=args.integration,
                )
                summary, problems = run.summary, run.problems
            else:
                chosen = {} if args.resilience is None else {"claims": args.resilience}
                summary, problems = run_scenario(file, out, warn=_print_warnings, **chosen)
            if out != Path(args.out):
                claim(Path(args.out), "simulate")
        except RulecError as err:
            bar.close()
            if as_json:
                _emit({"scenario": file, "ok": False, "findings": _findings(err)})
            else:
                _print_diagnostics(err.diagnostics, err.sources)
            status = max(status, EXIT_ERRORS)
            continue
        except network_errors as err:
            _say(f"rulec: error: {file}: {err}", sys.stderr)
            if as_json:
                _emit({"scenario": file, "ok": False, "error": str(err), "findings": []})
            status = max(status, EXIT_ERRORS)
            continue
        except (OutputError, OSError) as err:
            bar.close()
            reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
            _say(f"rulec: error: {out}: {reason}", sys.stderr)
            if as_json:
                _emit({"scenario": file, "ok": False, "error": reason, "findings": []})
            status = EXIT_USAGE
            continue
        if as_json:
            _emit(_scenario_json(run) if run else _scenario_json_read(file, out, problems))
        else:
            _say(summary, colour=verdicts)
        if problems:
            status = max(status, EXIT_ERRORS)
    return status


class _PeriodBar:
    """The progress bar of one scenario: drawn on a terminal once a run takes over a second."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.bar: Any = None

    def __call__(self, k: int, total: int) -> None:
        from rulec.progress import Progress

        if self.bar is None:
            self.bar = Progress(total, label=f"{self.label} ", delay=1.0)
        self.bar.advance(k - self.bar.done)

    def close(self) -> None:
        """A run that stopped midway: end the bar's line if it was drawn."""
        if self.bar is not None and self.bar.shown and self.bar.done < self.bar.total:
            self.bar.stream.write("\n")


def _scenario_json_read(file: str, out: Path, problems: list[str]) -> dict[str, Any]:
    """The object of ``rulec simulate --format json`` for a run in other processes (``--transport
    zenoh``): from the scenario and the verdicts.json the run wrote, in the shape of
    :func:`_scenario_json`."""
    from rulec.model.evaluate import Env, evaluate
    from rulec.sim.scenario import load_scenario

    scenario, model = load_scenario(file)
    written = json.loads((out / "verdicts.json").read_text(encoding="utf-8"))
    return {
        "scenario": written["scenario"],
        "ok": not problems,
        "ruleset": written["ruleset"],
        "periods": written["periods"],
        "period": float(evaluate(model.period, Env(model.values()))),
        "agents": written["agents"],
        "misbehaving": sorted(a.name for a in scenario.agents if a.behaviour.misbehaving),
        "verdicts": written["verdicts"],
        "expectations": {
            "stated": bool(scenario.expect),
            "met": not problems,
            "problems": list(problems),
        },
        "out": str(out),
        "report": str(out / "report.html"),
    }


def _scenario_json(run: Any) -> dict[str, Any]:
    """A ScenarioRun → the object ``rulec simulate --format json`` prints (docs/CLI.md)."""
    r = run.result
    return {
        "scenario": r.scenario_file,
        "ok": not run.problems,
        "ruleset": r.ruleset_name,
        "periods": r.periods,
        "period": r.period,
        "agents": list(r.names),
        "misbehaving": sorted(r.misbehaving),
        "verdicts": r.verdicts_json()["verdicts"],
        "expectations": {
            "stated": run.expected,
            "met": not run.problems,
            "problems": list(run.problems),
        },
        "out": str(run.out),
        "report": str(run.out / "report.html"),
    }


MAX_RUNS, MAX_JOBS, MAX_LIARS, MAX_PERIODS = 100_000, 256, 64, 1_000_000


def _campaign_problem(args: argparse.Namespace) -> str | None:
    """What is wrong with the arguments of ``rulec campaign``, checked before any work."""
    from rulec.sim.scenario import MAX_COORDINATE, read_ruleset

    _, text, why = read_ruleset(Path(args.ruleset))
    if text is None:
        return f"{args.ruleset}: {why}"
    if not 1 <= args.runs <= MAX_RUNS:
        return f"--runs must be from 1 to {MAX_RUNS}, not {args.runs}"
    if args.jobs is not None and not 1 <= args.jobs <= MAX_JOBS:
        return f"--jobs must be from 1 to {MAX_JOBS}, not {args.jobs}"
    if args.seed < 0:
        return f"--seed must be zero or positive, not {args.seed}"
    if args.noise_max is not None and not 0 <= args.noise_max <= MAX_COORDINATE:
        return f"--noise-max must be from 0 to {MAX_COORDINATE:g}, not {args.noise_max:g}"
    if args.scheduler is not None and not args.scheduler.strip():
        return "--scheduler must be the address of a Dask scheduler, such as tcp://HOST:8786"
    if args.scheduler is not None and args.jobs is not None:
        return "--jobs and --scheduler do not go together: the scheduler's workers run the runs"
    problem = _verification_problem(args)
    if problem is not None:
        return problem
    try:
        layout = _layout(args)
    except ValueError as err:
        return str(err)
    return layout.problem()


def _layout(args: argparse.Namespace) -> Layout:
    """The team options of ``rulec campaign`` → a Layout; ValueError on a bad --agents."""
    from rulec.sim.generate import Layout, parse_agents

    agents = None if args.agents is None else parse_agents(args.agents)
    return Layout(agents, args.area, args.geometry)


def _liar_options(r: argparse.ArgumentParser) -> None:
    """The options of ``rulec campaign`` that make it a campaign with liars."""
    g = r.add_argument_group(
        "liars",
        "any of these runs each scenario three times on one world: with the resilient "
        "consensus, with plain eq. (8) and the same liars, and without liars (docs/CLI.md)",
    )
    g.add_argument(
        "--liars",
        nargs="?",
        const="random",
        default=None,
        metavar="K",
        help="robots lying in each run (alone: 1 to f drawn per run, none when f = 0)",
    )
    g.add_argument(
        "--f",
        default=None,
        metavar="F",
        help="liars the resilient consensus tolerates, or several (1,2) to draw from per run "
        "(default: K, or 0, 1 or 2 per run)",
    )
    g.add_argument(
        "--strategy",
        default=None,
        metavar="S",
        help="the liars' strategy: flip, always-1, always-0, equivocate, drop, replay, forge, "
        "false-coverage, or mix (one per liar); default: one drawn per run",
    )
    g.add_argument(
        "--periods",
        type=int,
        default=None,
        metavar="P",
        help="simulate only the first P periods of each run (default: whole runs)",
    )
    g.add_argument(
        "--claims",
        default=None,
        metavar="C",
        help="the resilient consensus: signed (default), unsigned, or off (plain eq. (8) only)",
    )


def _liar_problem(args: argparse.Namespace) -> str | None:
    """What is wrong with the liar options of ``rulec campaign``."""
    from rulec.sim.liar_campaign import CLAIMS
    from rulec.sim.liars import STRATEGIES

    if args.liars not in (None, "random"):
        try:
            args.liars = int(args.liars)
        except ValueError:
            return f"--liars takes a number of robots, not {args.liars!r}"
        if not 0 <= args.liars <= MAX_LIARS:
            return f"--liars must be from 0 to {MAX_LIARS}, not {args.liars}"
    if args.f is not None:
        try:
            fs = tuple(int(x) for x in str(args.f).split(","))
        except ValueError:
            return f"--f takes a number of liars or several separated by commas, not {args.f!r}"
        if not all(0 <= x <= MAX_LIARS for x in fs):
            return f"--f must be from 0 to {MAX_LIARS}, not {args.f}"
        args.f = fs[0] if len(fs) == 1 else fs
    known = (*STRATEGIES, "mix")
    if args.strategy is not None and args.strategy not in known:
        return f"--strategy must be one of {', '.join(known)}, not {args.strategy!r}"
    if args.periods is not None and not 1 <= args.periods <= MAX_PERIODS:
        return f"--periods must be from 1 to {MAX_PERIODS}, not {args.periods}"
    if args.claims is not None and args.claims not in CLAIMS:
        return f"--claims must be one of {', '.join(CLAIMS)}, not {args.claims!r}"
    return None


def cmd_campaign(args: argparse.Namespace) -> int:
    from rulec.diagnostics import RulecError
    from rulec.report.folders import OutputError
    from rulec.sim.campaign import run_campaign
    from rulec.sim.cluster import MissingExtra, SchedulerError

    problem = _campaign_problem(args)
    if problem is None and _with_liars(args):
        problem = _liar_problem(args) or _not_with_liars(args)
    if problem is not None:
        _say(f"rulec: error: {problem}", sys.stderr)
        return EXIT_USAGE
    if args.out is not None and _output_problem(args.out, ()):
        return EXIT_USAGE
    if _with_liars(args):
        return _liar_campaign(args)
    try:
        result = run_campaign(
            args.ruleset,
            args.runs,
            args.seed,
            args.jobs,
            True,
            args.noise_max,
            layout=_layout(args),
            scheduler=args.scheduler,
            window=args.window,
            distance=args.distance,
            integration=args.integration,
        )
    except RulecError as err:
        _print_diagnostics(err.diagnostics, err.sources)
        return EXIT_ERRORS
    except (ValueError, MissingExtra, SchedulerError) as err:
        _say(f"rulec: error: {err}", sys.stderr)
        return EXIT_USAGE
    _say(result.table())
    alarms = result.false_alarm_runs
    for run in alarms[:10]:
        pairs = ", ".join(f"{o} on {t} at period {k}" for o, t, k in run.false_alarms[:5])
        more = len(run.false_alarms) - 5
        tail = f" and {more} more" if more > 0 else ""
        _say(f"false alarm: run {run.index} ({run.description}): {pairs}{tail}")
    if len(alarms) > 10:
        _say(f"... and {len(alarms) - 10} more runs with false alarms (see campaign.json)")
    if args.out is not None:
        try:
            files = result.write(Path(args.out))
        except (OutputError, OSError) as err:
            reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
            _say(f"rulec: error: {args.out}: {reason}", sys.stderr)
            return EXIT_USAGE
        _say(f"wrote {', '.join(str(f) for f in files)}")
    return EXIT_OK


def _not_with_liars(args: argparse.Namespace) -> str | None:
    """The options of a plain campaign that a campaign with liars does not take, if any given."""
    names = ("agents", "area", "geometry", "scheduler", "window", "distance", "integration")
    given = [f"--{k}" for k in names if getattr(args, k) is not None]
    if not given:
        return None
    return f"{', '.join(given)} cannot be combined with the liar options (--liars, --f, ...)"


def _with_liars(args: argparse.Namespace) -> bool:
    keys = ("liars", "f", "strategy", "claims", "periods")
    return any(getattr(args, k, None) is not None for k in keys)


def _liar_campaign(args: argparse.Namespace) -> int:
    """``rulec campaign`` with liars: the table, the runs with wrong verdicts, the files."""
    from rulec.diagnostics import RulecError
    from rulec.report.folders import OutputError
    from rulec.sim.liar_campaign import run_liar_campaign

    liars = args.liars if isinstance(args.liars, int) else None
    f = args.f if args.f is not None else liars
    try:
        result = run_liar_campaign(
            args.ruleset,
            args.runs,
            args.seed,
            args.jobs,
            liars=liars,
            f=f,
            strategy=args.strategy,
            claims=args.claims or "signed",
            noise_max=args.noise_max,
            periods=args.periods,
            progress=True,
        )
    except RulecError as err:
        _print_diagnostics(err.diagnostics, err.sources)
        return EXIT_ERRORS
    except ValueError as err:
        _say(f"rulec: error: {err}", sys.stderr)
        return EXIT_USAGE
    _say(result.table())
    wrong = result.wrong_runs
    for run in wrong[:10]:
        arm = run.arm("on")
        shown = "; ".join(
            f"{o} on {t} at period {k}: {got}, the truth {truth}"
            for o, t, k, got, truth in (arm.wrong_examples if arm else ())
        )
        liars_of = ", ".join(f"{n} {s}" for n, s in zip(run.liars, run.strategies, strict=True))
        _say(f"wrong verdict with resilience: run {run.index} (f = {run.f}, {liars_of}): {shown}")
    if args.out is not None:
        try:
            files = result.write(Path(args.out))
        except (OutputError, OSError) as err:
            reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
            _say(f"rulec: error: {args.out}: {reason}", sys.stderr)
            return EXIT_USAGE
        _say(f"wrote {', '.join(str(f) for f in files)}")
    return EXIT_OK


def _replay_options(args: argparse.Namespace) -> Any:
    """The arguments of ``rulec replay`` → ReplayOptions; ValueError-like errors say which."""
    from rulec.replay import ReplayError, ReplayOptions
    from rulec.tracks.formats import parse_pairs
    from rulec.tracks.measure import parse_states

    types: dict[str, str] = {}
    default = None
    for item in (p.strip() for t in args.type for p in t.split(",")):
        vid, eq, name = item.rpartition("=")
        if not eq:
            default = item
        elif not vid or not name:
            raise ReplayError(f"--type: expected ID=TYPE or TYPE, got {item!r}")
        else:
            types[vid] = name
    ids = (
        None
        if args.ids is None
        else frozenset(filter(None, (i.strip() for i in args.ids.split(","))))
    )
    return ReplayOptions(
        columns=parse_pairs(args.columns, "--columns"),
        units=parse_pairs(args.units, "--units"),
        max_gap=args.max_gap,
        ids=ids,
        start=_instant(args.start, "--start"),
        end=_instant(args.end, "--end"),
        types=types,
        default_type=default,
        states={k: v for s in args.state for k, v in parse_states(s).items()},
        station=args.station,
        comm_range=args.comm_range,
        sigma=args.sigma,
    )


def _instant(text: str | None, option: str) -> float | None:
    """ISO 8601 text (UTC if it has no zone) or epoch seconds → epoch seconds."""
    from datetime import UTC, datetime

    from rulec.replay import ReplayError

    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        try:
            moment = datetime.fromisoformat(text)
        except ValueError:
            raise ReplayError(
                f"{option}: {text!r} is neither ISO 8601 (2020-06-30T00:10:00) nor epoch seconds"
            ) from None
        value = (moment if moment.tzinfo else moment.replace(tzinfo=UTC)).timestamp()
    if not math.isfinite(value):
        raise ReplayError(f"{option}: {text!r} is not a finite time")
    return value


def cmd_replay(args: argparse.Namespace) -> int:
    from rulec.diagnostics import RulecError
    from rulec.replay import ReplayError, replay
    from rulec.report.folders import OutputError
    from rulec.report.replay import summary, write_replay
    from rulec.runtime import heap
    from rulec.style import verdicts
    from rulec.tracks import FormatError, TrackError
    from rulec.tracks.measure import StateError

    heap.keep()  # a period's large arrays reused by the next one (rulec.runtime.heap)

    as_json = args.format == "json"
    failed = {"ruleset": args.ruleset, "files": list(args.tracks), "ok": False}

    def fail(status: int, error: str, findings: list[dict[str, Any]] | None = None) -> int:
        if as_json:
            _emit({**failed, "error": error, "findings": findings or []})
        return status

    if _unreadable(args.ruleset) or any(_unreadable(f) for f in args.tracks):
        return fail(EXIT_USAGE, "cannot be read")
    if _output_problem(args.out, ()):
        return fail(EXIT_USAGE, "output refused")
    try:
        options = _replay_options(args)
        if options.start is not None and options.end is not None and options.end <= options.start:
            raise ReplayError("--end must be after --start")
        result = replay(args.ruleset, args.tracks, options, progress=True)
    except RulecError as err:
        if not as_json:
            _print_diagnostics(err.diagnostics, err.sources)
        return fail(EXIT_ERRORS, "the ruleset has errors", _findings(err))
    except (ReplayError, TrackError, FormatError, StateError) as err:
        _say(f"rulec: error: {err}", sys.stderr)
        return fail(EXIT_USAGE, str(err))
    _print_bad_rows(result.loaded.read)
    try:
        written = write_replay(result, Path(args.out))
    except (OutputError, OSError) as err:
        reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        _say(f"rulec: error: {args.out}: {reason}", sys.stderr)
        return fail(EXIT_USAGE, reason)
    if as_json:
        _emit(_replay_json(result, written))
    else:
        _say(summary(result), colour=verdicts)
        _say(f"wrote {', '.join(str(p) for p in written.values())}")
    return EXIT_OK


def _replay_json(result: Any, written: dict[str, Path]) -> dict[str, Any]:
    """A replay → the object ``rulec replay --format json`` prints (docs/CLI.md)."""
    from rulec.report.track_map import flagged_vehicles

    counts = [result.counts(i) for i in range(len(result.names))]
    return {
        "ruleset": result.ruleset,
        "files": list(result.files),
        "ok": True,
        "periods": result.grid.count,
        "period": result.grid.period,
        "vehicles": len(result.names),
        "judged": {
            v: int(sum(c[j] for c in counts))
            for j, v in enumerate(("cooperative", "uncertain", "misbehaving"))
        },
        "misbehaving": [result.names[v] for v in flagged_vehicles(result)],
        "written": {kind: str(path) for kind, path in written.items()},
    }


def _print_bad_rows(report: Any) -> None:
    """The bad values of the track files on standard error: the first few, then a count."""
    from rulec.tracks.read import MAX_PRINTED

    shown = report.problems[:MAX_PRINTED]
    for p in shown:
        _say(str(p), sys.stderr)
    dropped = sum(report.dropped.values())
    if len(report.problems) > len(shown) or dropped:
        _say(
            f"rulec: {dropped} rows dropped for bad values; per reason in verdicts.json", sys.stderr
        )


def main(argv: Sequence[str] | None = None) -> int:
    # One BLAS thread (unless told otherwise, and if numpy is not loaded yet): rulec's arrays are
    # small, OpenBLAS's thread pool costs ~30 ms of start-up, and `--jobs` runs a process per core.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    args = _parser().parse_args(argv)
    try:
        status: int = args.run(args)
    except KeyboardInterrupt:
        print("rulec: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return EXIT_OK
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
