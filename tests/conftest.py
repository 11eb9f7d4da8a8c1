"""Fixtures shared by every test folder. pytest puts this folder on sys.path, so the shared test
helpers beside this file (fake_runtime.py) import by their plain names."""

from pathlib import Path

import pytest

#: The repository's root.
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def repo_root() -> Path:
    """The repository's root directory."""
    return ROOT


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Modules with closed-loop simulator runs (``slow``) or a shared server (``browser``) first,
    each module kept together (module fixtures set up once) and otherwise in collection order.

    Under xdist (``make test``: two workers, one test at a time) the minutes-long experiments then
    start at once on both workers and the many short tests fill in behind them, instead of one
    long test starting last and running alone.
    """
    heavy = {item.path for item in items if item.get_closest_marker("slow") or item.get_closest_marker("browser")}
    items.sort(key=lambda item: item.path not in heavy)
