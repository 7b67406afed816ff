"""The user's guide is true (issue 15): the README's Python quick start and its controller
example run as written, its scenario example parses, and every relative link in the guide and
the docs pages points at a file (and heading) in the repository."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import twin

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
PAGES = [ROOT / "README.md", ROOT / "CHANGELOG.md", ROOT / "models" / "README.md",
         *sorted((ROOT / "docs").glob("*.md"))]
# pages other work will add; the guide marks them as placeholders until then
PLACEHOLDERS: set[str] = set()


def _blocks(text: str, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", text, flags=re.S)


def _slug(heading: str) -> str:
    """GitHub's anchor for a markdown heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def test_python_quick_start_runs_as_written(tmp_path, monkeypatch):
    (code,) = [b for b in _blocks(README, "python") if "twin.simulate" in b and "Simulation" in b]
    assert len([line for line in code.splitlines() if line.strip()]) <= 10
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(code, "README quick start", "exec"), namespace)
    assert namespace["r"].metrics()["within_regulation"]
    assert (tmp_path / "run.rrd").stat().st_size > 0
    assert namespace["sim"].done and namespace["info"]["sample"] == 1000


def test_own_controller_example_runs_from_the_command_line(tmp_path):
    (code,) = [b for b in _blocks(README, "python") if "class Balance" in b]
    (tmp_path / "my_controller.py").write_text(code)
    (command,) = [line for line in README.splitlines()
                  if line.startswith("python -m twin run --controller my_controller:")]
    argv = command.split()[3:]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-m", "twin", *argv, "--json", "-", "-q"],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    m = json.loads(p.stdout)["metrics"]
    assert m["within_regulation"] and 0.02 < m["max_ratio"] < 0.05    # the README's 3.5 %
    assert (tmp_path / "balance.png").stat().st_size > 10_000


def test_scenario_example_parses():
    (toml,) = [b for b in _blocks(README, "toml")]
    sc = twin.Scenario.from_toml(toml)
    assert sc.controller == "pid" and sc.faults[0].kind == "efficiency"


def _links(page: Path) -> list[tuple[str, str]]:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    return re.findall(r"\]\(([^)\s#]*)(#[^)\s]*)?\)", text)


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_point_into_the_repository(page):
    text = page.read_text()
    assert "../shared" not in text and "CONTRACT.md" not in text
    for target, anchor in _links(page):
        if target.startswith(("http://", "https://", "mailto:")):
            continue
        path = (page.parent / target).resolve() if target else page
        rel = path.relative_to(ROOT).as_posix() if path.is_relative_to(ROOT) else str(path)
        if rel in PLACEHOLDERS and not path.exists():
            assert "placeholder" in text, f"{page.name}: {target} is missing, not marked"
            continue
        assert path.exists(), f"{page.name}: broken link {target}"
        if anchor and path.suffix == ".md":
            headings = re.findall(r"^#+ (.+)$", path.read_text(), flags=re.M)
            assert anchor[1:] in {_slug(h) for h in headings}, f"{page.name}: {target}{anchor}"


def test_every_docs_page_says_how_to_regenerate_it():
    for name in ("table2", "validation", "deep_shaft", "campaign", "speed", "tuning"):
        text = (ROOT / "docs" / f"{name}.md").read_text()
        assert re.search(r"[Rr]egenerate", text) and "```" in text, name
