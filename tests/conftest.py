"""Shared fixtures: the development data folder and small synthetic pairs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_STEREO = REPO.parent / "shared" / "data" / "stereo"


@pytest.fixture
def shared_stereo() -> Path:
    """The Middlebury development set beside the checkout (skips where it is absent)."""
    if not SHARED_STEREO.is_dir():
        pytest.skip(f"development data not found at {SHARED_STEREO}")
    return SHARED_STEREO


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)
