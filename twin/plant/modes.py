"""Natural frequencies from the linearization of the MJCF model about its static equilibrium,
drum held and brakes on (the rotor and drum coordinates are removed), via
``mujoco.mjd_transitionFD``."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import scipy.linalg

from twin.plant import dispatch
from twin.plant.mjcf import BuildOptions
from twin.plant.mujoco_plant import MujocoPlant, choose_timestep
from twin.plant.params import PlantParams

HELD = BuildOptions(drum_held=True, rotors_held=True)


def natural_frequencies_hz(p: PlantParams, segments: int | None = None) -> np.ndarray:
    """Ascending undamped natural frequencies |s|/2pi of the oscillatory modes, Hz."""
    if segments is not None:
        p = dataclasses.replace(p, rope_segments=segments)
    # A step well inside the stable range; the discrete eigenvalues are mapped back with
    # s = log(lambda)/dt, so only the integrator's own phase error (omega dt)^2/24 remains.
    dt = choose_timestep(dataclasses.replace(p, timestep_s=0.0, hoist_distance_m=0.0)) / 4
    plant = MujocoPlant(p, dt, HELD)
    eq = plant.solve_equilibrium()
    plant.reset(eq, hold_current=False)
    m, d = plant.model, plant.data
    nx = 2 * m.nv + m.na
    a = np.zeros((nx, nx))
    with dispatch.inert(d):                 # mjd_transitionFD calls the control callback
        mujoco.mjd_transitionFD(m, d, 1e-8, True, a, None, None, None)
    lam = scipy.linalg.eigvals(a)
    s = np.log(lam.astype(complex)) / dt
    osc = s[(s.imag > 1e-9)]
    return np.sort(np.abs(osc)) / (2 * np.pi)
