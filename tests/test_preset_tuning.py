"""The per-preset design procedure (``hoist-twin tune --preset deep-shaft``): one method for
every controller, a force mapping that covers every gain in newtons, an early stop that does
not change a score, and the stored designs used by default on the deep shaft."""

import dataclasses
import math

import numpy as np
import pytest

import twin
from controllers import registry
from twin.gains import store, tuning
from twin.gains.factory import default_gains, make_controller
from twin.gains.scaling import force_scale, get_path, scaled, with_point
from twin.io.cli import main, preset_cases

DEEP = twin.preset("deep-shaft")


def _paths(obj, prefix=""):
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            yield from _paths(v, f"{prefix}{f.name}.")
        else:
            yield f"{prefix}{f.name}", v


# Gains in newtons (or N/s) that the ``_n`` naming does not show: the DSC's robust term
# eta1 on dF' (controllers/dsc.py, N/s).
NEWTONS_BY_DOCSTRING = {"afodst": {"dsc.eta1"}}


@pytest.mark.parametrize("name", registry.tuned_names())
def test_force_mapping_covers_every_gain_in_newtons(name):
    """Every gain in newtons maps with the force scale and nothing else does: a boundary
    layer, reference or normalisation left at the lab's newtons is off by 6906 on the deep
    shaft (AFSMC's 0.5 N boundary made a relay there)."""
    base = store.stored_gains(name)
    newtons = {p for p, _ in _paths(base) if p.endswith("_n")} | \
        NEWTONS_BY_DOCSTRING.get(name, set())
    assert set(registry.get(name).force_gains) == newtons
    mapped = scaled(name, base, 1.0, 3.0)
    for path, value in _paths(base):
        if isinstance(value, float):
            assert get_path(mapped, path) == (3.0 * value if path in newtons else value), path
    assert default_gains(name, twin.preset("lab")) == base     # the lab maps with 1: as is


def test_candidates_are_the_same_sobol_points_for_every_controller():
    """One method: the same unit-cube points, each gain spanning the registry's ratio hi/lo
    centred (geometrically) on the mapped design."""
    budget = 8
    unit = {}
    for name in registry.tuned_names():
        centre = tuning.mapped_design(name, "deep-shaft")
        pts = tuning.centred_candidates(name, centre, budget)
        assert len(pts) == budget
        box = tuning.space(name)
        rows = []
        for pt in pts:
            row = []
            for path, (lo, hi) in box.items():
                x = math.log(pt[path] / get_path(centre, path)) / math.log(hi / lo) + 0.5
                assert 0.0 <= x <= 1.0
                row.append(x)
            rows.append(row)
        unit[name] = np.array(rows)
    first = unit[registry.tuned_names()[0]]
    for name, rows in unit.items():
        np.testing.assert_allclose(rows, first, atol=1e-9, err_msg=name)
    bad = dataclasses.replace(store.stored_gains("pid"), kd_tension=0.0)
    with pytest.raises(ValueError, match="kd_tension"):
        tuning.centred_candidates("pid", bad, 2)


def test_mapped_design_is_the_lab_gains_time_and_force_scaled():
    for name in registry.tuned_names():
        expected = scaled(name, store.stored_gains(name), store.stored_scale(name, "deep-shaft"),
                          force_scale(DEEP))
        expected = with_point(expected, dict(registry.get(name).preset_design))
        assert tuning.mapped_design(name, "deep-shaft") == expected
    assert tuning.mapped_design("afsmc", "deep-shaft").switch_gain_ratio == 1.0


def test_afsmc_designed_leak_bounds_the_switching_gain():
    """eta = phi'(0) gamma / (r K_af): the steady Khat = gamma |s| / eta adds at most r K_af
    to the loop gain inside the boundary layer; r = 0 (the lab's) keeps eta as given."""
    from controllers.afsmc import SWITCH_SLOPE, AfsmcControl, AfsmcGains, fuzzy_switch
    from twin.plant.params import design_model

    h = 1e-6
    assert SWITCH_SLOPE == pytest.approx((fuzzy_switch(h) - fuzzy_switch(-h)) / (2 * h),
                                         rel=1e-6)
    model = design_model(twin.preset("lab"))
    g = AfsmcGains(k_af=2.0, gamma=5.0, eta=0.1, boundary_n=0.5)
    assert AfsmcControl(model, g).eta == 0.1
    designed = AfsmcControl(model, dataclasses.replace(g, switch_gain_ratio=0.5))
    assert designed.eta == pytest.approx(SWITCH_SLOPE * 5.0 / (0.5 * 2.0))
    # a constant error at the layer's edge: Khat settles at gamma s_b / eta, adding r K_af
    c = AfsmcControl(model, dataclasses.replace(g, switch_gain_ratio=0.5, surface_lambda=1e-9))
    y = _measurements(model, d_f=0.5)
    for k in range(20_000):            # 20 s at 1 kHz, ~80 leak time constants
        c.step(k * model.sample_period_s, y)
    added = c.k_hat * SWITCH_SLOPE / g.boundary_n
    assert added == pytest.approx(0.5 * g.k_af, rel=0.02)
    assert make_controller("afsmc", twin.preset("lab")).eta == store.stored_gains("afsmc").eta


def _measurements(model, d_f):
    from controllers.base import Measurements

    y = Measurements.zeros()
    y.tension_n[:] = (10.0 + d_f, 10.0)
    return y


@pytest.fixture(scope="module")
def short_hoist():
    """The first 3 s of the hoisting cycle at 2 rope segments (cheap, and enough to tell an
    unstable loop from a stable one)."""
    case = preset_cases("deep-shaft")[0]
    assert case.label == "deep_shaft_cycle" and case.events == ()
    return dataclasses.replace(case, duration_s=3.0).at_segments(2)


def test_early_stop_gives_the_same_score(short_hoist):
    g = tuning.mapped_design("afodst", "deep-shaft")
    full = tuning.case_max_ratio("afodst", g, short_hoist, early_stop=False)
    assert 0.0 < full < 0.10
    assert tuning.case_max_ratio("afodst", g, short_hoist) == full
    bad = dataclasses.replace(g, dsc=dataclasses.replace(g.dsc, f_ref_n=5e4))   # 5 kN off
    assert tuning.case_max_ratio("afodst", bad, short_hoist, early_stop=False) == math.inf
    assert tuning.case_max_ratio("afodst", bad, short_hoist) == math.inf


def test_stored_designs_are_the_defaults_on_the_deep_shaft_and_stay_in_band(short_hoist):
    for name in registry.tuned_names():
        design = store.stored_design(name, "deep-shaft")
        assert design is not None, name
        assert default_gains(name, DEEP) == design
        assert default_gains(name, short_hoist.params) == design       # any overrides
        entry = store.stored_preset_entry(name, "deep-shaft")["design"]
        assert entry["command"].startswith("hoist-twin tune --preset deep-shaft")
        assert entry["budget"] == tuning.PRESET_DESIGN_BUDGET
        assert 0.0 < tuning.case_max_ratio(name, design, short_hoist) < 0.10, name


def test_preset_design_cli_refusals(capsys):
    assert main(["tune", "--scale-only", "--dry-run"]) == 2
    assert "--scale-only" in capsys.readouterr().err
    assert main(["tune", "--preset", "deep-shaft", "--scale-only", "--indicator-only",
                 "--dry-run"]) == 2
    assert "--scale-only" in capsys.readouterr().err
    assert main(["tune", "--preset", "deep-shaft", "--workers", "0", "--dry-run"]) == 2
    assert "--workers" in capsys.readouterr().err
