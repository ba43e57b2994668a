"""JSON outputs: a run → the text of verdicts.json (LANGUAGE.md §7) and of log.jsonl.

Values are made JSON-safe first (:func:`json_safe`): numpy scalars and arrays become Python
numbers and lists, NaN and infinities become null, and the result is dumped with
``allow_nan=False``, so both files are strict JSON that any parser reads.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import PurePath
from typing import Any

import numpy as np

from rulec.sim.result import RunResult

JSONValue = None | bool | int | float | str | list["JSONValue"] | dict[str, "JSONValue"]


def verdicts_text(result: RunResult) -> str:
    """Run → verdicts.json: ``result.verdicts_json()`` indented, in the dict's own key order."""
    return _dumps(result.verdicts_json(), indent=2) + "\n"


def log_text(result: RunResult) -> str:
    """Run → log.jsonl: one JSON object per record of ``result.log``, one per line."""
    return "".join(_dumps(record) + "\n" for record in result.log)


def json_safe(value: object) -> JSONValue:
    """A value built of Python and numpy scalars, arrays, mappings and sequences → plain JSON.

    Sets become lists in a fixed order; a value of any other type raises TypeError.
    """
    if isinstance(value, np.ndarray | np.generic):
        value = value.tolist()
    if value is None or isinstance(value, bool | int | str):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {_key(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, set | frozenset):
        return sorted((json_safe(v) for v in value), key=lambda v: json.dumps(v, sort_keys=True))
    if isinstance(value, PurePath):
        return str(value)
    raise TypeError(f"{type(value).__name__} value {value!r} cannot be written as JSON")


def _key(key: object) -> str:
    """A mapping key → a JSON object key, spelt as json.dumps spells non-string keys."""
    if isinstance(key, np.generic):
        key = key.item()
    if isinstance(key, str):
        return key
    if key is None or isinstance(key, bool | int | float):
        return json.dumps(key)
    raise TypeError(f"{type(key).__name__} key {key!r} cannot be a JSON object key")


def _dumps(value: object, **options: Any) -> str:
    """A value → its strict JSON text (non-ASCII characters kept as they are)."""
    return json.dumps(json_safe(value), ensure_ascii=False, allow_nan=False, **options)
