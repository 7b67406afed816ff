"""The package's layers: imports only go downward (plant < sim < gains < api < studies < io),
no cycles, and controllers/ knows nothing of the twin."""

import ast
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = {"twin.errors": 0, "twin.files": 0, "twin.pool": 0, "twin.shipped": 0, "twin.plant": 1,
          "twin.sim": 2, "twin.gains": 3, "twin.api": 4, "twin.studies": 5, "twin.io": 6,
          "twin.gym": 7, "twin": 8}


def _layer(module: str) -> int:
    best = max((k for k in LAYERS if module == k or module.startswith(k + ".")), key=len)
    return LAYERS[best]


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):                     # function-local imports count too
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            # "from twin import files" imports the module twin.files, not the package's API
            subs = {a.name for a in node.names
                    if (ROOT / node.module.replace(".", "/") / f"{a.name}.py").exists()}
            out |= {f"{node.module}.{s}" for s in subs}
            if len(subs) < len(node.names):
                out.add(node.module)
    return out


def _module(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def test_twin_imports_only_go_downward():
    bad = []
    for path in sorted((ROOT / "twin").rglob("*.py")):
        me = _module(path)
        if me == "twin" or me == "twin.__main__":
            continue
        for other in _imports(path):
            if other.startswith("twin") and not other.startswith(me) and \
                    _layer(other) > _layer(me):
                bad.append(f"{me} imports {other}")
    assert not bad, "\n".join(bad)


def test_controllers_do_not_import_the_twin():
    for path in (ROOT / "controllers").rglob("*.py"):
        assert not any(m == "twin" or m.startswith("twin.") or m == "mujoco"
                       for m in _imports(path)), path


def test_the_shipped_folders_are_the_top_level_ones_and_no_links_are_tracked():
    """models/ and scenarios/ are read from the tree's top level (installed, they are the
    data-only packages twin.models and twin.scenarios, tests/test_wheel.py); the tree holds
    real folders, not links (a link breaks a clone on a file system without them)."""
    from twin import shipped
    from twin.io.scenario import builtin_scenarios

    for name in shipped.FOLDERS:
        assert Path(str(shipped.folder(name))) == ROOT / name
    assert sorted(builtin_scenarios()) == sorted(p.stem for p in (ROOT / "scenarios")
                                                 .glob("*.toml"))
    with pytest.raises(ValueError, match="no shipped folder 'gains'"):
        shipped.folder("gains")
    staged = subprocess.run(["git", "ls-files", "-s"], cwd=ROOT, capture_output=True,
                            text=True)
    if staged.returncode == 0:                      # a git checkout (not an sdist)
        links = [line.split("\t")[1] for line in staged.stdout.splitlines()
                 if line.startswith("120000")]
        assert links == []
