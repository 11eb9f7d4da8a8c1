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
