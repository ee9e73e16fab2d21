"""Shared fixtures of the estimator tests: the model and cached synthetic trajectories.

(pyproject's `pythonpath = ["."]` puts the repo root on sys.path, so `import estimator` is the
package under test, not tests/estimator/ as a namespace package.)
"""

from __future__ import annotations

from functools import lru_cache

import pytest

from estimator_synthetic import Gait, Noise, generate_truth
from quickster_hil.model import load_model

WALK_DURATION = 8.0  # s: 1 s standing, 1 s speed ramp, then 0.5 m/s (≈ 13 steps)


@pytest.fixture(scope="session")
def robot():
    return load_model()


@lru_cache(maxsize=None)
def _truth(gait: Gait, duration: float):
    return generate_truth(load_model(), gait, duration)


@pytest.fixture(scope="session")
def truth_for():
    """truth_for(gait, duration) -> Truth, generated once per (gait, duration)."""
    return _truth


@pytest.fixture(scope="session")
def walk_truth():
    return _truth(Gait(), WALK_DURATION)


@pytest.fixture(scope="session")
def stand_truth():
    return _truth(Gait(speed=0.0), 2.0)


@pytest.fixture
def noise():
    return Noise()
