"""The test session imports one copy of the package (test/conftest.py): the install the
environment puts on the path, checked against the sources, or the sources themselves."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from package_copy import installed_copy_differences

import tumble_ros

REPO_ROOT = Path(__file__).resolve().parent.parent


def test_a_changed_missing_or_extra_module_is_named(tmp_path: Path) -> None:
    sources, installed = tmp_path / "src", tmp_path / "install"
    for root in (sources, installed):
        (root / "physics").mkdir(parents=True)
        (root / "__init__.py").write_text("")
    (sources / "physics" / "fall.py").write_text("G = 9.8\n")
    (installed / "physics" / "fall.py").write_text("G = 9.81\n")
    (sources / "physics" / "wind.py").write_text("")
    (installed / "extra.py").write_text("")  # an install may hold more (generated files)
    assert installed_copy_differences(installed, sources) == ["physics/fall.py", "physics/wind.py"]


def test_a_module_run_by_a_test_imports_the_same_copy() -> None:
    # PYTHONSAFEPATH (set by conftest): `python -m` from the repository root does not put the
    # source tree first when the session imports the install.
    probe = "import tumble_ros; print(tumble_ros.__file__)"
    result = subprocess.run(
        [sys.executable, "-c", probe],
        cwd=REPO_ROOT,
        env=dict(os.environ),
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    )
    assert Path(result.stdout.strip()).resolve() == Path(tumble_ros.__file__).resolve()
