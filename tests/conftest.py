"""Shared test settings.

Acceptance sizes: ``KEJIA_TEST_SIZE=full`` runs the issues' full statistical sizes
(e.g. 100,000 IK targets); the default (``ci``) shrinks them by the factors each test
states, never to nothing. The full figures belong to ``kejia-arm bench``.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

SIZE = os.environ.get("KEJIA_TEST_SIZE", "ci").strip().lower()
if SIZE not in ("ci", "full"):
    raise pytest.UsageError(f"KEJIA_TEST_SIZE must be 'ci' or 'full', got {SIZE!r}")


#: the pick over CAN at hil --pick's 25 Hz: the scenario fields it sets (2 ms plant step, TAMSI), the sampled-loop
#: bandwidth rule (25 Hz / 12.5 = 2 Hz)
PICK_25 = (
    "plant.time_step=0.002",
    "plant.discrete_contact_approximation=tamsi",
    "can.cycle_hz=25",
    "can.heartbeat_ms=50",
    "controller.bandwidth_hz=2",
    "driver=can",
)


def sized(full: int, ci: int) -> int:
    """``full`` cases with KEJIA_TEST_SIZE=full, else ``ci`` (> 0)."""
    assert ci > 0
    return full if SIZE == "full" else ci


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)
