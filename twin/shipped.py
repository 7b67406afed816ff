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


def folder(name: str) -> Path | Traversable:
    """The shipped folder ``name`` (one of :data:`FOLDERS`): a ``pathlib.Path`` from a source
    tree or an installed wheel (a ``Traversable`` only from a loader without files, e.g. a zip).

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
    # Installed: the data-only package's folder inside twin/. importlib.resources gives a
    # MultiplexedPath for it (no __init__.py: a namespace package), which is not a Path
    # (no glob; pathlib.Path() of it is a TypeError), so the folder itself where it exists.
    installed = Path(__file__).resolve().parent / name
    if installed.is_dir():
        return installed
    return resources.files(f"twin.{name}")
