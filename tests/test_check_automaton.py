"""Tests of rulec.automaton and ``rulec graph``: the mode graph, its DOT text and its drawings."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from rulec import automaton
from rulec.automaton import build_automaton, to_dot, write_graph
from rulec.cli import main
from rulec.pipeline import front_end, front_end_text

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE1 = ROOT / "rulesets" / "example1.rules"
WILDCARD = """ruleset w
period 1.0
accuracy 1.0
state x
input u in {0}
pose x, 0 heading 0
dynamics {
  der x = 0
}
region near = disc(radius 1)
mode A initial { u = 0 }
mode B { u = 0 }
mode C { u = 0 }
rule * -> C when near and x > "1"
rule C -> A when not near
"""


def test_the_graph_of_example1() -> None:
    g = build_automaton(front_end(EXAMPLE1).require_model())
    assert list(g.nodes) == ["Cruise", "Left", "Right"]
    assert [n for n, d in g.nodes(data=True) if d["initial"]] == ["Cruise"]
    edges = [(u, v, d["rule"], d["guard"], d["span"].line) for u, v, d in g.edges(data=True)]
    assert sorted(edges, key=lambda e: e[2]) == [
        ("Cruise", "Left", 0, "near", 42),
        ("Left", "Right", 1, "clear", 43),
        ("Right", "Cruise", 2, "on_track and not near", 44),
        ("Right", "Left", 3, "near", 45),
    ]


def test_a_wildcard_rule_is_an_edge_from_every_other_mode_drawn_once() -> None:
    text = WILDCARD.replace('"1"', "1")
    g = build_automaton(front_end_text(text, "w.rules").require_model())
    assert sorted((u, v) for u, v, d in g.edges(data=True) if d["wildcard"]) == [
        ("A", "C"),
        ("B", "C"),
    ]
    dot = to_dot(g)
    assert dot.count('"(any)" -> "C"') == 1
    assert '"(any)" -> "C" [label="near and x > 1", tooltip="line 14", style=dashed];' in dot


def test_the_dot_text_marks_the_initial_mode_and_labels_the_guards() -> None:
    dot = to_dot(build_automaton(front_end(EXAMPLE1).require_model()))
    assert dot.startswith('digraph "example1" {\n')
    assert '"Cruise" [label="Cruise", peripheries=2];' in dot
    assert '"(start)" -> "Cruise";' in dot
    assert '"Right" -> "Cruise" [label="on_track and not near", tooltip="line 44"];' in dot
    assert dot.endswith("}\n")


@pytest.mark.parametrize("suffix", [".svg", ".png", ".pdf"])
def test_graph_writes_only_the_image_with_matplotlib(
    tmp_path: Path, suffix: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(automaton.shutil, "which", lambda name: None)
    out = tmp_path / f"ex1{suffix}"
    written, how = write_graph(front_end(EXAMPLE1).require_model(), out)
    assert written == [out] and "Graphviz `dot` is not on PATH" in how
    assert list(tmp_path.iterdir()) == [out]  # nothing beside it
    head = out.read_bytes()[:400]
    magic = {".png": b"\x89PNG", ".pdf": b"%PDF-", ".svg": b"<?xml"}[suffix]
    assert head.startswith(magic) and (suffix != ".svg" or b"<svg" in head)


def test_graph_uses_graphviz_when_dot_is_on_the_path(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    fake = tmp_path / "bin" / "dot"
    fake.parent.mkdir()
    fake.write_text(
        '#!/bin/sh\n# a stand-in for Graphviz: -T<fmt> -o <file>, DOT on stdin\ncat > "$3"\n'
    )
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv("PATH", f"{fake.parent}{os.pathsep}{os.environ['PATH']}")
    out = tmp_path / "ex1.svg"
    model = front_end(EXAMPLE1).require_model()
    written, how = write_graph(model, out)
    assert how == "drawn with Graphviz" and written == [out]
    assert out.read_text() == automaton.to_dot(automaton.build_automaton(model))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bin", "ex1.svg"]


def test_the_graph_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "g.dot"
    assert main(["graph", str(EXAMPLE1), "-o", str(out)]) == 0
    assert out.read_text().startswith('digraph "example1"')
    assert capsys.readouterr().out == f"wrote {out}, for Graphviz\n"
    assert main(["graph", str(EXAMPLE1), "-o", str(tmp_path / "g.txt")]) == 2
    assert main(["graph", str(tmp_path / "missing.rules"), "-o", str(out)]) == 2


def test_the_graph_command_reports_a_broken_ruleset(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.rules"
    bad.write_text(WILDCARD)  # a string where a number belongs
    assert main(["graph", str(bad), "-o", str(tmp_path / "g.svg")]) == 1
    assert "error[" in capsys.readouterr().out
