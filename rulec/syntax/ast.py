"""The abstract syntax tree of a ruleset: one frozen node per declaration, each with its span.

The AST says what was written, nothing more: names are unresolved and nothing is checked. Only the
analysis stage (``rulec.model``) reads it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from rulec.diagnostics import Span
from rulec.expr import Expr


@dataclass(frozen=True, slots=True)
class Ident:
    """A name as written, with its span."""

    name: str
    span: Span = field(compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class Node:
    """A node of the syntax tree: where it was written (not compared)."""

    span: Span = field(compare=False, repr=False)


@dataclass(frozen=True, slots=True)
class ParamItem(Node):
    """``NAME = EXPR`` in a ``param`` declaration."""

    name: Ident
    value: Expr


@dataclass(frozen=True, slots=True)
class Require(Node):
    """``require EXPR``: a condition on the parameters."""

    expr: Expr


@dataclass(frozen=True, slots=True)
class Period(Node):
    """``period EXPR``: the monitoring period."""

    expr: Expr


@dataclass(frozen=True, slots=True)
class Accuracy(Node):
    """``accuracy EXPR``: the tolerance of the verification."""

    expr: Expr


@dataclass(frozen=True, slots=True)
class Window(Node):
    """`window N`: the number of periods verified together (text of the number as written)."""

    value: str


@dataclass(frozen=True, slots=True)
class Distance(Node):
    """`distance NAME`: how a predicted path is compared with the measured one."""

    name: Ident


@dataclass(frozen=True, slots=True)
class Integration(Node):
    """`integration NAME`: how the monitors integrate their predictions."""

    name: Ident


@dataclass(frozen=True, slots=True)
class StateDecl(Node):
    """``state NAME, ...``."""

    names: tuple[Ident, ...]


@dataclass(frozen=True, slots=True)
class InputDecl(Node):
    """``input NAME [in {EXPR, ...}]`` or ``input NAME in LO .. HI``."""

    name: Ident
    domain: tuple[Expr, ...] | None
    range: tuple[Expr, Expr] | None = None  # `input NAME in LO .. HI`: a continuous domain


@dataclass(frozen=True, slots=True)
class Pose(Node):
    """``pose X, Y heading H [altitude A]``: the pose as a function of the state."""

    x: Expr
    y: Expr
    heading: Expr
    altitude: Expr | None = None


@dataclass(frozen=True, slots=True)
class Der(Node):
    """``der NAME = EXPR`` in ``dynamics``."""

    state: Ident
    expr: Expr


@dataclass(frozen=True, slots=True)
class Dynamics(Node):
    """``dynamics { der ... }``."""

    equations: tuple[Der, ...]


@dataclass(frozen=True, slots=True)
class Let(Node):
    """``let NAME = EXPR``."""

    name: Ident
    expr: Expr


@dataclass(frozen=True, slots=True)
class Sector(Node):
    """``sector(range R0 .. R1, bearing B0 .. B1)``."""

    r0: Expr
    r1: Expr
    b0: Expr
    b1: Expr


@dataclass(frozen=True, slots=True)
class Disc(Node):
    """``disc(radius R)``."""

    radius: Expr


@dataclass(frozen=True, slots=True)
class Box(Node):
    """``box(ahead A0 .. A1, left L0 .. L1)``."""

    a0: Expr
    a1: Expr
    l0: Expr
    l1: Expr


Shape = Sector | Disc | Box


@dataclass(frozen=True, slots=True)
class OccupantFilter(Node):
    """``height LO .. HI`` or ``course LO .. HI`` after a region's shape."""

    quantity: Literal["height", "course"]
    lo: Expr
    hi: Expr


@dataclass(frozen=True, slots=True)
class RegionDecl(Node):
    """``region NAME = SHAPE FILTER*``."""

    name: Ident
    shape: Shape
    filters: tuple[OccupantFilter, ...] = ()


@dataclass(frozen=True, slots=True)
class EventDecl(Node):
    """``event NAME = EXPR``."""

    name: Ident
    expr: Expr


@dataclass(frozen=True, slots=True)
class Assign(Node):
    """``NAME = EXPR`` in a mode, an agent or a test's state."""

    name: Ident
    expr: Expr


@dataclass(frozen=True, slots=True)
class Bound(Node):
    """``NAME in LO .. HI`` in a mode: the input may take any value of the interval."""

    name: Ident
    lo: Expr
    hi: Expr


@dataclass(frozen=True, slots=True)
class ModeDecl(Node):
    """``mode NAME [initial] { ASSIGN | BOUND ... }``."""

    name: Ident
    initial: bool
    assigns: tuple[Assign | Bound, ...]


@dataclass(frozen=True, slots=True)
class RuleDecl(Node):
    """``rule SOURCE -> TARGET when GUARD`` (SOURCE ``*``: None)."""

    source: Ident | None  # None for `*`
    source_span: Span = field(compare=False, repr=False)
    target: Ident = field(kw_only=True)
    guard: Expr = field(kw_only=True)


@dataclass(frozen=True, slots=True)
class SensorVisibility(Node):
    """``visibility { sensor range R [fov F] }``."""

    range: Expr
    fov: Expr | None


@dataclass(frozen=True, slots=True)
class TableRow(Node):
    """``from REGION sees NAME, ...`` in a visibility table."""

    region: Ident
    sees: tuple[Ident, ...]


@dataclass(frozen=True, slots=True)
class TableVisibility(Node):
    """A visibility table: its ``from ... sees ...`` rows."""

    rows: tuple[TableRow, ...]


@dataclass(frozen=True, slots=True)
class AgentDecl(Node):
    """``agent NAME { ASSIGN ... }``: an agent type's parameter values."""

    name: Ident
    assigns: tuple[Assign, ...]


@dataclass(frozen=True, slots=True)
class TestDecl(Node):
    """``test "DESCRIPTION" { [agent A] mode M [see ...] [state ...] expect N }``."""

    description: str
    agent: Ident | None
    mode: Ident
    see: tuple[Ident, ...]
    state: tuple[Assign, ...]
    expect: Ident


@dataclass(frozen=True, slots=True)
class PropertyDecl(Node):
    """``property NAME: always EXPR``."""

    name: Ident
    expr: Expr


Decl = (
    ParamItem
    | Require
    | Period
    | Accuracy
    | Window
    | Distance
    | Integration
    | StateDecl
    | InputDecl
    | Pose
    | Dynamics
    | Let
    | RegionDecl
    | EventDecl
    | ModeDecl
    | RuleDecl
    | SensorVisibility
    | TableVisibility
    | AgentDecl
    | TestDecl
    | PropertyDecl
)


@dataclass(frozen=True, slots=True)
class Ruleset(Node):
    """A whole file: ``ruleset NAME ["DESCRIPTION"]`` and its declarations."""

    name: Ident
    description: str
    decls: tuple[Decl, ...]
    file: str
