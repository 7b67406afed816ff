"""models/ is a snapshot of the code: the exported MJCF and the parameter table are current."""

import re
from pathlib import Path

import numpy as np
import pytest

from twin.plant.mujoco_plant import MujocoPlant
from twin.plant.params import PRESETS, params_markdown

MODELS = Path(__file__).resolve().parent.parent / "models"


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_exported_models_are_current(name):
    plant = MujocoPlant.from_params(PRESETS[name])
    current = plant.standalone_xml(plant.solve_equilibrium())
    stored = (MODELS / f"blair_hoist_{name.replace('-', '_')}.xml").read_text()
    number = re.compile(r"-?\d+\.?\d*(?:e[-+]?\d+)?")
    # same text up to the numbers, and the numbers equal up to round-off of the solve
    assert number.sub("#", stored) == number.sub("#", current), "regenerate models/"
    a = np.array([float(x) for x in number.findall(stored)])
    b = np.array([float(x) for x in number.findall(current)])
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-15)


def test_parameter_table_is_current():
    assert params_markdown() in (MODELS / "README.md").read_text()
