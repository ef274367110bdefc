"""Fixtures for the dataset tests: a few generated objects per category (cached per session)."""

from __future__ import annotations

import numpy as np
import pytest

from fgcore.dataset import procedural

N_PER_CATEGORY = 9


@pytest.fixture(scope="session")
def generated() -> dict[str, list[procedural.Generated]]:
    """{category: [Generated, ...]} for seeds 0..N-1."""
    return {c: [procedural.generate(c, np.random.default_rng(100 + i)) for i in range(N_PER_CATEGORY)]
            for c in ("mug", "bowl", "bottle")}
