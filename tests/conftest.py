"""Shared fixtures: the reference data in ../shared and optional packages."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("PMFC_SHARED", ROOT.parent / "shared"))


@pytest.fixture(scope="session")
def shared_models() -> Path:
    """``../shared/models`` (or ``$PMFC_SHARED/models``); skips with a message without it."""
    d = SHARED / "models"
    if not d.is_dir():
        pytest.skip(
            f"reference data not found at {d}: these tests need the project's ../shared "
            "folder (set PMFC_SHARED to point elsewhere)"
        )
    return d
