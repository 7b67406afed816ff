"""An installed wheel, run from outside the source tree, is the same twin: the package data
(tuned gains, models, scenarios) ship, and AFODST on condition 4 gives bitwise the metrics of
the source tree."""

import json
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

import twin

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A fresh virtual environment with the wheel installed (dependencies borrowed from this
    environment through PYTHONPATH, so nothing is downloaded). The wheel is built from the
    sdist, as pip does from a source release, so the sdist's contents are checked too."""
    tmp = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "build", "--no-isolation", "--outdir",
                    str(tmp / "dist"), str(ROOT)], check=True, capture_output=True)
    (wheel,) = (tmp / "dist").glob("hoist_twin-*.whl")
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    clean = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install",
                    "--no-deps", "--quiet", str(wheel)], check=True, capture_output=True,
                   env=clean)
    paths = sysconfig.get_paths()
    env = {**clean, "PYTHONPATH": paths["purelib"] + os.pathsep + paths["platlib"]}
    work = tmp / "elsewhere"
    work.mkdir()
    return venv, env, work


def test_the_wheel_runs_outside_the_source_tree_bitwise_as_the_source(installed):
    venv, env, work = installed
    where = subprocess.run([str(venv / "bin" / "python"), "-c",
                            "import twin; print(twin.__file__)"], cwd=work, env=env,
                           capture_output=True, text=True, check=True).stdout
    assert str(venv) in where                      # the installed copy, not the source tree
    out = subprocess.run([str(venv / "bin" / "hoist-twin"), "run", "--condition", "4",
                          "--json", "-"], cwd=work, env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    metrics = json.loads(out.stdout)["metrics"]
    here = twin.simulate(twin.preset("lab"), "afodst",
                         faults=twin.condition_faults(4)).metrics()
    assert metrics == here                         # floats round-trip exactly through JSON


def test_package_data_ships(installed):
    venv, env, work = installed
    code = ("import json; from twin.gains import store; from twin.io.scenario import "
            "builtin_scenarios; from twin import shipped; "
            "print(json.dumps([store.stored_controllers(), "
            "sorted(builtin_scenarios())] + [sorted(p.name for p in "
            "shipped.folder(d).iterdir()) for d in ('models', 'scenarios')] + "
            "[str(shipped.folder('models'))] + "
            "[len(list(shipped.folder('scenarios').glob('*.toml')))]))")  # a Path: glob
    out = subprocess.run([str(venv / "bin" / "python"), "-c", code], cwd=work, env=env,
                         capture_output=True, text=True, check=True)
    gains, scenarios, models, scenario_files, where, globbed = json.loads(out.stdout)
    assert globbed == len(scenarios)
    assert str(venv) in where                    # the installed package data, not the tree
    assert gains == ["afodst", "afsmc", "pid"]
    assert scenarios == sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml"))
    assert set(models) >= {p.name for p in (ROOT / "models").glob("*.xml")}
    # every file of the top-level models/ and scenarios/ ships (as twin/models, twin/scenarios),
    # whatever its extension (package data names the folders, not file types)
    assert set(models) >= {p.name for p in (ROOT / "models").iterdir() if p.is_file()}
    assert set(scenario_files) >= {p.name for p in (ROOT / "scenarios").iterdir()
                                   if p.is_file()}
    run = subprocess.run([str(venv / "bin" / "hoist-twin"), "run", "--scenario",
                          "lab_condition4_stuck", "--duration", "4.5", "--json", "-"],
                         cwd=work, env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr


def test_the_wheel_lists_every_package_and_nothing_outside_twin(installed):
    """pyproject lists its packages (two are data folders mapped by package-dir): the list is
    every package setuptools finds plus those two, and the wheel installs nothing beside
    ``twin`` and ``controllers`` (no top-level ``models/`` in site-packages)."""
    import tomllib

    from setuptools import find_packages

    listed = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = find_packages(str(ROOT), include=["twin", "twin.*", "controllers", "controllers.*"])
    assert sorted(listed["packages"]) == sorted([*found, *listed["package-dir"]])
    assert listed["package-dir"] == {"twin.models": "models", "twin.scenarios": "scenarios"}
    venv, env, work = installed
    out = subprocess.run([str(venv / "bin" / "python"), "-c",
                          "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                         cwd=work, env=env, capture_output=True, text=True, check=True)
    site = Path(out.stdout.strip())
    top = sorted(p.name for p in site.iterdir() if not p.name.endswith(".dist-info")
                 and not p.name.startswith(("_", ".")) and p.suffix != ".pth")
    assert top == ["controllers", "twin"]
