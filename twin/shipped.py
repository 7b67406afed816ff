"""The data folders shipped with the package: ``models`` (the exported MJCF) and ``scenarios``
(the built-in scenario files).

They live in the top-level ``models/`` and ``scenarios/`` folders of the source tree and are
installed as the data-only packages ``twin.models`` and ``twin.scenarios`` (``package-dir`` in
``pyproject.toml``), read through ``importlib.resources``. A source tree (an editable install,
or ``PYTHONPATH``) reads the folders beside the ``twin`` package.
"""

from __future__ import annotations

from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

FOLDERS = ("models", "scenarios")


def folder(name: str) -> Traversable:
    """The shipped folder ``name`` (one of :data:`FOLDERS`).

    >>> sorted(p.name for p in folder("scenarios").iterdir())[:1]
    ['deep_shaft_cycle.toml']
    """
    if name not in FOLDERS:
        raise ValueError(f"no shipped folder {name!r} (one of {', '.join(FOLDERS)})")
    # The twin package imported from a source tree (editable install or PYTHONPATH): the folder
    # beside it. Looked at first, so that a source tree on PYTHONPATH never reads another
    # tree's folders through an editable install of that other tree.
    tree = Path(__file__).resolve().parent.parent
    if (tree / "pyproject.toml").is_file() and (tree / name).is_dir():
        return tree / name
    return resources.files(f"twin.{name}")          # installed: the data-only package
