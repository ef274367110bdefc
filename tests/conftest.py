"""Shared test fixtures: the licensed ACRONYM sample (skipped when absent), tiny meshes."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def acronym_root() -> Path:
    """``$FUNCGRASP_ACRONYM_DIR`` or ``../shared/data/acronym`` beside the checkout."""
    env = os.environ.get("FUNCGRASP_ACRONYM_DIR")
    return Path(env) if env else (ROOT.parent / "shared" / "data" / "acronym")


@pytest.fixture(scope="session")
def acronym_dir() -> Path:
    """The ACRONYM sample folder; tests using it skip when it is absent (it is never committed)."""
    root = acronym_root()
    if not (root / "grasps").is_dir():
        pytest.skip(f"ACRONYM sample not found at {root}")
    return root
