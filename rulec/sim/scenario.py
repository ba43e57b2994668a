"""Load: scenario TOML (LANGUAGE.md §6) → :class:`Scenario`, checked against the ruleset's Model.

Every problem is a diagnostic with the scenario file, the line and column of the offending key and
what was expected; nothing is raised at the user but :class:`ScenarioError` carrying them all.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rulec.diagnostics import Diagnostic, RulecError, Span, did_you_mean
from rulec.model import DEFAULT_AGENT, Model
from rulec.runtime.faults import FaultPlan
from rulec.sim.behaviours import Behaviour as Behaviour  # re-exported
from rulec.sim.behaviours import read_behaviour
from rulec.sim.fault_table import read_faults
from rulec.sim.liar_table import Resilience, read_liars, read_resilience
from rulec.sim.liars import LiarPlan
from rulec.sim.reader import Reader, finite, show
from rulec.sim.world_table import WorldPlan, read_world
from rulec.syntax.parser import MAX_BYTES, decode


class ScenarioError(RulecError):
    """A scenario file with problems; carries every diagnostic."""


@dataclass(frozen=True)
class AgentSpec:
    name: str
    type: str
    state: Mapping[str, float]
    params: Mapping[str, float]  # overrides on top of the agent type's values, radians
    mode: str | None
    behaviour: Behaviour
    line: int = 1  # of its `[[agent]]` header in the scenario file


@dataclass(frozen=True)
class Scenario:
    file: str
    ruleset: Path
    duration: float
    seed: int
    substeps: int
    noise: float
    comm_range: float | None
    links: tuple[tuple[str, str], ...] | None
    agents: tuple[AgentSpec, ...]
    description: str = ""
    expect: Mapping[str, Any] = field(default_factory=dict)
    warnings: tuple[Diagnostic, ...] = ()
    faults: FaultPlan | None = None  # a `[faults]` table: the consensus runs through it
    world: WorldPlan | None = None  # a `[world]` table: the world is not the monitors' model
    resilience: Resilience | None = None  # a `[resilience]` table: which consensus, f, keys
    liars: LiarPlan | None = None  # `[liars.NAME]` tables: who lies, how, when

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.agents)


TOP_KEYS = {
    "ruleset",
    "duration",
    "seed",
    "substeps",
    "sensing",
    "communication",
    "agent",
    "description",
    "expect",
    "faults",
    "world",
    "resilience",
    "liars",
}


MAX_SCENARIO_BYTES = 16 * 1024 * 1024
RULESET_START = re.compile(r"(?:\s++|#[^\n]*+)*+ruleset\s+[A-Za-z_]")  # possessive: linear
RULESET_HINT = "`ruleset` names a `.rules` file, relative to the scenario"


def read_ruleset(path: Path) -> tuple[Path, str | None, str]:
    """A path → (it resolved, its text if it is a ruleset, else None and why not).

    Nothing of a file that is not a ruleset is ever shown: the reason names the path only.
    """
    try:
        resolved = path.resolve()
        if not resolved.exists():
            return resolved, None, "does not exist"
        if not resolved.is_file():
            what = "a folder" if resolved.is_dir() else "not a regular file"
            return resolved, None, f"is {what}"
        if resolved.stat().st_size > MAX_BYTES:
            return resolved, None, f"is not a ruleset: it is over {MAX_BYTES} bytes"
        text, _ = decode(resolved.read_bytes(), str(resolved))
    except (OSError, RuntimeError, ValueError) as err:
        reason = err.strerror if isinstance(err, OSError) and err.strerror else type(err).__name__
        return path, None, f"cannot be read ({reason})"
    if text is None:
        return resolved, None, "is not a ruleset: it is not UTF-8 text"
    if RULESET_START.match(text) is None:
        return resolved, None, "is not a ruleset: it does not start with `ruleset NAME`"
    return resolved, text, ""


def load_scenario(path: str | Path, model_loader: Any = None) -> tuple[Scenario, Model]:
    """A scenario file → (Scenario, the Model of its ruleset). Raises ScenarioError on problems."""
    from rulec.pipeline import front_end_text

    file = str(path)
    try:
        with Path(path).open("rb") as stream:
            head = stream.read(MAX_SCENARIO_BYTES + 1)
        if len(head) > MAX_SCENARIO_BYTES:
            raise ValueError(f"it is over {MAX_SCENARIO_BYTES} bytes")
        text = head.decode("utf-8")
    except (OSError, ValueError) as err:  # UnicodeDecodeError is a ValueError
        why = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        raise ScenarioError(
            [Diagnostic("io", "error", f"cannot read {file}: {why}", Span(file, 1, 1, 1, 2))]
        ) from None
    r = Reader(file, text)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        m = re.search(r"\(at line (\d+), column (\d+)\)", str(err))
        line, col = (int(m.group(1)), int(m.group(2))) if m else (1, 1)
        msg = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(err))
        raise ScenarioError(
            [
                Diagnostic(
                    "scenario",
                    "error",
                    f"not valid TOML: {msg}",
                    Span(file, line, col, line, col + 1),
                )
            ],
            {file: text},
        ) from None
    for key in data:
        if key not in TOP_KEYS:
            r.error(f"unknown key `{key}`", key, hint=did_you_mean(key, TOP_KEYS))
    rel = data.get("ruleset")
    if not isinstance(rel, str) or not rel.strip() or "\0" in rel:
        r.error("`ruleset` must name the ruleset file, relative to the scenario", "ruleset")
        raise ScenarioError(r.problems, {file: text})
    ruleset, rules_text, why = read_ruleset(Path(path).parent / rel)
    if rules_text is None:
        shown = rel if str(ruleset) == rel else f"{rel} ({ruleset})"
        r.error(f"`ruleset`: {shown} {why}", "ruleset", hint=RULESET_HINT)
        raise ScenarioError(r.problems, {file: text})
    fe = front_end_text(rules_text, str(ruleset))
    if not fe.ok or fe.model is None:
        r.error(f"the ruleset {rel} has errors (run `rulec check {ruleset}`)", "ruleset")
        raise ScenarioError([*r.problems, *fe.diagnostics], {file: text, **fe.sources})
    model = fe.model
    if model.visibility is None:
        r.error(
            f"the ruleset {rel} has no `visibility`, so its monitors cannot know what an "
            "observer measures",
            "ruleset",
            hint="add a `visibility` declaration to it",
        )
    scenario = _read(r, data, ruleset, model)
    if r.problems:
        raise ScenarioError(r.problems, {file: text})
    return scenario, model


def _read(r: Reader, data: Mapping[str, Any], ruleset: Path, model: Model) -> Scenario:
    duration = r.number(data, "duration", None)
    if duration <= 0:
        r.error("`duration` must be positive", "duration")
    seed = data.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        r.error("`seed` must be a non-negative integer", "seed")
        seed = 0
    substeps = data.get("substeps", 20)
    if not isinstance(substeps, int) or isinstance(substeps, bool) or not 1 <= substeps <= 1000:
        r.error("`substeps` must be an integer from 1 to 1000", "substeps")
        substeps = 20
    sensing = _table(r, data, "sensing")
    _known_keys(r, sensing, {"noise"}, "sensing")
    noise = r.number(sensing, "noise", 0.0, "sensing")
    if not 0 <= noise <= MAX_COORDINATE:
        r.error(f"`noise` must be from 0 to {MAX_COORDINATE:g}, not {noise:g}", "sensing", "noise")
    agents = _agents(r, data, model)
    timing = _timing(r, model, agents)
    warnings = _noise_warning(r, noise, timing.accuracy)
    comm_range, links = _communication(r, data, {a.name for a in agents})
    desc = data.get("description", "")
    if not isinstance(desc, str):
        r.error(f"`description` must be a string, not {show(desc)}", "description")
    expect = _expect(r, _table(r, data, "expect"), {a.name for a in agents}, tuple(model.modes))
    if timing.period is not None and duration > 0:
        _check_length(r, duration, timing.period, len(agents), len(model.modes), substeps)
    faults = None
    if "faults" in data:
        names = tuple(a.name for a in agents)
        faults, late = read_faults(r, data["faults"], names, seed, timing.period, duration)
        warnings = (*warnings, *late)
    world = None
    if "world" in data:
        names = tuple(a.name for a in agents)
        step = None if timing.period is None else timing.period / substeps
        world = read_world(r, data["world"], names, seed, step)
    names = tuple(a.name for a in agents)
    resilience = None
    if "resilience" in data:
        resilience = read_resilience(r, data["resilience"], names, Path(r.file).parent)
    liars = None
    if "liars" in data:
        f = 0 if resilience is None else resilience.f
        liars, late = read_liars(r, data["liars"], names, timing.period, duration, f)
        warnings = (*warnings, *late)
    return Scenario(
        r.file,
        ruleset,
        duration,
        seed,
        substeps,
        noise,
        comm_range,
        links,
        tuple(agents),
        desc if isinstance(desc, str) else "",
        expect,
        warnings,
        faults,
        world,
        resilience,
        liars,
    )


def _known_keys(r: Reader, table: Mapping[str, Any], allowed: set[str], where: str) -> None:
    for key in table:
        if key not in allowed:
            r.error(
                f"`[{where}]`: unknown key `{key}`",
                where,
                key,
                hint=did_you_mean(key, allowed)
                or "it takes " + ", ".join(f"`{k}`" for k in sorted(allowed)),
            )


MAX_PERIODS = 10_000  # some minutes for a small team
VERDICT_NAMES = ("cooperative", "uncertain", "misbehaving", "unobserved")
EXPECT_KEYS = {"misbehaving", "verdict_seen", "never", "consensus_decided", "rounds_seen"}


MAX_COORDINATE = 1e12
"""The farthest from the origin a simulated position may be, and the largest noise σ (squared
distances stay finite)."""
MAX_WORK = 50_000_000
"""The most predicted samples a run may take: periods × observer-target pairs × modes × samples."""


@dataclass(frozen=True)
class _Timing:
    """The period every agent runs at and the accuracy of each, as its params make them."""

    period: float | None
    accuracy: Mapping[str, float]


def _timing(r: Reader, model: Model, agents: list[AgentSpec]) -> _Timing:
    """Each agent's period and accuracy, with its params: positive and finite, one period for
    all (the cooperation managers run together)."""
    from rulec import expr as ex
    from rulec.model.evaluate import Env, evaluate

    periods: dict[str, float] = {}
    accuracy: dict[str, float] = {}
    for i, a in enumerate(agents):
        values = agent_values(model, a.type, a.params)
        bad = [f"`{k}` {v}" for k, v in values.items() if not math.isfinite(v)]
        if bad:
            r.error(
                f"agent `{a.name}`: its params make {', '.join(bad)}; every parameter must be "
                "finite",
                f"agent#{i}",
                "params",
            )
            continue
        env = Env(values)
        for word, e, into in (
            ("period", model.period, periods),
            ("accuracy", model.accuracy, accuracy),
        ):
            v = float(evaluate(e, env))
            if math.isfinite(v) and v > 0:
                into[a.name] = v
            else:
                r.error(
                    f"agent `{a.name}`: its params make `{word}` {v:g} (`{word} "
                    f"{ex.unparse(e)}`, line {e.span.line if e.span else 1} of the ruleset); "
                    "it must be positive and finite",
                    f"agent#{i}",
                    "params",
                )
    first = next(iter(periods.items()), None)
    for name, v in periods.items():
        if first is not None and not math.isclose(v, first[1], rel_tol=1e-9):
            i = next(k for k, a in enumerate(agents) if a.name == name)
            r.error(
                f"agent `{name}`: its period is {v:g} s, agent `{first[0]}`'s {first[1]:g} s; "
                "all agents must share one period",
                f"agent#{i}",
                "params",
            )
            return _Timing(None, accuracy)
    return _Timing(first[1] if first else None, accuracy)


def _noise_warning(
    r: Reader, noise: float, accuracy: Mapping[str, float]
) -> tuple[Diagnostic, ...]:
    """A warning when measurement noise alone can push a path out of the accuracy."""
    worst = 2 * 3 * noise * math.sqrt(2)  # start point and one sample, 3σ each, 2-D
    acc = min(accuracy.values(), default=math.inf)
    if worst <= acc:
        return ()
    msg = (
        f"noise {noise:g} gives measured paths up to {worst:.3g} (3σ at the start and at a "
        f"sample) from the truth, more than the accuracy {acc:g}: expect false alarms"
    )
    hint = f"keep the noise at most {acc / (6 * math.sqrt(2)):.3g}, or raise the accuracy"
    return (Diagnostic("scenario", "warning", msg, r.where("sensing", "noise"), hint),)


def _check_length(
    r: Reader, duration: float, period: float, agents: int, modes: int, substeps: int
) -> None:
    """The run must hold a whole period, and at most MAX_PERIODS of them and MAX_WORK samples."""
    if duration < period:
        r.error(f"`duration` {duration:g} s is shorter than one period ({period:g} s)", "duration")
        return
    periods = duration / period
    if periods > MAX_PERIODS:
        r.error(
            f"`duration` {duration:g} s is {periods:.3g} periods of {period:g} s; at "
            f"most {MAX_PERIODS} are simulated",
            "duration",
        )
        return
    pairs = max(1, agents * (agents - 1))
    work = math.floor(periods + 1e-9) * pairs * modes * (substeps + 1)
    if work > MAX_WORK:
        r.error(
            f"the run is too large: {math.floor(periods + 1e-9)} periods × {pairs} "
            f"observer-target pairs × {modes} modes × {substeps + 1} samples = {work:.3g} "
            f"predicted samples; at most {MAX_WORK:.3g} are simulated",
            "duration",
            hint="shorten `duration`, or use fewer `substeps` or fewer agents",
        )


def _expect(
    r: Reader, raw: Mapping[str, Any], names: set[str], modes: tuple[str, ...]
) -> dict[str, Any]:
    """The `[expect]` table, checked: agent names exist, verdict names are verdicts."""
    _known_keys(r, raw, EXPECT_KEYS, "expect")
    out: dict[str, Any] = {}
    mis = raw.get("misbehaving", None)
    if mis is not None:
        ok = isinstance(mis, dict) and all(
            isinstance(v, list) and all(isinstance(o, str) for o in v) for v in mis.values()
        )
        if not ok:
            r.error(
                "`misbehaving` must map target names to lists of observer names",
                "expect",
                "misbehaving",
            )
        else:
            for who in [*mis, *(o for v in mis.values() for o in v)]:
                _agent_name(r, who, names, "misbehaving")
            out["misbehaving"] = mis
    shapes = {"verdict_seen": 3, "never": 3, "consensus_decided": 4, "rounds_seen": 2}
    for key, width in shapes.items():
        if key not in raw:
            continue
        rows = raw[key]
        if not isinstance(rows, list) or not all(
            isinstance(x, list) and len(x) == width for x in rows
        ):
            r.error(f"`{key}` must be a list of {width}-item lists", "expect", key)
            continue
        for row in rows:
            _expect_row(r, key, row, names)
        out[key] = rows
    return out


def _expect_row(r: Reader, key: str, row: list[Any], names: set[str]) -> None:
    if key == "rounds_seen":
        _agent_name(r, row[0], names, key)
        if not isinstance(row[1], int) or isinstance(row[1], bool) or row[1] < 0:
            r.error(f"`{key}`: the number of rounds must be an integer >= 0", "expect", key)
        return
    for who in row[:2]:
        _agent_name(r, who, names, key)
    for verdict in row[2:]:
        if not isinstance(verdict, str) or verdict not in VERDICT_NAMES:
            r.error(
                f"`{key}`: unknown verdict {show(verdict)}",
                "expect",
                key,
                hint=did_you_mean(str(verdict), VERDICT_NAMES),
            )


def _agent_name(r: Reader, who: Any, names: set[str], key: str) -> None:
    if not isinstance(who, str):
        r.error(f"`{key}`: an agent name must be a string, not {show(who)}", "expect", key)
    elif who not in names:
        r.error(
            f"`{key}`: unknown agent {show(who)}",
            "expect",
            key,
            hint=did_you_mean(who, names),
        )


def _table(r: Reader, data: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    value = data.get(key, {})
    if not isinstance(value, dict):
        r.error(f"`{key}` must be a table", key)
        return {}
    return value


def _communication(
    r: Reader, data: Mapping[str, Any], names: set[str]
) -> tuple[float | None, tuple[tuple[str, str], ...] | None]:
    if "communication" not in data:
        return None, ()  # no table: the robots do not communicate
    comm = _table(r, data, "communication")
    _known_keys(r, comm, {"range", "links"}, "communication")
    if "links" in comm and "range" in comm:
        r.error("give either `range` or `links`, not both", "communication", "links")
    if "links" in comm:
        links = comm["links"]
        ok = isinstance(links, list) and all(
            isinstance(x, list) and len(x) == 2 and all(isinstance(n, str) for n in x)
            for x in links
        )
        if not ok:
            r.error("`links` must be a list of pairs of agent names", "communication", "links")
            return None, ()
        for a, b in links:
            for n in (a, b):
                if n not in names:
                    r.error(
                        f"link names unknown agent `{n}`",
                        "communication",
                        "links",
                        hint=did_you_mean(n, names),
                    )
        return None, tuple((a, b) for a, b in links)
    rng = r.number(comm, "range", math.inf, "communication")
    if rng < 0:
        r.error(f"`range` must be zero or positive, not {rng:g}", "communication", "range")
    return rng, None


def _agents(r: Reader, data: Mapping[str, Any], model: Model) -> list[AgentSpec]:
    raw = data.get("agent", [])
    if not isinstance(raw, list) or not raw:
        r.error("the scenario needs at least one `[[agent]]`", "agent")
        return []
    out: list[AgentSpec] = []
    seen: set[str] = set()
    for i, entry in enumerate(raw):
        if not isinstance(entry, dict):
            r.error("each `[[agent]]` must be a table", "agent")
            continue
        spec = _agent(r, entry, i, model)
        if spec.name in seen:
            r.error(f"two agents are named `{spec.name}`", f"agent#{i}", "name")
        seen.add(spec.name)
        out.append(spec)
    return out


AGENT_KEYS = {"name", "type", "state", "params", "behavior", "behaviour", "mode"}


def _agent(r: Reader, entry: Mapping[str, Any], index: int, model: Model) -> AgentSpec:
    name = entry.get("name", f"A{index + 1}")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.-]{1,40}", name):
        r.error(
            "an agent's `name` must be 1 to 40 letters, digits, `_`, `.` or `-`",
            f"agent#{index}",
            "name",
        )
        name = f"A{index + 1}"
    at = (f"agent#{index}", "name") if "name" in entry else (f"agent#{index}",)
    for key in entry:
        if key not in AGENT_KEYS:
            r.error(
                f"agent `{name}`: unknown key `{key}`", *at, key, hint=did_you_mean(key, AGENT_KEYS)
            )
    typ = entry.get("type", DEFAULT_AGENT)
    if not isinstance(typ, str):
        r.error(
            f"agent `{name}`: `type` must be the name of an agent type, not {show(typ)}",
            *at,
            "type",
            hint="one of " + ", ".join(f'"{t}"' for t in model.agents),
        )
        typ = DEFAULT_AGENT
    elif typ not in model.agents:
        r.error(
            f"agent `{name}`: unknown agent type `{typ}`",
            *at,
            "type",
            hint=did_you_mean(str(typ), model.agents),
        )
        typ = DEFAULT_AGENT
    state = _values(r, entry.get("state", {}), model.state_names, f"agent `{name}`: state", at)
    _missing_states(r, entry, state, model, name, at)
    params = _values(r, entry.get("params", {}), tuple(model.params), f"agent `{name}`: params", at)
    mode = entry.get("mode")
    if mode is not None and not isinstance(mode, str):
        r.error(
            f"agent `{name}`: `mode` must be the name of a mode, not {show(mode)}",
            *at,
            "mode",
            hint="one of " + ", ".join(f'"{m}"' for m in model.modes),
        )
        mode = None
    elif mode is not None and mode not in model.modes:
        r.error(
            f"agent `{name}`: unknown mode `{mode}`",
            *at,
            "mode",
            hint=did_you_mean(str(mode), model.modes),
        )
        mode = None
    if "behavior" in entry and "behaviour" in entry:
        r.error(f"agent `{name}`: give `behavior` or `behaviour`, not both", *at, "behaviour")
    key = "behavior" if "behavior" in entry or "behaviour" not in entry else "behaviour"
    beh = entry.get(key, {"kind": "cooperative"})
    _check_requires(r, model, typ, params, name, at)
    behaviour = read_behaviour(r, beh, tuple(model.modes), name, (*at, key), MAX_PERIODS)
    return AgentSpec(name, typ, state, params, mode, behaviour, r.where(f"agent#{index}").line)


def _missing_states(
    r: Reader,
    entry: Mapping[str, Any],
    state: Mapping[str, float],
    model: Model,
    name: str,
    at: tuple[str, ...],
) -> None:
    """Every state of the ruleset needs a start value: one that is not given is an error, never
    a silent 0 (LANGUAGE.md §6)."""
    raw = entry.get("state", {})
    if not isinstance(raw, dict):
        return  # already said: not a table
    given = {k[:-4] if k.endswith("_deg") else k for k in raw}  # a bad value is said already
    missing = [s for s in model.state_names if s not in state and s not in given]
    if not missing:
        return
    listed = ", ".join(f"`{s}`" for s in missing)
    example = ", ".join(f"{s} = {state.get(s, 0.0):g}" for s in model.state_names)
    r.error(
        f"agent `{name}`: no start value for state {listed}; every state of the ruleset "
        f"({', '.join(model.state_names)}) needs one",
        *at,
        *(("state",) if "state" in entry else ()),
        hint=f"give them all, e.g. state = {{ {example} }}",
    )


def agent_values(model: Model, typ: str, overrides: Mapping[str, float]) -> dict[str, float]:
    """An agent type's parameter values with scenario overrides; dependent ones recomputed."""
    from rulec.model.evaluate import Env, evaluate

    fixed = {**model.agents[typ].overrides, **overrides}
    values: dict[str, float] = {}
    for name, param in model.params.items():  # dependency order
        values[name] = fixed[name] if name in fixed else float(evaluate(param.expr, Env(values)))
    return values


def _check_requires(
    r: Reader,
    model: Model,
    typ: str,
    params: Mapping[str, float],
    name: str,
    at: tuple[str, ...],
) -> None:
    """The ruleset's `require` constraints must hold for the agent's parameters."""
    from rulec import expr as ex
    from rulec.model.evaluate import Env, evaluate

    if not params:
        return
    values = agent_values(model, typ, params)
    for req in model.requires:
        if not evaluate(req.expr, Env(values)):
            names = dict.fromkeys(p.name for p in ex.refs(req.expr, "param"))  # once each
            shown = ", ".join(f"{n} = {values[n]:g}" for n in names)
            r.error(
                f"agent `{name}`: its params break `require {ex.unparse(req.expr)}` "
                f"({shown}, line {req.span.line} of the ruleset)",
                *at,
                "params",
            )


def _values(
    r: Reader, raw: Any, allowed: tuple[str, ...], what: str, at: tuple[str, ...]
) -> dict[str, float]:
    """A table of numbers; keys ending in `_deg` are converted to radians."""
    if not isinstance(raw, dict):
        r.error(f"{what} must be a table of numbers", *at)
        return {}
    out: dict[str, float] = {}
    for key, value in raw.items():
        base, scale = (key[:-4], math.pi / 180) if key.endswith("_deg") else (key, 1.0)
        if base in out:
            r.error(f"{what}: `{base}` is given twice (with and without `_deg`)", *at, key)
            continue
        if base not in allowed:
            r.error(f"{what}: unknown name `{base}`", *at, key, hint=did_you_mean(base, allowed))
            continue
        if isinstance(value, bool) or not isinstance(value, int | float) or not finite(value):
            r.error(f"{what}: `{key}` must be a finite number, not {show(value)}", *at, key)
            continue
        out[base] = float(value) * scale
    return out
