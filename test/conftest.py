"""Shared fixtures: seeded random generator, random robot states, leased ROS domains."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


def random_state(rng: np.random.Generator, n: int, *, spread: float = 0.6):
    """A generic (non-singular) state: link angles, head velocity, joint torques."""
    theta = rng.uniform(-np.pi, np.pi) + np.cumsum(rng.normal(0.0, spread, n))
    r_dot = rng.normal(0.0, 0.4, 2)
    tau = rng.normal(0.0, 2.0, n - 1)
    return theta, r_dot, tau


@pytest.fixture
def lease(request):
    """``lease()`` -> a ROS_DOMAIN_ID no other test process on this machine uses meanwhile."""
    from rosproc import DomainLease

    leases: list = []

    def take() -> int:
        leases.append(DomainLease(f"{request.node.nodeid}-{len(leases)}"))
        return leases[-1].domain_id

    yield take
    for held in reversed(leases):
        held.release()
