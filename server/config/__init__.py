"""The one settings model (settings.py, built on control's parameter dataclasses) and its reference table (table.py)."""
