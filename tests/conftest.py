"""Shared fixtures: the reference data in ../shared and optional packages."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

# Property tests draw the same examples on every run unless PMFC_HYPOTHESIS_RANDOM is set:
# CI must not turn red on a draw of luck. Search new examples locally with
# `PMFC_HYPOTHESIS_RANDOM=1 pytest tests/test_plan_properties.py --hypothesis-seed=N`.
settings.register_profile("pmfc", derandomize=not os.environ.get("PMFC_HYPOTHESIS_RANDOM"))
settings.load_profile("pmfc")

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("PMFC_SHARED", ROOT.parent / "shared"))


def _shared(sub: str) -> Path:
    """``../shared/<sub>`` (or ``$PMFC_SHARED/<sub>``); skips with a message without it."""
    d = SHARED / sub
    if not d.is_dir():
        pytest.skip(
            f"reference data not found at {d}: these tests need the project's ../shared "
            "folder (set PMFC_SHARED to point elsewhere)"
        )
    return d


@pytest.fixture(scope="session")
def shared_seeds() -> Path:
    """``../shared/seeds`` (the seed papers' text); skips with a message without it."""
    return _shared("seeds")


@pytest.fixture(scope="session")
def shared_models() -> Path:
    """``../shared/models`` (or ``$PMFC_SHARED/models``); skips with a message without it."""
    return _shared("models")
