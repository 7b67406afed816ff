"""Rerun recordings (issue 5), read back with rerun's own reader (``rr.chunk.RrdReader``)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import rerun as rr

import controllers
from controllers.base import Measurements
from twin import design_model, simulate
from twin.errors import BadInput, SimulationDiverged
from twin.io import recording
from twin.io.outputs import TRACE_COLUMNS, trace_table
from twin.plant.faults import Fault
from twin.plant.mujoco_plant import choose_timestep
from twin.plant.params import PRESETS
from twin.sim.rollout import FRAME_EVERY

LAB = PRESETS["lab"]
DT = choose_timestep(LAB)


def _meta(controller: str, plant: str = "mujoco") -> dict:
    return {"preset": "lab", "controller": controller, "plant": plant, "condition": 4,
            "seed": 0, "duration_s": 1.5, "control_period_s": LAB.control_period_s,
            "timestep_s": DT}


@pytest.fixture(scope="module")
def pid_run():
    """1.5 s of the lab rig under pid with the condition-4 fault from 1 s (hoisting from
    0.5 s), so carriages, skip and drum all move."""
    faults = [Fault("right", "efficiency", 1.0, 1.0, 1.5),
              Fault("right", "resistance", 0.1, 1.0, 1.5)]
    return simulate(LAB, controllers.PidControl(design_model(LAB)), faults=faults,
                    duration_s=1.5, meta=_meta("pid"))


class _Diverging:
    """pid that reports a divergence at ``at_s`` (the way the sampled loop does)."""

    name, brakes_on = "pid", False
    telemetry_keys = {"fault_indicator": 2, "allocation_mu": 1, "speed_estimate": 2,
                      "gains": 3}

    def __init__(self, at_s: float | None = None):
        self.inner = controllers.PidControl(design_model(LAB))
        self.at_s = at_s
        self.telemetry: dict = {}

    def reset(self) -> None:
        self.inner.reset()

    def step(self, t: float, y: Measurements) -> np.ndarray:
        if self.at_s is not None and t >= self.at_s:
            raise SimulationDiverged(t, "left rope tension (N)", 1e9)
        self.telemetry = {"fault_indicator": np.array([t, -t]), "allocation_mu": 0.5 + t,
                          "speed_estimate": y.motor_speed_rad_s.copy(),
                          "gains": np.array([1.0, 2.0, 3.0])}
        return self.inner.step(t, y)


def _chunks(path, store=None):
    return list(rr.chunk.RrdReader(path).stream(store=store))


def _column(chunks, entity: str, component: str) -> tuple[np.ndarray, list]:
    """(sim_time in s, values) of one component over every temporal chunk of an entity."""
    times, values = [], []
    for c in chunks:
        if c.entity_path != entity or c.is_static:
            continue
        rb = c.to_record_batch()
        if component not in rb.schema.names:
            continue
        times.append(rb.column(recording.TIMELINE).cast("int64").to_numpy() * 1e-9)
        values += rb.column(component).to_pylist()
    if not times:
        return np.zeros(0), []
    t = np.concatenate(times)
    order = np.argsort(t, kind="stable")
    return t[order], [values[i] for i in order]


def _static(chunks, entity: str, component: str):
    for c in chunks:
        if c.entity_path == entity and c.is_static:
            rb = c.to_record_batch()
            if component in rb.schema.names:
                return rb.column(component).to_pylist()[0]
    raise AssertionError(f"no static {component} on {entity}")


def _vectors(chunks, entity: str, component: str, width: int) -> tuple[np.ndarray, np.ndarray]:
    """One vector per row (Transform3D translations, quaternions), as (rows, width)."""
    t, v = _column(chunks, entity, component)
    return t, np.array(v, dtype=float).reshape(len(t), width)


def _text(chunks, entity: str) -> str:
    (text,) = _static(chunks, entity, "TextDocument:text")
    return text


def _scalars(chunks, entity: str) -> tuple[np.ndarray, np.ndarray]:
    t, v = _column(chunks, entity, "Scalars:scalars")
    return t, np.array(v, dtype=float).reshape(len(t), -1).squeeze(-1) if v else np.zeros(0)


def test_tension_series_one_row_per_sample_matching_the_trace(pid_run, tmp_path):
    out = tmp_path / "run.rrd"
    recording.write_recording(pid_run, out, LAB)
    chunks = _chunks(out)
    table = trace_table(pid_run)
    col = {name: table[:, i] for i, name in enumerate(TRACE_COLUMNS)}
    for entity, name in (("tension/left", "tension_left_n"), ("tension/right", "tension_right_n"),
                         ("tension/diff", "tension_diff_n"), ("tension/ratio", "tension_ratio")):
        t, v = _scalars(chunks, "/" + entity)
        assert len(t) == pid_run.samples_done == 1500, entity
        np.testing.assert_allclose(t, col["time_s"], atol=1e-9)           # ns timeline
        np.testing.assert_array_equal(v, col[name])                      # float64, unchanged
    names = _static(chunks, "/tension/left", "SeriesLines:names")
    assert names == ["left (N)"]
    t, v = _scalars(chunks, "/ema/right/current_cmd")
    np.testing.assert_array_equal(v, pid_run.current_cmd_a[:, 1])
    t, v = _scalars(chunks, "/faults/right/injected")
    assert v[t < 1.0].max() == 0 and v[t >= 1.0].min() > 0                # fault from 1 s
    t, v = _scalars(chunks, "/tension/ratio_limits/upper")
    np.testing.assert_array_equal(v, [0.1, 0.1])


def test_telemetry_maps_two_columns_to_left_right(tmp_path):
    r = simulate(LAB, _Diverging(), faults=[], duration_s=0.3, meta=_meta("pid"))
    out = tmp_path / "telemetry.rrd"
    recording.write_recording(r, out, LAB)
    chunks = _chunks(out)
    t, left = _scalars(chunks, "/observer/left/indicator")
    _, right = _scalars(chunks, "/observer/right/indicator")
    np.testing.assert_allclose(left, t, atol=1e-12)
    np.testing.assert_allclose(right, -t, atol=1e-12)
    _, mu = _scalars(chunks, "/allocation/mu")
    np.testing.assert_allclose(mu, 0.5 + t, atol=1e-12)
    _, est = _scalars(chunks, "/observer/right/estimate")
    np.testing.assert_array_equal(est, r.motor_speed_rad_s[:, 1])
    _, gains = _column(chunks, "/controller/gains", "Scalars:scalars")
    assert len(gains) == r.samples_done and gains[0] == [1.0, 2.0, 3.0]


def test_3d_scene_follows_the_stored_frames(pid_run, tmp_path):
    """At true scale the skip and carriage bodies sit where the rollout recorded them and each
    vertical rope runs from its sheave down to its load cell."""
    out = tmp_path / "true.rrd"
    recording.write_recording(pid_run, out, LAB, exaggeration=1.0)
    chunks = _chunks(out)
    frames = pid_run.frame_samples
    assert len(frames) == 1500 // FRAME_EVERY
    t, skip = _vectors(chunks, "/hoist/skip", "Transform3D:translation", 3)
    np.testing.assert_allclose(t, pid_run.time_s[frames], atol=1e-9)
    np.testing.assert_allclose(skip[:, 2], pid_run.skip_position_m[frames], atol=1e-6)
    assert skip[-1, 2] - skip[0, 2] > 0.01                      # it hoists
    _, carriage = _vectors(chunks, "/hoist/left_carriage", "Transform3D:translation", 3)
    # translations are float32: 0.24 um resolution at the 2.5 m headgear height
    np.testing.assert_allclose(carriage[:, 2] - LAB.vertical_rope_length_m,
                               pid_run.carriage_m[frames, 0], atol=3e-7)
    _, drum = _vectors(chunks, "/hoist/drum", "Transform3D:quaternion", 4)
    angle = 2 * np.arctan2(drum[:, 0], drum[:, 3])                       # xyzw, about x
    np.testing.assert_allclose(angle, pid_run.drum_angle_rad[frames], atol=1e-5)
    # ropes: catenary from the drum surface ... vertical span down to the rope end
    _, strips = _column(chunks, "/hoist/ropes", "LineStrips3D:strips")
    ropes = np.array(strips)                      # (frames, 2 sides, points, 3)
    assert ropes.shape[:2] == (len(frames), 2)
    drum_centre = np.array([0.0, LAB.sheave_radius_m + LAB.catenary_length_m * math.cos(
        math.radians(LAB.catenary_angle_deg)), LAB.vertical_rope_length_m -
        LAB.catenary_length_m * LAB.sin_qx])
    start = ropes[:, :, 0, 1:] - drum_centre[1:]
    np.testing.assert_allclose(np.linalg.norm(start, axis=-1), LAB.drum_radius_m, rtol=1e-3)
    assert np.all(start[..., 1] > 0)                            # off the top of the drum
    over = ropes[:, 0, :, 2].max(axis=1) - carriage[:, 2]       # ... and over the sheave
    np.testing.assert_allclose(over, LAB.sheave_radius_m, rtol=0.01)
    span = ropes[:, :, -2, 2] - ropes[:, :, -1, 2]      # last node above the rope end (N = 1)
    np.testing.assert_allclose(span, pid_run.vertical_length_m[frames], atol=2e-4)
    np.testing.assert_allclose(ropes[:, :, -1, 0], [[-0.1, 0.1]] * len(frames), atol=1e-6)
    _, links = _column(chunks, "/hoist/load_cells", "LineStrips3D:strips")
    links = np.array(links)
    np.testing.assert_allclose(links[:, :, 0], ropes[:, :, -1], atol=1e-6)   # rope end
    np.testing.assert_allclose(links[:, 0, 1, 2], skip[:, 2], atol=1e-4)    # on the skip
    stretch = links[:, :, 0, 2] - links[:, :, 1, 2]             # the load cell: T / k_cn
    np.testing.assert_allclose(stretch, pid_run.tension_n[frames] / LAB.link_stiffness_n_m,
                               rtol=0.02)
    # static geometry from the model: the skip box and the drum shell
    (half,) = _static(chunks, "/hoist/skip/skip_body", "Boxes3D:half_sizes")
    assert half == pytest.approx(np.array([0.9, 0.5, 0.9]) * LAB.rope_spacing_m)
    assert _static(chunks, "/hoist/drum/drum_shell", "Cylinders3D:radii") == pytest.approx(
        [LAB.drum_radius_m])


def test_exaggeration_scales_motion_and_is_labelled(pid_run, tmp_path):
    out = tmp_path / "x1000.rrd"
    recording.write_recording(pid_run, out, LAB)                 # lab default: x1000
    chunks = _chunks(out)
    frames = pid_run.frame_samples
    _, carriage = _vectors(chunks, "/hoist/right_carriage", "Transform3D:translation", 3)
    dz = carriage[:, 2] - carriage[0, 2]
    moved = pid_run.carriage_m[frames, 1] - pid_run.carriage_m[0, 1]
    assert np.abs(moved).max() > 1e-6
    np.testing.assert_allclose(dz, 1000 * moved, atol=1e-6)
    assert "x1000" in _static(chunks, "/hoist/label", "Points3D:labels")[0]
    assert "exaggerated x1000" in _text(chunks, "/about")


def test_blueprint_is_stored(pid_run, tmp_path):
    out = tmp_path / "bp.rrd"
    recording.write_recording(pid_run, out, LAB)
    reader = rr.chunk.RrdReader(out)
    (bp,) = reader.blueprints()
    assert bp.application_id == recording.APPLICATION_ID
    views, queries = {}, []
    for c in _chunks(out, bp):
        rb = c.to_record_batch()
        if "ViewBlueprint:display_name" in rb.schema.names:
            views[rb.column("ViewBlueprint:display_name").to_pylist()[0][0]] = \
                rb.column("ViewBlueprint:class_identifier").to_pylist()[0][0]
        if "ViewContents:query" in rb.schema.names:
            queries += rb.column("ViewContents:query").to_pylist()[0]
    assert views["Hoist 3D: carriage and skip motion x1000 (exaggerated)"] == "3D"
    assert views["Rope tension at the load cells (N)"] == "TimeSeries"
    assert views["EMA q-axis current (A)"] == "TimeSeries"
    assert views["Injected faults (ground truth)"] == "TimeSeries"
    assert "+ /tension/left" in queries and "+ /hoist/**" in queries


def test_failed_run_leaves_a_readable_recording_with_its_error(tmp_path):
    with pytest.raises(SimulationDiverged) as info:
        simulate(LAB, _Diverging(at_s=0.4), faults=[], duration_s=1.0, meta=_meta("pid"))
    partial = info.value.rollout
    assert partial.samples_done == 400
    out = tmp_path / "failed.rrd"
    recording.write_recording(partial, out, LAB, error=str(info.value))
    chunks = _chunks(out)
    t, _ = _scalars(chunks, "/tension/left")
    assert len(t) == 400
    _, skip = _column(chunks, "/hoist/skip", "Transform3D:translation")
    assert len(skip) == 20                            # frames 0, 20, ..., 380 only
    t, text = _column(chunks, "/events", "TextLog:text")
    _, level = _column(chunks, "/events", "TextLog:level")
    errors = [(ti, x) for ti, (x,), (lv,) in zip(t, text, level, strict=True) if lv == "ERROR"]
    assert errors == [(pytest.approx(0.4), str(info.value))]
    assert "The run stopped" in _text(chunks, "/about")


def test_file_is_complete_or_absent(pid_run, tmp_path, monkeypatch):
    out = tmp_path / "keep.rrd"
    out.write_bytes(b"previous recording")

    def broken(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(recording, "_log_scene", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        recording.write_recording(pid_run, out, LAB)
    assert out.read_bytes() == b"previous recording"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.rrd"]     # no temporary left
    with pytest.raises(RuntimeError):
        recording.write_recording(pid_run, tmp_path / "new.rrd", LAB)
    assert not (tmp_path / "new.rrd").exists()


def test_bad_data_raises_instead_of_a_silently_short_recording(pid_run, tmp_path,
                                                                monkeypatch):
    """rerun drops a malformed column with a warning unless in strict mode; a series one
    sample short must fail the write, not leave a recording without it."""
    good = recording.signal_series

    def one_short(r, n=None):
        out = good(r, n)
        out[0] = dataclasses.replace(out[0], values=out[0].values[:-1])
        return out

    monkeypatch.setattr(recording, "signal_series", one_short)
    with pytest.raises(ValueError, match="same length"):
        recording.write_recording(pid_run, tmp_path / "bad.rrd", LAB)
    assert list(tmp_path.iterdir()) == []


def test_rerun_switched_off_is_an_error_not_a_missing_file(pid_run, tmp_path, monkeypatch):
    monkeypatch.setenv("RERUN", "off")
    with pytest.raises(BadInput, match="RERUN=off"):
        recording.write_recording(pid_run, tmp_path / "off.rrd", LAB)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", [["run", "--duration", "0.05", "--json", "{d}/r.json"],
                                     ["table2", "--duration", "0.05"]])
def test_rerun_switched_off_is_refused_before_the_run(tmp_path, monkeypatch, capsys, command):
    """--record with RERUN=off: exit 2 before anything runs (it was refused after the run,
    and the run's --json was never written)."""
    from twin.io.cli import main
    monkeypatch.setenv("RERUN", "off")
    def no_run(*args, **kwargs):
        raise AssertionError("the run started")
    monkeypatch.setattr("twin.api.simulate", no_run)
    monkeypatch.setattr("twin.studies.table2.run_table2", no_run)
    record = str(tmp_path / ("r.rrd" if command[0] == "run" else "rec"))
    assert main([*(c.format(d=tmp_path) for c in command), "-q", "--record", record]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--record: rerun logging is switched off" in err
    assert list(tmp_path.iterdir()) == []


def test_ode_frames_give_a_note_not_a_scene(pid_run, tmp_path):
    ode = dataclasses.replace(pid_run, meta=_meta("pid", plant="ode"),
                              frame_qpos=np.zeros((len(pid_run.frame_qpos), 7)))
    out = tmp_path / "ode.rrd"
    recording.write_recording(ode, out, LAB)
    chunks = _chunks(out)
    assert not [c for c in chunks if c.entity_path.startswith("/hoist")]
    assert "no 3D scene" in _text(chunks, "/about")
    assert len(_scalars(chunks, "/tension/left")[0]) == 1500


def test_comparison_puts_each_controller_under_its_prefix(pid_run, tmp_path):
    none = simulate(LAB, controllers.NoControl(), faults=[], duration_s=1.5, meta=_meta("none"))
    out = tmp_path / "cmp.rrd"
    recording.write_comparison({"pid": pid_run, "none": none}, out, LAB)
    chunks = _chunks(out)
    _, pid_diff = _scalars(chunks, "/pid/tension/diff")
    _, none_diff = _scalars(chunks, "/none/tension/diff")
    np.testing.assert_array_equal(pid_diff, pid_run.tension_n[:, 0] - pid_run.tension_n[:, 1])
    np.testing.assert_array_equal(none_diff, none.tension_n[:, 0] - none.tension_n[:, 1])
    assert _static(chunks, "/none/tension/diff", "SeriesLines:names")[0].startswith("none ")
    offsets = [_static(chunks, f"/{n}/hoist", "Transform3D:translation")[0] for n in
               ("pid", "none")]
    assert offsets[0] != offsets[1]                                   # side by side
    (bp,) = rr.chunk.RrdReader(out).blueprints()
    queries = [q for c in _chunks(out, bp) if "ViewContents:query" in c.to_record_batch()
               .schema.names for q in c.to_record_batch().column("ViewContents:query")
               .to_pylist()[0]]
    assert "+ /pid/tension/diff" in queries and "+ /none/tension/diff" in queries


def test_fault_windows_merge_sine_zeros():
    t = np.arange(0, 3, 1e-3)
    injected = np.where((t >= 1) & (t < 2), np.abs(np.sin(5 * np.pi * t)), 0.0)
    injected[1200] = 0.0                              # a zero crossing inside the window
    assert recording.fault_windows(t, injected) == [(1.0, pytest.approx(1.999))]
    assert recording.fault_windows(t, np.zeros_like(t)) == []


def test_cli_run_record(tmp_path):
    from twin.io.cli import main

    out = tmp_path / "cli.rrd"
    assert main(["run", "--controller", "pid", "--duration", "0.5", "--record", str(out)]) == 0
    t, _ = _scalars(_chunks(out), "/tension/left")
    assert len(t) == 500
