"""Code generation: Model → a Python package that monitors the ruleset (numpy + rulec.runtime).

Stages: :func:`generate` (Model → {file name: text}, via :mod:`~rulec.codegen.generate`'s
contexts and :mod:`~rulec.codegen.render`'s templates), :func:`write` (→ files in a directory),
:func:`compile_file` (ruleset file → package directory). The package imports only numpy and
``rulec.runtime``; it never imports the compiler.

The generated package, for ruleset ``x`` (``m = rulec.load_monitor("rulesets/x.rules")``):

Scalar layer (LANGUAGE.md §8): ``m.MODES``, ``m.REGIONS``, ``m.EVENTS`` (tuples of names);
``m.events(subevents, state, agent)`` → {event: bool}; ``m.step(mode, subevents, state, agent)`` →
next mode; ``m.successors(modes, subevents, state, agent)`` → frozenset of modes (a sub-event or a
state may be None: unknown); ``m.simulate(mode, state, agent)`` → (substeps+1, n_states).

Vectorised core, ``m.core`` and ``m.predictor``. Leading axes ``...`` (or B) are the batch (agents,
or observer–target pairs); a batch may mix agent types through its parameter rows. NP params, NS
states, NU inputs, NR regions, NE events, NX own-state conditions (``core.CONDITIONS``), NG
guards (one per rule), NM modes, K agents around, N samples per period::

    core.PARAMS (n_agent_types, NP)        core.param_rows(agents (B,)) -> (B, NP)
    core.param_row(agent="default", overrides=None) -> (NP,)   dependent params recomputed
    core.period(P), core.accuracy(P) -> (...)
    core.in_regions(rel (..., REL_COLUMNS), P (..., NP)) -> (..., NR) bool
        rel = (ahead, left[, course[, up]]), rulec.runtime.geometry.relative(pose, others)
    core.in_shapes(rel, P, brg=None) -> (..., NR)      the shapes alone
    core.occupant_filters(rel, P) -> (passes (..., NR), known (..., NR))   height, course
    core.region_distances(rel, P, brg=None) -> (..., NR)   distance to each shape's boundary
        brg: the points' geometry.bearing(rel), if the caller has it (core.SECTORS: read at all)
    core.region_max_distances(o (..., 2), P) -> (..., NR)
    core.subevents(pose (B, PC), others (B, K, c), others_mask (B, K), P (B, NP)) -> (B, NR)
        others: positions (c = 2) or poses (x, y, heading[, altitude]), as the filters need
    core.conditions(Q (..., NS), P) -> (..., NX) bool
    core.conditions_known(Q_known (..., NS)) -> (..., NX) bool
    core.encode(S (..., NR), Q, P) -> (..., NE) bool                  the encoder φ
    core.guards(S, Q, P) -> (..., NG) bool
    core.delta(mode (...) int, G (..., NG)) -> (...) int             first enabled rule wins
    core.step(mode, S, Q, P) -> (...) int
    core.decode(mode, Q, P) -> (..., NU)     core.dynamics(Q, U, P) -> (..., NS)
    core.deriv(mode, Q, P) -> (..., NS)
    core.simulate(mode (...), Q0 (..., NS), P, substeps=20) -> (..., substeps+1, NS)   RK4
    core.pose(Q, U, P) -> (..., PC)          core.pose_in_mode(mode, Q, P) -> (..., PC)
        PC = core.POSE_COLUMNS: x, y, heading[, altitude]
    core.visibility(target_pose (..., PC), P_target, observer_pose (..., PC), P_observer,
                    margin=0.0) -> V (..., NR) bool
    core.footprint(P_observer) -> (R (...), fov (...))   sensor range, field of view
    core.measurable(observer_pose, P_observer, target_pose, P_target, xy (..., K, 2)) -> (..., K)
    core.lower(target_pose (B, PC), P_target, V (B, NR), xy (B, K, c), mask (B, K), margin)
        -> (x (B, NR), exact (B, NR))
    predictor.successors(M (B, NM), S_val (B, NR), S_known (B, NR), X_val (B, NX),
                         X_known (B, NX)) -> (possible (B, NM), forced (B, NM))
    predictor.successors_q(M, S_val, S_known, Q (B, NS), Q_known (B, NS), P) -> same
    core.predict(M (B, NM), Q0 (B, NS), P (B, NP), substeps=20) -> (B, NM, substeps+1, 2)
    core.verify(M, Q0, P, measured_xy (B, N, 2)) -> (within (B, NM), distance (B, NM))

``possible`` is exact (LANGUAGE.md §4.8): every mode some completion of the unknowns makes δ
choose, and no other (see :mod:`rulec.codegen.logic` for the algorithm and its proof).
``forced``: δ's choice from some mode of M under every completion, for the verdict
(:func:`rulec.runtime.verify.verdict`).
"""

from __future__ import annotations

import os
from pathlib import Path, PurePath

from rulec.codegen.generate import Source, contexts
from rulec.model.ir import Model

FILES = {
    "__init__.py": "__init__.py.j2",
    "core.py": "core.py.j2",
    "predictor.py": "predictor.py.j2",
    "scalar.py": "scalar.py.j2",
}


def display_path(path: str | Path, root: str | Path | None = None) -> str:
    """How generated code names a source file: relative POSIX, never absolute.

    Relative to ``root`` (default: the working directory) when the file is under it, else the
    bare file name.
    """
    p = Path(path)
    if not p.is_absolute():
        return PurePath(os.path.normpath(p)).as_posix()
    base = Path(root) if root is not None else Path.cwd()
    try:
        return p.resolve().relative_to(base.resolve()).as_posix()
    except ValueError:
        return p.name


def generate(model: Model, source_path: str | None = None) -> dict[str, str]:
    """Model → {file name: Python source} of its monitor package."""
    from rulec.codegen.render import render  # here: check imports the logic, not jinja2

    src = Source(source_path or display_path(model.file), model.source_sha256)
    ctx = contexts(model, src)
    return {name: render(template, ctx[template]) for name, template in FILES.items()}


GENERATED_MARK = "Generated by rulec"


class OutputError(Exception):
    """The output folder cannot take a monitor package (it holds something else)."""


def check_output(files: dict[str, str], out_dir: str | Path) -> None:
    """Refuse to write into a file, or into a folder that holds anything but a rulec package."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out} exists and is not a folder")
    if not out.is_dir():
        return
    for entry in out.iterdir():
        if entry.name == "__pycache__":
            continue
        ours = entry.name in files and entry.is_file()
        if not ours or GENERATED_MARK not in entry.read_text(encoding="utf-8", errors="replace"):
            raise OutputError(
                f"{out} holds {entry.name}, which is not part of a monitor package rulec "
                "generated; choose an empty or new folder"
            )


def write(files: dict[str, str], out_dir: str | Path) -> list[Path]:
    """Files → written under ``out_dir`` (created), only where the content changed.

    Raises OutputError, before writing anything, if ``out_dir`` holds anything else.
    """
    check_output(files, out_dir)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, content in files.items():
        target = out / name
        if not target.exists() or target.read_text(encoding="utf-8") != content:
            target.write_text(content, encoding="utf-8", newline="\n")
        written.append(target)
    return written


__all__ = ["FILES", "OutputError", "check_output", "display_path", "generate", "write"]
