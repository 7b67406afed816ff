"""The plant: parameters, the MJCF model, the MuJoCo and ODE plants, schedules, faults, modes.

The only layer that imports ``mujoco``."""
