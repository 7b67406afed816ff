"""A Gymnasium environment on the twin (optional extra ``gym``): ``import twin.gym`` registers
``HoistTwin/TensionBalance-v0``.

* observation: the controller's sensor vector, 14 values (``Measurements`` field order, left
  then right each): tension N, motor angle rad, motor speed rad/s, carriage position m and
  velocity m/s, EMA force N, q-axis current A;
* action: the two q-axis current commands, A, in [-i_max, i_max] (held for one 1 kHz sample);
* reward: -(dF / F_avg)^2 of the next sample (0 is perfect coordination; the +/-10 % band is
  -0.01);
* terminated when the run diverges; truncated at the run's duration.

``reset(options=...)`` selects the run: ``preset`` (name), ``overrides`` (parameter
overrides), ``scenario`` (a ``twin.Scenario`` or a TOML path: its preset, overrides, faults and
duration), ``faults`` (a list of ``twin.Fault``), ``condition`` (the paper's 1-4),
``duration_s``, ``plant`` (``mujoco`` | ``ode``). The seed of ``reset(seed=...)`` seeds the run's
winding disturbance and sensor noise.

>>> import gymnasium, twin.gym
>>> env = gymnasium.make("HoistTwin/TensionBalance-v0", duration_s=0.01)
>>> obs, info = env.reset(seed=0)
>>> obs.shape, env.action_space.shape
((14,), (2,))
"""

from __future__ import annotations

import numbers
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from twin.api import Simulation
from twin.errors import BadInput, SimulationDiverged
from twin.io.scenario import Scenario
from twin.plant.faults import Fault, condition_faults
from twin.plant.params import preset

ENV_ID = "HoistTwin/TensionBalance-v0"
OPTION_KEYS = {"preset", "overrides", "scenario", "faults", "condition", "duration_s", "plant"}


def observation(y: Any) -> np.ndarray:
    """The 14-value observation of one ``Measurements``."""
    return np.concatenate([y.tension_n, y.motor_angle_rad, y.motor_speed_rad_s,
                           y.carriage_position_m, y.carriage_velocity_m_s, y.ema_force_n,
                           y.current_a]).astype(np.float32)


def reward(y: Any) -> float:
    t1, t2 = float(y.tension_n[0]), float(y.tension_n[1])
    ratio = (t1 - t2) / (0.5 * (t1 + t2))
    return -ratio * ratio


class TensionBalanceEnv(gymnasium.Env):
    """Balance the two rope tensions with the EMA currents (see the module docstring)."""

    metadata = {"render_modes": []}

    def __init__(self, preset_name: str = "lab", *, duration_s: float = 12.0,
                 faults: list[Fault] | None = None, condition: int | None = None,
                 plant: str = "mujoco", overrides: dict[str, Any] | None = None):
        self.defaults = {"preset": preset_name, "duration_s": duration_s, "faults": faults,
                         "condition": condition, "plant": plant, "overrides": overrides}
        self._configure(self.defaults)
        limit = np.float32(self.params.current_limit_a)
        self.action_space = spaces.Box(-limit, limit, shape=(2,), dtype=np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(14,), dtype=np.float32)
        self._sim: Simulation | None = None
        self._last: np.ndarray | None = None

    def _configure(self, options: dict[str, Any]) -> None:
        if not isinstance(options, dict):
            raise BadInput("options", f"must be a dict (got {type(options).__name__})")
        unknown = sorted(set(options) - OPTION_KEYS)
        if unknown:
            raise BadInput(f"options.{unknown[0]}", f"unknown option (allowed: "
                                                    f"{', '.join(sorted(OPTION_KEYS))})")
        o = {**self.defaults, **{k: v for k, v in options.items() if v is not None}}
        sc = o.get("scenario")
        if sc is not None:
            sc = sc if isinstance(sc, Scenario) else Scenario.load(sc)
            self.params, faults, duration = sc.params(), sc.fault_list(), sc.duration
        else:
            overrides = o.get("overrides") or {}
            if not isinstance(overrides, dict):
                raise BadInput("options.overrides", f"must be a dict of parameter values (got "
                                                    f"{type(overrides).__name__})")
            self.params = preset(o["preset"], **overrides)
            faults, duration = o.get("faults") or [], o["duration_s"]
            if isinstance(faults, Fault):
                faults = [faults]
            if not isinstance(faults, list | tuple):
                raise BadInput("options.faults", f"must be a list of twin.Fault (got "
                                                 f"{type(faults).__name__})")
            if isinstance(duration, bool) or not isinstance(duration, numbers.Real):
                raise BadInput("duration_s", f"must be a positive number of seconds (got "
                                             f"{duration!r})")
            faults, duration = list(faults), float(duration)
            if o.get("condition") is not None:
                faults += condition_faults(o["condition"], duration)
        self.faults, self.duration_s, self.plant = faults, duration, o["plant"]

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if options:
            self._configure(options)
        run_seed = int(self.np_random.integers(2**31 - 1))
        self._sim = Simulation(self.params, faults=self.faults, duration_s=self.duration_s,
                               seed=run_seed, plant=self.plant)
        self._last = observation(self._sim.reset())
        return self._last, {"time_s": 0.0, "seed": run_seed}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self._sim is None:
            raise RuntimeError("call reset() before step()")
        try:
            a = np.asarray(action, dtype=float)
        except (TypeError, ValueError):        # a string, a dict, a ragged list
            a = None
        if a is None or a.shape != (2,):
            raise BadInput("action", f"must be two currents, A (got {action!r})")
        u = np.clip(a, self.action_space.low, self.action_space.high)
        try:
            y, info = self._sim.step(u)
        except SimulationDiverged as e:
            return self._last, -1.0, True, False, {"diverged": str(e)}
        self._last = observation(y)
        return self._last, reward(y), False, self._sim.done, info


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="twin.gym:TensionBalanceEnv")
