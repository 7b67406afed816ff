"""Controller parts on small fake plants (no mujoco), then the closed loop on the lab twin."""

import math
import subprocess
import sys

import numpy as np
import pytest

from controllers import AfodstControl, AfsmcControl, DesignModel, Measurements
from controllers.afsmc import fuzzy_switch
from controllers.allocation import allocation
from controllers.dsc import DscGains, DynamicSurface
from controllers.lmi import observer_matrix, satisfies, solve_observer_lmi
from controllers.observer import FaultObserver, ObserverGains

MODEL = DesignModel(torque_constant_n_m_a=1.92, motor_inertia_kg_m2=4e-5,
                    motor_damping_n_m_s_rad=1e-3, transmission_m_rad=7.96e-5,
                    ema_stiffness_n_m=2e6, sin_qx=math.sqrt(0.5), current_limit_a=3.0,
                    sample_period_s=1e-3)


def test_controllers_package_does_not_import_mujoco():
    code = "import sys, controllers; print('mujoco' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "False"


def test_lmi_solution_satisfies_theorem_1_and_check_detects_violation():
    a = observer_matrix(MODEL.motor_inertia_kg_m2, MODEL.motor_damping_n_m_s_rad)
    alpha = np.array([200.0, 300.0])
    w = solve_observer_lmi(a, alpha, sigma=0.1)
    assert satisfies(a, alpha, w, 0.1)
    assert not satisfies(a, alpha, -w, 0.1)              # not positive definite
    assert not satisfies(a, alpha, 1e5 * w, 0.1)         # W W / sigma^2 term dominates
    with pytest.raises(ValueError, match="infeasible"):
        solve_observer_lmi(a, np.array([-50.0, -50.0]), sigma=0.1)   # unstable error dynamics


def _motor_sim(fault_accel: np.ndarray, steps: int, current=lambda k: 0.05 * np.sin(0.01 * k)):
    """Two EMA motors of the observer's own model with an additive fault acceleration
    (rad/s^2) on each; returns the observer after ``steps`` samples."""
    obs = FaultObserver(MODEL, ObserverGains())
    ts = MODEL.sample_period_s
    kt_j = MODEL.torque_constant_n_m_a / MODEL.motor_inertia_kg_m2
    b_j = MODEL.motor_damping_n_m_s_rad / MODEL.motor_inertia_kg_m2
    z = np.zeros((2, 2))
    sub = 20
    history = []
    for k in range(steps):
        u = np.full(2, current(k))
        obs.update(z[:, 0].copy(), z[:, 1].copy(), u, np.zeros(2))
        history.append((list(obs.fault_estimate), list(obs.indicator)))
        for _ in range(sub):                       # fine integration of the true motor
            acc = kt_j * u - b_j * z[:, 1] + fault_accel
            z[:, 1] += ts / sub * acc
            z[:, 0] += ts / sub * z[:, 1]
    return obs, history


def test_observer_fault_estimate_converges_and_indicator_grows_on_faulty_side():
    fault = np.array([0.0, -500.0])                # right EMA loses 500 rad/s^2 (0.02 N m)
    obs, hist = _motor_sim(fault, 3000)
    est = np.array([h[0] for h in hist[-500:]])
    assert np.mean(est[:, 1]) == pytest.approx(-500.0, rel=0.05)
    assert abs(np.mean(est[:, 0])) < 0.05 * 500
    ind = np.array([h[1] for h in hist])
    assert ind[-1, 1] > 20 * max(ind[-1, 0], 1e-9)
    assert ind[-1, 1] > ind[1000, 1] > 0           # grows while the fault persists


def test_allocation_mu_half_when_healthy_and_moves_to_healthy_side():
    ref = 10.0
    assert allocation([1.0, 1.0], ref) == pytest.approx(0.5)
    assert allocation([30.0, 30.0], ref) == pytest.approx(0.5)      # common mode ignored
    mus = [allocation([1.0, 1.0 + x], ref) for x in (0, 5, 10, 20, 40)]
    assert all(b > a for a, b in zip(mus[:3], mus[1:4], strict=True))  # right worse -> left more
    assert mus[4] >= mus[3]                                   # saturated beyond 'large'
    assert mus[-1] > 0.9 and mus[-1] <= 1.0
    assert allocation([41.0, 1.0], ref) == pytest.approx(1 - mus[-1])   # symmetric rule table


@pytest.mark.parametrize("mu", [0.0, 0.3, 0.5, 0.77, 1.0])
def test_step1_allocation_preserves_x(mu):
    dsc = DynamicSurface(MODEL, DscGains())
    z3d = dsc.virtual_speeds(0.37, np.array([1e-4, -2e-4]), mu)
    assert MODEL.transmission_m_rad * (z3d[0] - z3d[1]) == pytest.approx(dsc.x, rel=1e-12)
    assert z3d[0] == pytest.approx(mu * dsc.x / MODEL.transmission_m_rad)


def test_fuzzy_switch_is_a_smooth_odd_bounded_sign():
    xs = np.linspace(-3, 3, 61)
    ys = np.array([fuzzy_switch(x) for x in xs])
    np.testing.assert_allclose(ys, -ys[::-1], atol=1e-12)
    assert np.all(np.diff(ys) >= -1e-12) and abs(ys).max() <= 1.0
    assert fuzzy_switch(0.0) == 0.0 and fuzzy_switch(1.0) > 0.7


def test_controllers_return_bounded_currents_on_random_measurements():
    rng = np.random.default_rng(3)
    for ctl in (AfodstControl(MODEL), AfsmcControl(MODEL)):
        for _ in range(200):
            y = Measurements.view(rng.normal(size=(7, 2)) * [[1], [1], [10], [1e-4], [1e-3],
                                                              [10], [0.1]])
            u = ctl.step(0.0, y)
            assert u.shape == (2,) and np.all(np.abs(u) <= MODEL.current_limit_a)


def test_telemetry_values_are_snapshots_not_updated_in_place():
    """The sampled loop keeps a reference to each telemetry value (controllers/base.py)."""
    rng = np.random.default_rng(5)
    for ctl in (AfodstControl(MODEL), AfsmcControl(MODEL)):
        ctl.step(0.0, Measurements.view(rng.normal(size=(7, 2))))
        kept = dict(ctl.telemetry)
        copies = {k: np.array(v, dtype=float) for k, v in kept.items()}
        ctl.step(1e-3, Measurements.view(rng.normal(size=(7, 2))))
        for k, v in kept.items():
            np.testing.assert_array_equal(np.array(v, dtype=float), copies[k], err_msg=k)
        assert any(not np.array_equal(np.array(ctl.telemetry[k], dtype=float), copies[k])
                   for k in kept)                        # and the step did change something


def test_written_out_rbf_terms_equal_the_rbf_layer_exactly():
    """dsc.py and observer.py write the RBF layer out for speed: same numbers, bit for bit."""
    rng = np.random.default_rng(11)
    dsc = DynamicSurface(MODEL, DscGains())
    dsc.psi1 = list(rng.normal(size=dsc.rbf1.size))
    psi, e1, v = list(dsc.psi1), 0.37, np.array([1e-4, -2e-4])
    dsc.virtual_speeds(e1, v, 0.5)
    g, r = dsc.g, dsc.rbf1(e1)
    adapt = sum(p * x for p, x in zip(psi, r, strict=True))
    x = (v[0] - v[1]) + 2 * dsc.alpha1 * (-g.sigma1 * e1 - adapt - g.eta1 * 1.0)
    assert dsc.x == x
    k = MODEL.sample_period_s * g.varpi1
    assert dsc.psi1 == [p + k * (e1 * q - g.rho1 * p) for p, q in zip(psi, r, strict=True)]

    obs = FaultObserver(MODEL, ObserverGains())
    obs.update(np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2))
    obs.psi = [[list(rng.normal(size=obs.n_units)) for _ in range(2)] for _ in range(2)]
    psi = [[list(c) for c in side] for side in obs.psi]
    zhat = [list(z) for z in obs.zhat]
    speed = np.array([3.0, -7.0])
    obs.update(np.array([0.01, 0.02]), speed, np.array([0.5, 0.4]), np.array([10.0, 11.0]))
    for i in range(2):
        r = [1.0, *obs.rbf(speed[i])]
        e2 = zhat[i][1] - speed[i]
        chi2 = math.copysign(abs(e2) ** obs.power + obs.g.theta[1], e2)
        comp2 = sum(p * x for p, x in zip(psi[i][1], r, strict=True))
        assert obs.fault[i][1] == -(obs.g.alpha[1] * e2 + obs.g.delta[1] * chi2 + comp2)


def test_share_and_full_compensation_differ_only_when_the_allocation_moves():
    import dataclasses as dc

    from controllers import AfodstGains

    rng = np.random.default_rng(2)
    ys = [Measurements.view(rng.normal(size=(7, 2)) * [[1], [1], [10], [1e-4], [1e-3], [10],
                                                        [0.1]]) for _ in range(50)]
    weighted = AfodstControl(MODEL, dc.replace(AfodstGains(), compensation="share"))
    full = AfodstControl(MODEL, dc.replace(AfodstGains(), compensation="full"))
    # the hand design has no dead band yet: its efficiency rule is the share rule
    uncalibrated = AfodstControl(MODEL, AfodstGains())
    out = [(weighted.step(0.0, y).copy(), full.step(0.0, y).copy(), weighted.mu,
            uncalibrated.step(0.0, y).copy()) for y in ys]
    same = [np.array_equal(a, b) for a, b, mu, _ in out if mu == 0.5]
    moved = [not np.array_equal(a, b) for a, b, mu, _ in out if abs(mu - 0.5) > 0.05]
    assert all(same) and moved and all(moved)
    assert all(np.array_equal(a, c) for a, _, _, c in out)


def test_former_compensation_flag_of_gains_files_maps_to_the_rule():
    from controllers import AfodstGains

    assert AfodstGains.from_dict({"share_weighted_compensation": True}).compensation == "share"
    assert AfodstGains.from_dict({"share_weighted_compensation": False}).compensation == "full"
    with pytest.raises(ValueError, match="compensation"):
        AfodstGains(compensation="half")


@pytest.mark.parametrize("loss, eta", [(0.6, 0.4), (1.0, 0.0), (0.0, 1.0)])
def test_efficiency_estimate_recovers_the_torque_efficiency_from_the_residual(loss, eta):
    """An efficiency loss z_mulf shows in the observer as f = -z_mulf b1 u (observer.py);
    the regression must return eta = 1 - z_mulf and weight -f_hat fully above the floor,
    not at all for a dead EMA. A negligible dead band here, so the estimate is exact; a
    residual inside the dead band (a healthy EMA's friction) must read as eta = 1."""
    import dataclasses as dc

    from controllers import AfodstGains

    g = AfodstGains(compensation="efficiency", efficiency_time_s=0.05, efficiency_floor=0.3)
    # the Python form: its observer's fault estimate is set by hand below
    c = AfodstControl(MODEL, dc.replace(g, observer=dc.replace(g.observer,
                                                               indicator_deadband=1e-6)),
                      compiled=False)
    b1 = MODEL.torque_constant_n_m_a / MODEL.motor_inertia_kg_m2
    u = np.array([0.4, -0.7])
    for _ in range(2000):                       # 40 forgetting times
        c.observer.fault = [[0.0, -loss * b1 * u[0]], [0.0, -loss * b1 * u[1]]]
        w = c._compensation_weights(u)
    assert c.eta_hat == pytest.approx([eta, eta], abs=1e-6)
    assert w == pytest.approx((min(1.0, eta / 0.3),) * 2, abs=1e-6)
    banded = AfodstControl(MODEL, dc.replace(g, observer=dc.replace(g.observer,
                                                                    indicator_deadband=2500.0)),
                           compiled=False)
    for _ in range(500):
        banded.observer.fault = [[0.0, -2400.0], [0.0, 2400.0]]      # inside the band
        w = banded._compensation_weights(u)
    assert banded.eta_hat == [1.0, 1.0] and w == (1.0, 1.0)
