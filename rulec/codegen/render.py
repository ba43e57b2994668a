"""Render: template contexts → Python source files, through the package's jinja2 templates.

The environment is strict (``StrictUndefined``, ``trim_blocks``, ``lstrip_blocks``). Each template
declares its inputs on its first line, ``{# inputs: a, b, c #}``; :func:`render` checks that the
context gives exactly those names and that the template reads nothing else, so a template and the
generator cannot drift apart silently.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from functools import cache
from typing import Any

import jinja2
import jinja2.meta

DECLARATION = re.compile(r"\{#\s*inputs:\s*(?P<names>[\w,\s]*?)\s*#\}")


class TemplateInputError(Exception):
    """A template's declared inputs disagree with its context or with what it reads."""


@cache
def environment() -> jinja2.Environment:
    """The jinja2 environment over ``rulec/codegen/templates``."""
    return jinja2.Environment(
        loader=jinja2.PackageLoader("rulec.codegen", "templates"),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
    )


def declared_inputs(name: str) -> frozenset[str]:
    """The names a template declares on its first line."""
    env = environment()
    assert env.loader is not None
    source = env.loader.get_source(env, name)[0]
    match = DECLARATION.match(source)
    if match is None:
        raise TemplateInputError(f"template {name} does not declare its inputs on its first line")
    return frozenset(n.strip() for n in match["names"].split(",") if n.strip())


def read_names(name: str) -> frozenset[str]:
    """The context names a template (with what it includes) reads."""
    env = environment()
    assert env.loader is not None
    source = env.loader.get_source(env, name)[0]
    return frozenset(jinja2.meta.find_undeclared_variables(env.parse(source)))


def render(name: str, context: Mapping[str, Any]) -> str:
    """A template and its context → text; TemplateInputError if the inputs disagree."""
    declared = declared_inputs(name)
    given = frozenset(context)
    if given != declared:
        missing, extra = sorted(declared - given), sorted(given - declared)
        raise TemplateInputError(f"template {name}: context lacks {missing}, has extra {extra}")
    undeclared = read_names(name) - declared
    if undeclared:
        raise TemplateInputError(f"template {name} reads undeclared {sorted(undeclared)}")
    return environment().get_template(name).render(**context)
