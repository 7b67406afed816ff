"""The opt-in step-1 variants of AFODST's dynamic surface control (controllers/dsc.py,
``DscGains.step1_split``): the default is the paper's law bit for bit, the stored gains and
their fingerprints are unchanged, and the "follow" variant keeps z (z3d(1) - z3d(2)) = X."""

from __future__ import annotations

import dataclasses
import hashlib
import json

import numpy as np
import pytest

from controllers import AfodstControl, AfodstGains, DesignModel, Measurements, registry
from controllers.dsc import DscGains, DynamicSurface
from twin.gains.store import stored_gains, stored_preset_entry
from twin.studies.campaign import gains_id

MODEL = DesignModel(torque_constant_n_m_a=0.3, motor_inertia_kg_m2=2e-4,
                    motor_damping_n_m_s_rad=1e-3, transmission_m_rad=2e-4,
                    ema_stiffness_n_m=5e5, sin_qx=0.5, current_limit_a=10.0,
                    sample_period_s=1e-3)


def _run(gains: AfodstGains, samples: int = 300) -> np.ndarray:
    """The currents of an AFODST fed random measurements (fixed seed)."""
    ctl = AfodstControl(MODEL, gains)
    rng = np.random.default_rng(7)
    scale = np.array([[1.0], [1.0], [10.0], [1e-4], [1e-3], [10.0], [0.1]])
    return np.array([ctl.step(k * 1e-3, Measurements.view(rng.normal(size=(7, 2)) * scale))
                     for k in range(samples)])


def test_default_is_the_papers_split_bit_for_bit():
    assert DscGains().step1_split == "paper" and DscGains().common_mode_rate == 0.0
    dsc = DynamicSurface(MODEL, DscGains())
    for mu in (0.0, 0.099, 0.5, 0.77, 1.0):
        z3d = dsc.virtual_speeds(0.37, np.array([1e-4, -2e-4]), mu)
        z = MODEL.transmission_m_rad
        assert z3d == [mu * dsc.x / z, (mu - 1.0) * dsc.x / z]       # eq. 35, exactly
    paper = _run(AfodstGains())
    explicit = _run(AfodstGains(dsc=DscGains(step1_split="paper", common_mode_rate=0.0)))
    assert np.array_equal(paper, explicit)
    # a position-loop rate alone does not change the paper's split
    assert np.array_equal(paper, _run(AfodstGains(dsc=DscGains(common_mode_rate=0.2))))


@pytest.mark.parametrize("health", [0.0, 0.4, 1.0])
def test_follow_keeps_the_difference_x(health):
    dsc = DynamicSurface(MODEL, DscGains(step1_split="follow", common_mode_rate=0.3))
    pos, vel = np.array([0.01, -0.02]), np.array([3e-4, -1e-4])
    for weak in (0, 1):
        z3d = dsc.virtual_speeds(0.37, vel, 0.2, pos + 0.005, health, weak)
        assert MODEL.transmission_m_rad * (z3d[0] - z3d[1]) == pytest.approx(dsc.x, rel=1e-9)


def test_follow_at_full_health_is_the_papers_law_and_at_zero_follows_the_weak_carriage():
    z, vel = MODEL.transmission_m_rad, np.array([3e-4, -1e-4])
    dsc = DynamicSurface(MODEL, DscGains(step1_split="follow"))
    mu = 0.3
    z3d = dsc.virtual_speeds(0.37, vel, mu, np.zeros(2), 1.0, 0)
    np.testing.assert_allclose(z3d, [mu * dsc.x / z, (mu - 1) * dsc.x / z], rtol=1e-12)
    z3d = dsc.virtual_speeds(0.37, vel, mu, np.zeros(2), 0.0, 0)
    np.testing.assert_allclose(z3d, [(mu * dsc.x + vel[0]) / z, ((mu - 1) * dsc.x + vel[0]) / z],
                               rtol=1e-12)


def test_unknown_split_and_negative_rate_are_refused():
    for bad in ("mine", "own", "gated"):             # measured and left out (docs)
        with pytest.raises(ValueError, match="step1_split"):
            DscGains(step1_split=bad)
    with pytest.raises(ValueError, match="common_mode_rate"):
        DscGains(common_mode_rate=-1.0)
    with pytest.raises(registry.ControllerError):
        registry.get("afodst").gains_from_dict({"dsc": {"step1_split": "mine"}})


def test_stored_gains_load_and_keep_their_fingerprints():
    """Opt-in fields at their default are left out of the stored form and the fingerprint: a
    gains file written before they existed reads the same, campaign rows keep their ids."""
    g = AfodstGains()
    old = dataclasses.asdict(g)
    for key in ("step1_split", "common_mode_rate"):
        del old["dsc"][key]
    assert registry.identity_dict(g) == old
    text = json.dumps(old, sort_keys=True, default=repr)
    assert gains_id(g) == hashlib.sha256(text.encode()).hexdigest()[:12]
    assert registry.get("afodst").gains_from_dict(old) == g
    stored = stored_gains("afodst")
    if stored is not None:
        assert stored.dsc.step1_split == "paper"
    opted = dataclasses.replace(g, dsc=dataclasses.replace(g.dsc, step1_split="follow"))
    assert registry.identity_dict(opted)["dsc"]["step1_split"] == "follow"
    assert gains_id(opted) != gains_id(g)
    assert registry.get("afodst").gains_from_dict(registry.identity_dict(opted)) == opted


def test_stored_designs_keep_the_fingerprints_of_the_committed_campaigns():
    """docs/campaign/campaign.json (lab) and deep_shaft.json name AFODST's gains by these."""
    assert gains_id(stored_gains("afodst")) == "04d765fedf94"
    deep = stored_preset_entry("afodst", "deep-shaft")["design"]["gains"]
    assert gains_id(registry.get("afodst").gains_from_dict(deep)) == "2d4cbcd0513a"


@pytest.mark.slow
def test_follow_holds_a_dead_back_driven_ema_on_the_deep_shaft():
    """docs/deep_shaft.md: the empty skip loaded at the bottom with the left EMA dead. The
    paper's split drives the healthy carriage the wrong way until a rope goes slack; "follow"
    keeps dF/F_avg inside the 10 % band with both ropes taut."""
    import twin
    from twin.io.scenario import Scenario
    base = Scenario.load("deep_shaft_load")
    p = base.params()
    g = twin.make_controller("afodst", p).g
    dead = [twin.Fault("left", "efficiency", 1.0, 5.0, 15.0)]
    runs = {}
    for split, rate in (("paper", 0.0), ("follow", 0.2)):
        gains = dataclasses.replace(g, dsc=dataclasses.replace(g.dsc, step1_split=split,
                                                               common_mode_rate=rate))
        runs[split] = twin.simulate(p, "afodst", gains=gains, faults=dead, duration_s=16.0,
                                    profile=base.profile_obj(p), events=base.events).metrics()
    assert runs["paper"]["max_ratio"] > 0.10
    assert runs["follow"]["max_ratio"] < 0.01 and runs["follow"]["slack_s"] == 0.0
