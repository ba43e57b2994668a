"""``rulec init NAME``: a folder with a first ruleset and a scenario, ready for ``rulec check``,
``rulec test`` and ``rulec simulate`` (docs/CLI.md).

The ruleset has one of each construct of the language; the scenario makes one of its two robots
misbehave and expects the other to flag it. A folder that holds anything is never written into.
"""

from __future__ import annotations

import keyword
import re
from pathlib import Path

from rulec.syntax.fmt import format_text
from rulec.syntax.parser import KEYWORDS


class InitError(Exception):
    """The folder cannot be made (exists and is not empty, is a file, cannot be written)."""


RULES = """\
ruleset @NAME@ "Two rovers that keep out of each other's way"

# A first ruleset, made by `rulec init`: one of each construct of the language (docs/LANGUAGE.md).
# From this folder:
#   rulec check @FILE@.rules      static checks, then Z3: no error, no warning, 2 properties proved
#   rulec test @FILE@.rules       the test blocks below, against the generated monitor
#   rulec simulate @FILE@.toml    two rovers with a monitor each; the report is out/report.html

# Parameters: named constants, with units (inside, everything is metres, seconds, radians).
param v = 2 m/s                   # cruising speed
param omega = 30 deg/s            # turn rate while avoiding
param d_alert = 15 m              # someone ahead closer than this: turn away
param d_clear = 25 m              # nobody closer than this: the way is clear again
param reach = 100 m               # how far a rover senses the others
require 0 m < d_alert < d_clear <= reach   # assumed by the checker, checked for every agent

period 1 s                        # the rules are applied once a period
accuracy 0.1 m                    # how far a measured path may stray from the predicted one

state x, y, psi                   # position and heading: the continuous state
input turn in {0, -omega}         # set by the mode's law
pose x, y heading psi             # regions are drawn around this position, facing psi
dynamics {
  der x = v * cos(psi)
  der y = v * sin(psi)
  der psi = turn
}

# Regions: areas around the rover; each is true when another rover is in it.
region front  = sector(range 0 m .. d_alert, bearing -45 deg .. 45 deg)
region around = disc(radius d_clear)

# Events: what the rules react to, formulas of the regions (and of the rover's own state).
event close = front
event clear = not around

# Modes and their laws: what the rover does in each.
mode Cruise initial { turn = 0 }
mode Avoid          { turn = -omega }   # turn right, as long as someone is around

# Rules: when to change mode.
rule Cruise -> Avoid  when close
rule Avoid  -> Cruise when clear

# What an observer can measure: everything within its sensor's range.
visibility { sensor range reach }

# An agent type: the same rules with other parameter values.
agent Fast { v = 3 m/s, omega = 45 deg/s }

# Tests: one step of the rules, run by `rulec test`.
test "someone ahead: avoid" { mode Cruise see front expect Avoid }
test "someone around but not ahead: keep avoiding" { mode Avoid see around expect Avoid }
test "the way is clear: cruise again" { mode Avoid expect Cruise }
test "a fast rover avoids too" { agent Fast mode Cruise see front, around expect Avoid }

# Properties: proved (or refuted with a run) by `rulec check`.
property avoids: always (close implies not in Cruise)
property returns: always (clear implies within 1 periods in Cruise)
"""

SCENARIO = """\
# A scenario for `rulec simulate`: two rovers of the ruleset head-on. A follows the rules and turns
# away when B comes close ahead; B is stuck in Cruise, against the rules. A's monitor flags B, and
# nobody flags A.
ruleset = "@FILE@.rules"            # relative to this file
description = "Two rovers head-on: A gives way, B does not, and A flags B."
duration = 30.0                   # seconds: 30 periods
seed = 1                          # of the measurement noise
substeps = 20                     # samples of a path per period

[sensing]
noise = 0.005                     # std-dev of a measured position (m), well within the accuracy

[communication]
range = 200.0                     # rovers closer than this share what they sense

[[agent]]
name = "A"
state = { x = 0.0, y = 0.0, psi_deg = 0 }

[[agent]]
name = "B"
type = "Fast"                     # an agent type of the ruleset
state = { x = 80.0, y = 1.0, psi_deg = 180 }
behavior = { kind = "stuck", mode = "Cruise", from = 0.0 }

[expect]
misbehaving = { B = ["A"] }       # B is flagged by A, and nobody else is flagged
"""


def ruleset_name(folder: str | Path) -> str:
    """A folder's name → a name of the language for its ruleset: letters, digits and ``_``, not
    starting with a digit, not a reserved word (``my-robots`` → ``my_robots``)."""
    name = re.sub(r"\W", "_", Path(folder).name, flags=re.ASCII) or "rules"
    if name[0].isdigit():
        name = "_" + name
    if name in KEYWORDS or keyword.iskeyword(name):
        name += "_rules"
    return name


def init(folder: str | Path) -> list[Path]:
    """Make ``folder`` (new, or empty) with ``NAME.rules`` and ``NAME.toml``; the files written.
    Raises InitError, before writing anything, if the folder holds anything or is a file."""
    root = Path(folder)
    if not root.name.strip() or root.name in (".", ".."):
        raise InitError(f"{folder}: name a new folder")
    if root.exists() and not root.is_dir():
        raise InitError(f"{folder}: is a file, not a folder")
    if root.is_dir() and any(root.iterdir()):
        raise InitError(
            f"{folder}: the folder is not empty; rulec init writes only into a new or empty one"
        )
    name = ruleset_name(root)
    rules = RULES.replace("@NAME@", name).replace("@FILE@", name)
    files = {
        root / f"{name}.rules": format_text(rules).text or rules,  # in `rulec fmt`'s layout
        root / f"{name}.toml": SCENARIO.replace("@FILE@", name),
    }
    try:
        root.mkdir(parents=True, exist_ok=True)
        for path, text in files.items():
            path.write_text(text, encoding="utf-8")
    except OSError as err:
        raise InitError(f"{folder}: {err.strerror or err}") from None
    return list(files)
