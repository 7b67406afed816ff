"""The Gymnasium environment passes gymnasium's own checker and drives the twin exactly."""

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

import twin  # noqa: E402
import twin.gym  # noqa: E402,F401  (registers the environment)


# check_env's advice, not failures: the action is the physical current (the issue's
# interface), and tensions, angles and forces have no natural finite bounds
@pytest.mark.filterwarnings("ignore:.*symmetric and normalized space")
@pytest.mark.filterwarnings("ignore:.*Box observation space m")
def test_the_registered_environment_passes_check_env():
    env = gymnasium.make(twin.gym.ENV_ID, duration_s=0.05)
    check_env(env.unwrapped)


def test_actions_are_the_currents_and_the_run_truncates_at_its_duration(lab):
    env = twin.gym.TensionBalanceEnv(duration_s=0.02)
    obs, info = env.reset(seed=5, options={"faults": [twin.Fault("right", "stuck", 0, 0.0,
                                                                  0.01)]})
    ref = twin.Simulation(lab, faults=[twin.Fault("right", "stuck", 0, 0.0, 0.01)],
                          duration_s=0.02, seed=info["seed"])
    y = ref.reset()
    np.testing.assert_array_equal(obs, twin.gym.observation(y))
    hold = obs[12:14]                                   # the holding currents
    done, rewards = False, []
    while not done:
        obs, r, terminated, truncated, _ = env.step(hold)
        y, _ = ref.step(hold.astype(float))
        np.testing.assert_array_equal(obs, twin.gym.observation(y))
        rewards.append(r)
        done = terminated or truncated
    assert truncated and not terminated and len(rewards) == 20
    assert all(-0.01 < r <= 0.0 for r in rewards)       # held at rest: inside the band


def test_options_select_the_run_and_bad_options_are_refused():
    env = twin.gym.TensionBalanceEnv(duration_s=0.01)
    env.reset(options={"preset": "deep-shaft", "condition": 2, "duration_s": 0.01})
    assert env.params.preset_name == "deep-shaft"
    with pytest.raises(twin.BadInput, match="options.speed"):
        env.reset(options={"speed": 3})


@pytest.mark.parametrize("options, field", [
    ({"overrides": [1]}, "options.overrides"),        # TypeError from **
    ({"faults": 5}, "options.faults"),                 # TypeError from list()
    ({"duration_s": "long"}, "duration_s"),            # ValueError from float()
    ("preset=lab", "options"),
])
def test_options_of_the_wrong_types_are_bad_input(options, field):
    env = twin.gym.TensionBalanceEnv(duration_s=0.01)
    with pytest.raises(twin.BadInput) as e:
        env.reset(options=options)
    assert e.value.field == field


@pytest.mark.parametrize("action", ["ab", {"left": 1.0}, [1.0, 2.0, 3.0], [1.0, [2.0]], None])
def test_an_action_that_is_not_two_currents_is_bad_input(action):
    env = twin.gym.TensionBalanceEnv(duration_s=0.01)
    env.reset()
    with pytest.raises(twin.BadInput) as e:
        env.step(action)
    assert e.value.field == "action"
