import dataclasses

import pytest

from twin.plant.params import PRESETS


@pytest.fixture
def lab():
    return PRESETS["lab"]


@pytest.fixture
def deep():
    return PRESETS["deep-shaft"]


def quiet(p, **extra):
    """The preset without winding disturbance (for checks against closed-form numbers)."""
    return dataclasses.replace(p, crossover_bump_m=0.0, winding_noise_m=0.0, **extra)
