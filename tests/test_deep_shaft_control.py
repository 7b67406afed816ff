"""AFODST on the deep shaft: its fault indicator calibrated for the preset (not the lab's) and
the efficiency-based fault compensation, on short runs of the hoisting cycle."""

import numpy as np
import pytest

import twin
from twin.gains.factory import make_controller
from twin.gains.store import stored_indicator
from twin.gains.tuning import MEDIUM_FAULT_FRACTION, friction_bound
from twin.plant.faults import Fault

DEEP = twin.preset("deep-shaft")
WINDOW = (3.0, 7.0)        # s: the right EMA loses 60 % of its torque (as the cycle scenario)


def test_stored_indicators_sit_just_above_each_presets_friction_bound():
    """The dead band is the 99.9 % quantile of a healthy EMA's residual, which the drivetrain
    friction bounds at F_c/J_hs (observer.py): lab 0.1 N m / 4e-5 kg m^2 = 2500 rad/s^2,
    deep shaft 2 N m / 0.05 kg m^2 = 40 rad/s^2. A band copied between presets (the lab's
    2502 on the deep shaft) would be 60x off."""
    lab = make_controller("afodst", twin.preset("lab")).g
    deep = make_controller("afodst", DEEP).g
    assert friction_bound(twin.preset("lab")) == pytest.approx(2500.0)
    assert friction_bound(DEEP) == pytest.approx(40.0)
    lab_ratio = lab.observer.indicator_deadband / friction_bound(twin.preset("lab"))
    deep_ratio = deep.observer.indicator_deadband / friction_bound(DEEP)
    assert 1.0 <= lab_ratio < 1.01 and 1.0 <= deep_ratio < 1.25
    band, ref = stored_indicator("deep-shaft")        # the scale mapping's calibration
    tau = deep.observer.indicator_time_s
    assert ref == pytest.approx(MEDIUM_FAULT_FRACTION * tau * band)
    assert 1.0 <= band / friction_bound(DEEP) < 1.25
    # the stored deep-shaft design (tune --preset) carries its own, calibrated the same way
    assert deep.indicator_ref == pytest.approx(MEDIUM_FAULT_FRACTION * tau
                                               * deep.observer.indicator_deadband)
    assert deep.compensation == lab.compensation == "efficiency"


@pytest.fixture(scope="module")
def deep_runs():
    fault = [Fault("right", "efficiency", 0.6, *WINDOW)]
    return {name: twin.simulate(DEEP, "afodst", faults=faults, duration_s=8.0, seed=0)
            for name, faults in (("healthy", []), ("fault", fault))}


def test_mu_stays_at_half_without_a_fault(deep_runs):
    """The dead band is the 99.9 % quantile of the healthy residual, so a healthy run may
    cross it in rare samples (the deep-shaft design: 3 of 8000, by 1 %); mu is the equal split
    to round-off until the first crossing and moves by no more than 1e-4 after it."""
    r = deep_runs["healthy"]
    n = r.samples_done
    mu = r.telemetry["allocation_mu"][:n].ravel()
    band = make_controller("afodst", DEEP).g.observer.indicator_deadband
    over = (np.abs(r.telemetry["fault_estimate"][:n]) > band).any(axis=1)
    assert over.mean() <= 1e-3
    first = int(np.argmax(over)) if over.any() else n
    assert np.abs(mu[:first] - 0.5).max() < 1e-9  # exactly the equal split, to round-off
    assert np.abs(mu - 0.5).max() < 1e-4
    eta = r.telemetry["efficiency_estimate"][:n]
    assert np.all(eta[:first] == 1.0) and np.all(eta > 0.99)   # healthy reads healthy
    assert r.metrics()["within_regulation"]


def test_mu_moves_toward_the_healthy_ema_and_eta_hat_finds_the_loss(deep_runs):
    r = deep_runs["fault"]
    n, t = r.samples_done, r.time_s[: r.samples_done]
    mu = r.telemetry["allocation_mu"][:n]
    eta = r.telemetry["efficiency_estimate"][:n]
    before = t < WINDOW[0]
    settled = (t > WINDOW[0] + 1.0) & (t < WINDOW[1])
    assert np.abs(mu[before] - 0.5).max() < 1e-9
    assert mu[settled].min() > 0.8                 # the healthy left EMA takes the larger share
    assert np.all(eta[settled, 0] > 0.99)          # the healthy EMA reads healthy
    assert 0.3 < np.median(eta[settled, 1]) < 0.55  # true efficiency 0.4
    assert r.metrics()["within_regulation"]


def test_preset_calibration_holds_the_allocation_and_lands_near_the_friction_bound():
    """The calibration procedure itself, on a short stretch of the cycle (the stored value
    comes from the whole 98 s cycle): a band of the friction bound's order, the medium level
    derived from it, and no dependence on a band stored before (the run holds mu at 0.5)."""
    from twin.gains.tuning import calibrate_preset_indicator

    res = calibrate_preset_indicator("deep-shaft", duration_s=4.0)
    assert res["friction_bound"] == pytest.approx(40.0)
    assert 1.0 <= res["indicator_deadband"] / res["friction_bound"] < 1.25
    tau = make_controller("afodst", DEEP).g.observer.indicator_time_s
    assert res["indicator_ref"] == pytest.approx(MEDIUM_FAULT_FRACTION * tau
                                                 * res["indicator_deadband"])
