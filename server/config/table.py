"""The reference table of every parameter (``hexroad config table``, docs/parameters.md)."""

from __future__ import annotations

from server.config.settings import Settings


def parameter_table() -> str:
    """The reference table of every parameter (markdown): section, name, default, description."""
    rows = ["| parameter | default | meaning [unit] (equation) |", "|---|---|---|"]
    for sname, sfield in Settings.model_fields.items():
        section = sfield.annotation
        for fname, f in section.model_fields.items():  # type: ignore[union-attr]
            default = f.default
            rows.append(f"| `{sname}.{fname}` | `{default!r}` | {f.description or ''} |")
    return "\n".join(rows) + "\n"
