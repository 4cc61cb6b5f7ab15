"""One copy of the package in a test session (used by test/conftest.py).

numba caches a compiled kernel per source file, so two copies of the package, the source tree
and the colcon install that the node tests start, would each compile every kernel (about 80 s
each from a cold cache). The session imports the install when the environment puts it on the
path, and fails when its modules are not the sources' (an install older than the edits).
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
from pathlib import Path

import pytest


def installed_copy_differences(package_dir: Path, sources: Path) -> list[str]:
    """The modules of ``sources`` that ``package_dir`` lacks or holds with other contents."""
    differing = []
    for source in sorted(sources.rglob("*.py")):
        relative = source.relative_to(sources)
        installed = package_dir / relative
        if not installed.is_file() or installed.read_bytes() != source.read_bytes():
            differing.append(str(relative))
    return differing


def import_one_copy(repo_root: Path) -> None:
    """The install before the sources, here and in the processes the tests start.

    ``python -m pytest`` puts the working directory (the repository root, the source tree's
    parent) first on ``sys.path``: it goes, and with ``PYTHONSAFEPATH`` a ``python -m
    tumble_ros.cli...`` started from there imports the install too. A checkout with no build
    keeps the sources (for the processes too, through ``PYTHONPATH``).
    """

    def is_repo_root(entry: str) -> bool:
        return Path(entry or os.getcwd()).resolve() == repo_root

    kept = [entry for entry in sys.path if not is_repo_root(entry)]
    saved = sys.path[:]
    sys.path[:] = kept
    importlib.invalidate_caches()
    if importlib.util.find_spec("tumble_ros") is None:
        sys.path[:] = saved
        # and the processes the tests start import the sources from any working directory
        current = os.environ.get("PYTHONPATH")
        os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(repo_root), current]))
    else:
        os.environ["PYTHONSAFEPATH"] = "1"


def check_installed_copy(repo_root: Path) -> None:
    """The copy imported is the sources, or an install whose modules are the sources'."""
    import tumble_ros

    package_dir = Path(tumble_ros.__file__).resolve().parent
    sources = repo_root / "tumble_ros"
    if package_dir == sources:
        return
    differing = installed_copy_differences(package_dir, sources)
    if differing:
        raise pytest.UsageError(
            f"the tumble_ros imported ({package_dir}) is not the sources': "
            f"{', '.join(differing[:5])}{' ...' if len(differing) > 5 else ''} differ. "
            "Rebuild it: source scripts/setup_env.sh (./run_tests.sh does)"
        )
