"""Hypothesis strategies for file contents: TOML-shaped values (what tomllib returns), documents made
by mutating a valid one, random bytes, and a small TOML writer; for the file loaders' property tests."""

from __future__ import annotations

import copy
import datetime as dt
import json
import math
from typing import Any

from hypothesis import strategies as st

_text = st.text(st.characters(exclude_categories=["Cs"]), max_size=12)


def scalars(words: list[str]) -> st.SearchStrategy[Any]:
    """TOML scalars, with ``words`` (field names, known values) among the strings."""
    return st.one_of(
        st.booleans(),
        st.integers(-(2**63), 2**63 - 1),
        st.sampled_from([0, 1, -1, 2, 5, 1000]),
        st.floats(),
        st.sampled_from([0.0, -0.0, 1e-9, 0.5, 1e308, math.inf, -math.inf, math.nan]),
        _text,
        st.sampled_from(words),
        st.dates(),
        st.datetimes(),
    )


def values(words: list[str]) -> st.SearchStrategy[Any]:
    keys = st.sampled_from(words) | _text
    # a scalar half the time (st.recursive alone draws containers nearly always)
    return scalars(words) | st.recursive(
        scalars(words),
        lambda c: st.lists(c, max_size=4) | st.dictionaries(keys, c, max_size=4),
        max_leaves=10,
    )


def _slots(doc: Any, out: list[tuple[Any, Any, int]], depth: int = 0) -> list[tuple[Any, Any, int]]:
    """Every (container, key or index, depth) in ``doc``."""
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for k, v in items:
        out.append((doc, k, depth))
        _slots(v, out, depth + 1)
    return out


@st.composite
def mutated(draw: st.DrawFn, base: dict, words: list[str]) -> dict:
    """``base`` with one to four random changes: a value replaced, a key or item removed, one added."""
    doc = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, 4))):
        # shallow places as often as deep ones: long arrays would otherwise take nearly every change
        depth = draw(st.integers(0, 3))
        slots = [(c, k) for c, k, d in _slots(doc, []) if d <= depth]
        containers = [doc] + [c[k] for c, k in slots if isinstance(c[k], (dict, list))]
        op = draw(st.sampled_from(["set", "set", "delete", "add"]))
        if op in ("set", "delete") and slots:
            c, k = draw(st.sampled_from(slots))
            if op == "set":
                c[k] = draw(values(words))
            else:
                del c[k]
        else:
            c = draw(st.sampled_from(containers))
            v = draw(values(words))
            if isinstance(c, dict):
                c[draw(st.sampled_from(words) | _text)] = v
            else:
                c.append(v)
    return doc


def _str(s: str) -> str:
    """A TOML basic string: JSON's escapes of controls, quotes and backslashes (astral characters kept
    as they are: TOML has no surrogate pairs), and DEL escaped."""
    return json.dumps(s, ensure_ascii=False).replace("\x7f", "\\u007f")


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return _str(v)
    if isinstance(v, (dt.date, dt.datetime)):
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v if x is not None) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_str(str(k))} = {_value(x)}" for k, x in v.items() if x is not None) + "}"
    raise TypeError(f"not a TOML value: {v!r}")


def to_toml(doc: dict) -> str:
    """``doc`` as TOML: one ``key = value`` line per top-level key, tables inline; None left out."""
    return "".join(f"{_str(str(k))} = {_value(v)}\n" for k, v in doc.items() if v is not None)


@st.composite
def one_field(draw: st.DrawFn, base: dict, words: list[str]) -> dict:
    """``base`` with one top-level field (or a field of a top-level table) set to a random value."""
    doc = copy.deepcopy(base)
    slots = [(c, k) for c, k, d in _slots(doc, []) if d <= 1 and isinstance(c, dict)]
    c, k = draw(st.sampled_from(slots))
    c[k] = draw(values(words))
    return doc
