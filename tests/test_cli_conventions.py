"""Command-line conventions (issue 15): --version and ``python -m twin``, help text for every
flag, ``--json -`` prints only JSON on stdout for every command, progress on stderr that
``--quiet`` silences, ``run --plot``."""

from __future__ import annotations

import argparse
import doctest
import json
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import pytest

from twin.io import plot
from twin.io.cli import build_parser, main, version

ROOT = Path(__file__).resolve().parent.parent


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


def test_version_flag_and_python_m_twin(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"hoist-twin {version()}"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-m", "twin", "--version"], capture_output=True,
                       text=True, env=env, timeout=120)
    assert p.returncode == 0 and p.stdout.startswith("hoist-twin ")
    p = subprocess.run([sys.executable, "-m", "twin", "run", "--duration", "bad"],
                       capture_output=True, text=True, env=env, timeout=120)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1


def test_every_flag_of_every_command_has_help():
    missing = []
    for name, sub in _subparsers(build_parser()).items():
        assert sub.description, name
        for a in sub._actions:
            if isinstance(a, argparse._HelpAction):
                continue
            if not a.help or a.help == argparse.SUPPRESS:
                missing.append(f"{name} {'/'.join(a.option_strings) or a.dest}")
    assert not missing, missing


def test_every_command_that_takes_json_has_quiet():
    for name, sub in _subparsers(build_parser()).items():
        flags = {o for a in sub._actions for o in a.option_strings}
        assert "--quiet" in flags, name


JSON_COMMANDS = {
    "run": ["run", "--controller", "pid", "--duration", "0.3"],
    "params": ["params", "--preset", "deep-shaft"],
    "modes": ["modes", "--preset", "lab"],
    "validate": ["validate", "--cases", "a,b"],
    "table2": ["table2", "--duration", "0.6"],
    "bench": ["bench", "--duration", "0.2"],
}


def _strict_json(text: str):
    """Standard JSON only: Python's reader would also take NaN and Infinity."""
    def refuse(name: str):
        raise ValueError(f"non-standard JSON constant {name}")
    return json.loads(text, parse_constant=refuse)


@pytest.mark.parametrize("name", sorted(JSON_COMMANDS))
def test_json_dash_prints_only_json_on_stdout(name, capsys):
    assert main([*JSON_COMMANDS[name], "--json", "-"]) == 0
    out, err = capsys.readouterr()
    _strict_json(out)                           # the whole of stdout is one JSON document
    if name in ("run", "validate", "table2", "bench"):
        assert err.strip()                      # the human text went to stderr instead


def test_campaign_json_dash_prints_only_json(tmp_path, capsys):
    assert main(["campaign", "--controllers", "pid", "--kinds", "efficiency", "--sides", "left",
                 "--magnitudes", "0.5", "--onsets", "0.2", "--loads", "1", "--duration", "0.5",
                 "--window", "0.2", "--workers", "1", "--csv", str(tmp_path / "c.csv"),
                 "--json", "-"]) == 0
    out, err = capsys.readouterr()
    assert _strict_json(out)["summary"] and "1 cases" in err


def test_export_mjcf_stdout_is_only_the_model(capsys):
    assert main(["export-mjcf", "--preset", "lab"]) == 0
    out, err = capsys.readouterr()
    mujoco.MjModel.from_xml_string(out)
    assert err == ""


def test_progress_on_stderr_and_quiet_silences_it(tmp_path, capsys):
    argv = ["table2", "--duration", "0.6", "--json", str(tmp_path / "t.json")]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert "table2: 100%" in err and "| condition |" in out
    assert main([*argv, "--figures", str(tmp_path / "f"), "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert err == "" and "| condition |" in out
    assert main(["run", "--duration", "0.3", "--plot", str(tmp_path / "r.png"), "-q"]) == 0
    assert capsys.readouterr().err == ""


def test_run_plot_writes_a_figure(tmp_path, capsys):
    out = tmp_path / "run.png"
    assert main(["run", "--controller", "pid", "--condition", "4", "--duration", "3",
                 "--plot", str(out)]) == 0
    assert out.stat().st_size > 30_000 and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert f"wrote {out}" in capsys.readouterr().err


@pytest.mark.parametrize("path", ["run.jpg", "missing/run.png"])
def test_run_plot_bad_path_exits_2_before_the_run(tmp_path, path, capsys):
    assert main(["run", "--duration", "12", "--plot", str(tmp_path / path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--plot" in err


@pytest.mark.parametrize("cases", ["a,z", "", " ", "a,,b"])
def test_validate_bad_cases_exit_2(capsys, cases):
    assert main(["validate", "--cases", cases]) == 2      # "" is no list, not "all cases"
    assert "--cases" in capsys.readouterr().err


def test_plot_docstring_example_runs():
    result = doctest.testmod(plot)
    assert result.attempted > 0 and result.failed == 0


@pytest.mark.parametrize("duration", ["0", "-1", "nan", "inf", "1e12", "1e-5"])
def test_bench_bad_duration_exits_2_before_any_run(capsys, duration):
    assert main(["bench", "-q", "--duration", duration]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("hoist-twin bench: --duration:")


def test_mujoco_warnings_leave_no_log_file_in_the_working_directory(tmp_path, monkeypatch,
                                                                      capfd):
    """The command line routes MuJoCo's warnings to one stderr line: MuJoCo's own handler
    would also append them to MUJOCO_LOG.TXT in the working directory."""
    monkeypatch.chdir(tmp_path)
    saved = mujoco.get_mju_user_warning()
    try:
        assert main(["params", "--json", str(tmp_path / "p.json")]) == 0
        m = mujoco.MjModel.from_xml_string(
            '<mujoco><option timestep="0.1"/><worldbody><body><joint type="slide" '
            'stiffness="1e12"/><geom size=".1" mass="1e-6"/></body></worldbody></mujoco>')
        d = mujoco.MjData(m)
        d.qpos[0] = 1.0
        mujoco.mj_step(m, d, nstep=20)                    # blows up: a bad-acceleration warning
        assert d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0
    finally:
        mujoco.set_mju_user_warning(saved)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    err = capfd.readouterr().err
    assert "hoist-twin: MuJoCo: " in err and "Nan, Inf or huge value in QACC" in err
