"""The measurement's arithmetic is pinned to the last bit: the recorded results depend on it
(docs/speed.md: a scalar rewrite, cheaper, moved a 100 s deep-shaft result)."""

import numpy as np
import pytest

from twin.plant.mujoco_plant import MujocoPlant
from twin.plant.params import PRESETS


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_measure_is_the_matmul_form_bitwise(preset):
    """``measure`` equals the documented law in the ``np.matmul`` form the results were
    recorded with, on random sensor values spanning 16 decades (a scalar k s0 + c s1 differs
    in the last bit for 16 % of these; measured)."""
    p = PRESETS[preset]
    plant = MujocoPlant.from_params(p)
    sd = plant._sd
    rng = np.random.default_rng(3)
    for _ in range(20000):
        sd[:] = rng.standard_normal(sd.shape) * 10.0 ** rng.uniform(-12, 4, sd.shape)
        y = plant.measure()
        want = np.matmul(plant._w, sd.T)
        want[0] = np.maximum(want[0], 0.0)
        assert np.array_equal(plant.measurement_rows[:6], want)
        assert np.array_equal(y.current_a, plant.data.act[plant.motor_act])


def test_set_currents_writes_both_commands():
    plant = MujocoPlant.from_params(PRESETS["lab"])
    plant.set_currents((1.25, -0.5))
    assert plant.data.ctrl[plant.motor].tolist() == [1.25, -0.5]
    plant.set_currents(np.array([-2.0, 3.0], dtype=np.float32))
    assert plant.data.ctrl[plant.motor].tolist() == [-2.0, 3.0]
    others = np.delete(np.arange(plant.model.nu), plant.motor)
    assert not plant.data.ctrl[others].any()
