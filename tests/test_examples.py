"""Every script in examples/ runs (short durations) and writes what it says it writes."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
RUNS = {
    "afodst_condition2.py": (["--duration", "3", "--out", "df.png"], "df.png"),
    "own_controller.py": (["--duration", "2", "--out", "mine.rrd"], "mine.rrd"),
    "parameter_sweep.py": (["--duration", "1", "--workers", "2"], None),
    "mujoco_vs_ode.py": (["--duration", "1"], None),
}


def test_every_example_is_exercised():
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted(RUNS)


@pytest.mark.parametrize("script", sorted(RUNS))
def test_example_runs(script, tmp_path):
    args, output = RUNS[script]
    env = {**os.environ, "PYTHONPATH": str(EXAMPLES.parent)}
    out = subprocess.run([sys.executable, str(EXAMPLES / script), *args], cwd=tmp_path,
                         capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip()
    if output:
        assert (tmp_path / output).stat().st_size > 0
    if script == "mujoco_vs_ode.py":
        nrmse = float(out.stdout.split("NRMSE")[1].split("%")[0])
        assert nrmse < 5.0          # the plants agree (validate's closed-loop tolerance)
