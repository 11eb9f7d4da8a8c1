"""Declaring a control parameter once: its default, its meaning and unit, and its physical bounds.

A parameter is a field of a frozen dataclass (``GaitParams``, ``TactileParams``, ``FusionParams``)
declared with :func:`param`; the bounds (an upper one always: every parameter can be changed at
run time) and description live in the field's metadata, from which
server.config.settings builds its validated settings sections (``hexroad config table``). Fields
declared without :func:`param` are the object's own and are not settings. Pure stdlib: control
depends neither on server nor on pydantic.
"""

from __future__ import annotations

import dataclasses
from typing import Any


def param(
    default: Any,
    description: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> Any:
    """A dataclass field with ``default``, its ``description`` ("meaning [unit] (equation)") and the
    physical bounds it must keep: > gt, >= ge, < lt, <= le (None = no bound). Every parameter can be
    set at run time (``PATCH /api/params``), so an upper bound (le or lt) is required, except for a
    bool: TypeError."""
    if le is None and lt is None and not isinstance(default, bool):  # a switch has its two values
        raise TypeError(f"param {description!r}: needs an upper bound (le or lt)")
    bounds = {k: v for k, v in (("gt", gt), ("ge", ge), ("lt", lt), ("le", le)) if v is not None}
    return dataclasses.field(default=default, metadata={"description": description, "bounds": bounds})


def parameters(cls: type) -> tuple[dataclasses.Field, ...]:
    """The fields of dataclass ``cls`` declared with :func:`param`, in declaration order."""
    return tuple(f for f in dataclasses.fields(cls) if "description" in f.metadata)
