"""The reference table of every parameter (``hexroad config table``, docs/parameters.md)."""

from __future__ import annotations

import typing

import annotated_types
from pydantic.fields import FieldInfo

from server.config.settings import Settings


def _num(v: float) -> str:
    return str(v) if isinstance(v, int) else f"{v:g}"


def _interval(metadata: list[typing.Any]) -> str:
    """The bounds in ``metadata`` (annotated_types Gt/Ge/Lt/Le) as an interval, "" when there are none."""
    lo = hi = None
    for m in metadata:
        if isinstance(m, annotated_types.Gt):
            lo = f"({_num(m.gt)}"  # type: ignore[arg-type]
        elif isinstance(m, annotated_types.Ge):
            lo = f"[{_num(m.ge)}"  # type: ignore[arg-type]
        elif isinstance(m, annotated_types.Lt):
            hi = f"{_num(m.lt)})"  # type: ignore[arg-type]
        elif isinstance(m, annotated_types.Le):
            hi = f"{_num(m.le)}]"  # type: ignore[arg-type]
    if lo is None and hi is None:
        return ""
    return f"{lo or '(-inf'}, {hi or 'inf)'}"


def bounds(field: FieldInfo) -> str:
    """A field's bounds as an interval: ``(0, 0.1]``; a tuple's as ``each [0, 253]``; "" for none."""
    extra = field.json_schema_extra
    if isinstance(extra, dict) and "bounds" in extra:
        return str(extra["bounds"])
    own = _interval(field.metadata)
    if own or typing.get_origin(field.annotation) is not tuple:
        return own
    item = typing.get_args(field.annotation)[0]
    if typing.get_origin(item) is typing.Annotated:
        inner = _interval([m for a in typing.get_args(item)[1:] for m in getattr(a, "metadata", [a])])
        return f"each {inner}" if inner else ""
    return ""


def parameter_table() -> str:
    """The reference table of every parameter (markdown): section, name, default, bounds, description."""
    rows = ["| parameter | default | bounds | meaning [unit] (equation) |", "|---|---|---|---|"]
    for sname, sfield in Settings.model_fields.items():
        section = sfield.annotation
        for fname, f in section.model_fields.items():  # type: ignore[union-attr]
            default = f.default
            rows.append(f"| `{sname}.{fname}` | `{default!r}` | {bounds(f)} | {f.description or ''} |")
    return "\n".join(rows) + "\n"
