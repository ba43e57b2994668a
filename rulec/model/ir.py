"""The Model: the typed, resolved, immutable meaning of one ruleset.

It is the only thing the checker, the code generator and the simulator read. Expressions are
:mod:`rulec.expr` trees whose names are all :class:`~rulec.expr.Ref` leaves; comparison chains are
lowered to ``and``; ``deg`` is already converted. Parameter values are evaluated for every agent
type (``default`` included); parameter *expressions* stay available so the checker can reason
symbolically.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Literal, TypeVar

from rulec.diagnostics import Span
from rulec.expr import Expr

DEFAULT_AGENT = "default"
DEFAULT_WINDOW = 1  # periods verified together when a ruleset declares no `window`
MAX_WINDOW = 20  # the largest `window` (the hypotheses' memory grows with it)
DISTANCES = ("aligned", "hausdorff")  # what `distance` may say
DEFAULT_DISTANCE = "aligned"  # when a ruleset declares no `distance`
INTEGRATIONS = ("controlled", "reference")  # what `integration` may say
DEFAULT_INTEGRATION = "reference"  # when a ruleset declares no `integration`
Type = Literal["real", "boolean", "region", "mode"]


K = TypeVar("K")
V = TypeVar("V")


def frozen_map(items: Mapping[K, V] | None = None) -> Mapping[K, V]:
    """A read-only view of a copy of ``items``, preserving order."""
    return MappingProxyType(dict(items or {}))


@dataclass(frozen=True)
class Param:
    """A parameter: its default value, an expression over the parameters before it."""

    name: str
    expr: Expr
    span: Span


@dataclass(frozen=True)
class AgentType:
    """A named set of parameter values: the defaults with the type's overrides applied."""

    name: str
    overrides: Mapping[str, float]
    values: Mapping[str, float]
    span: Span | None


@dataclass(frozen=True)
class Require:
    """A condition every agent type's parameter values must meet."""

    expr: Expr  # over params only
    span: Span


@dataclass(frozen=True)
class State:
    """A state variable of the dynamics."""

    name: str
    span: Span


@dataclass(frozen=True)
class Input:
    """An input of the dynamics: the value a mode's law gives it."""

    name: str
    domain: tuple[Expr, ...] | None  # constant expressions, if the domain is finite
    span: Span
    range: tuple[Expr, Expr] | None = None  # constant bounds, if the domain is an interval


@dataclass(frozen=True)
class Pose:
    """Where the agent is: x, y, heading (radians) and, if declared, its altitude."""

    x: Expr
    y: Expr
    heading: Expr
    span: Span
    altitude: Expr | None = None


@dataclass(frozen=True)
class Let:
    """A named expression over the parameters, states and earlier lets."""

    name: str
    expr: Expr  # over params, states and earlier lets
    span: Span


@dataclass(frozen=True)
class Sector:
    """Annular sector: ``r0 <= |p| < r1`` and bearing in ``[b0, b1)`` degrees (may wrap)."""

    r0: Expr
    r1: Expr
    b0: Expr
    b1: Expr


@dataclass(frozen=True)
class Disc:
    """``|p| < radius`` in the body frame."""

    radius: Expr


@dataclass(frozen=True)
class Box:
    """``a0 <= ahead < a1`` and ``l0 <= left < l1`` in the body frame."""

    a0: Expr
    a1: Expr
    l0: Expr
    l1: Expr


Shape = Sector | Disc | Box
Quantity = Literal["height", "course"]


@dataclass(frozen=True)
class Filter:
    """An occupant filter: a quantity of the occupant relative to the target in ``[lo, hi)``.

    ``height``: the occupant's altitude minus the target's (the pose's unit). ``course``: the
    occupant's heading minus the target's, in degrees in [0, 360); the interval wraps as a
    bearing interval does (``b1 - b0 >= 360`` is every course, ``b0 == b1`` none)."""

    quantity: Quantity
    lo: Expr  # constant
    hi: Expr  # constant
    span: Span


@dataclass(frozen=True)
class Region:
    """A shape in the body frame, and the filters an occupant must also pass (LANGUAGE.md §3)."""

    name: str
    index: int
    shape: Shape  # constant expressions (params only)
    span: Span
    filters: tuple[Filter, ...] = ()

    def filter(self, quantity: Quantity) -> Filter | None:
        """The region's filter of that quantity, if it has one."""
        return next((f for f in self.filters if f.quantity == quantity), None)


@dataclass(frozen=True)
class Event:
    """A detector condition c_l: a boolean expression over regions, own state and other events."""

    name: str
    expr: Expr
    span: Span


@dataclass(frozen=True)
class Mode:
    """A mode: whether it is initial, and the law it gives each input."""

    name: str
    initial: bool
    decoder: Mapping[str, Expr]  # input name → feedback law over params, states, lets
    span: Span
    assign_spans: Mapping[str, Span] = field(default_factory=frozen_map)
    # input name → (lo, hi) for the inputs the mode bounds by an interval (a set-valued law): the
    # input may take any value of [lo, hi] at every instant; ``decoder`` holds their midpoint,
    # the nominal law (what ``simulate`` flies)
    bounds: Mapping[str, tuple[Expr, Expr]] = field(default_factory=frozen_map)

    @property
    def set_valued(self) -> bool:
        return bool(self.bounds)


@dataclass(frozen=True)
class Rule:
    """One written rule. ``sources`` is every mode it leaves (all but ``target`` for ``*``)."""

    index: int
    sources: tuple[str, ...]
    wildcard: bool
    target: str
    guard: Expr
    span: Span
    guard_span: Span


@dataclass(frozen=True)
class SensorVisibility:
    """The observer sees what lies within its sensor's range and field of view."""

    range: Expr  # constant
    fov: Expr | None  # constant, radians; None for all around
    span: Span


@dataclass(frozen=True)
class TableVisibility:
    """The observer sees the regions a table lists for where it is."""

    rows: Mapping[str, frozenset[str]]  # region of the target in which the observer is → visible
    span: Span


Visibility = SensorVisibility | TableVisibility


@dataclass(frozen=True)
class Test:
    """A test of the ruleset: the mode expected after ``mode`` with these sub-events and states."""

    description: str
    agent: str
    mode: str
    see: frozenset[str]
    state: Mapping[str, Expr]  # constant expressions; states not given are 0
    expect: str
    span: Span


@dataclass(frozen=True)
class Property:
    """A property ``always EXPR`` to prove of the automaton."""

    name: str
    expr: Expr  # events, regions, `in MODE`, next(...)
    span: Span


@dataclass(frozen=True)
class Model:
    """A ruleset analysed, its names resolved: what the checker and the generator read."""

    name: str
    description: str
    file: str
    source_sha256: str
    params: Mapping[str, Param]  # in dependency order
    agents: Mapping[str, AgentType]  # "default" first
    requires: tuple[Require, ...]
    period: Expr
    accuracy: Expr
    states: tuple[State, ...]
    inputs: tuple[Input, ...]
    pose: Pose
    dynamics: Mapping[str, Expr]  # state → derivative, in state order
    lets: Mapping[str, Let]  # in dependency order
    regions: Mapping[str, Region]  # in declaration order
    events: Mapping[str, Event]  # in dependency order
    event_order: tuple[str, ...]  # declaration order
    modes: Mapping[str, Mode]  # in declaration order
    initial_mode: str
    rules: tuple[Rule, ...]
    visibility: Visibility | None
    tests: tuple[Test, ...]
    properties: tuple[Property, ...]
    window: int = DEFAULT_WINDOW  # the periods verified together (LANGUAGE.md §4.9)
    distance: str = DEFAULT_DISTANCE  # how predicted and measured paths are compared
    integration: str = DEFAULT_INTEGRATION  # how the predictions are integrated (§4 item 4)

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.states)

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(i.name for i in self.inputs)

    @property
    def mode_names(self) -> tuple[str, ...]:
        return tuple(self.modes)

    @property
    def region_names(self) -> tuple[str, ...]:
        return tuple(self.regions)

    def filters(self, quantity: Quantity) -> bool:
        """Some region filters its occupants by this quantity."""
        return any(r.filter(quantity) is not None for r in self.regions.values())

    def rules_from(self, mode: str) -> tuple[Rule, ...]:
        """The rules that may fire in ``mode``, in source order."""
        return tuple(r for r in self.rules if mode in r.sources)

    def values(self, agent: str = DEFAULT_AGENT) -> Mapping[str, float]:
        """Parameter values of an agent type."""
        return self.agents[agent].values
