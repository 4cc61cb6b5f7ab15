"""Session-wide test environment: an isolated, fast DDS setup for every test that uses ROS.

pytest imports this file before any test module, so the variables below are in
``os.environ`` before anything imports rclpy, and every process a test starts (the
``predictor`` executable, a second node) inherits them.

- ``ROS_DOMAIN_ID``: one per test session (from the pid, in 1..100), so two sessions on one
  machine do not see each other's nodes; ``TUMBLE_TEST_DOMAIN_ID`` overrides it.
- ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``: discovery never leaves this machine.
- ``RMW_IMPLEMENTATION=rmw_fastrtps_cpp`` with ``FASTRTPS_DEFAULT_PROFILES_FILE`` set to the
  package's own ``tumble_ros/data/fastdds_localhost.xml`` (quick initial announcements, short
  lease).
- ``NUMBA_THREADING_LAYER=omp`` unless set (the code needs a thread-safe layer), and
  ``NUMBA_CACHE_DIR`` under ``.cache/`` unless set.
- ``PYTHONSAFEPATH=1`` when an install is on the path: a ``python -m tumble_ros.cli...`` that a test starts imports the same
  copy of the package as the console scripts and the ``predictor`` executable (the colcon install
  when the environment is sourced), not the source tree of its working directory.

One copy of the package (test/package_copy.py): the install when it is on the path, checked
against the sources, else the sources.
"""

from __future__ import annotations

import importlib.resources
import importlib.util
import os
import sys
import warnings
from pathlib import Path

import pytest
from package_copy import check_installed_copy, import_one_copy

REPO_ROOT = Path(__file__).resolve().parent.parent
FASTDDS_PROFILE_RESOURCE = "data/fastdds_localhost.xml"


def session_domain_id() -> int:
    """ROS domain id of this test session: ``TUMBLE_TEST_DOMAIN_ID``, else from the pid."""
    override = os.environ.get("TUMBLE_TEST_DOMAIN_ID")
    if override:
        domain_id = int(override)
        # ROS 2 documents 0..101 as the ids whose DDS ports stay clear of Linux's
        # ephemeral port range.
        if not 0 <= domain_id <= 101:
            raise ValueError(f"TUMBLE_TEST_DOMAIN_ID={override} is outside 0..101")
        return domain_id
    return os.getpid() % 100 + 1


def fastdds_profile_path() -> Path:
    """The Fast DDS profile shipped in the tumble_ros package (source tree or installed)."""
    resource = importlib.resources.files("tumble_ros").joinpath(FASTDDS_PROFILE_RESOURCE)
    # A package on the file system (source tree, colcon install, pip install) gives a real
    # path; zip imports are not supported, and setup.py sets zip_safe=False.
    path = Path(str(resource))
    if not path.is_file():
        raise FileNotFoundError(f"tumble_ros is missing its Fast DDS profile: {path}")
    return path


def ros_test_environment() -> dict[str, str]:
    """The variables this session sets for ROS and numba (also for building subprocess envs)."""
    return {
        "ROS_DOMAIN_ID": str(session_domain_id()),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
        "FASTRTPS_DEFAULT_PROFILES_FILE": str(fastdds_profile_path()),
    }


def _apply_test_environment() -> None:
    if "rclpy" in sys.modules:
        warnings.warn(
            "rclpy was imported before test/conftest.py set the DDS environment",
            stacklevel=1,
        )
    os.environ.update(ros_test_environment())
    # Static peers or the deprecated localhost switch would widen or contradict the range.
    os.environ.pop("ROS_STATIC_PEERS", None)
    os.environ.pop("ROS_LOCALHOST_ONLY", None)
    os.environ.setdefault("NUMBA_THREADING_LAYER", "omp")
    # numba reads this when first imported; without it, cache=True writes into the source tree.
    os.environ.setdefault("NUMBA_CACHE_DIR", str(REPO_ROOT / ".cache" / "numba"))
    # Keep rcl's log files out of the home directory.
    os.environ.setdefault("ROS_LOG_DIR", str(REPO_ROOT / ".cache" / "ros_log"))


import_one_copy(REPO_ROOT)
_apply_test_environment()


def pytest_configure(config: pytest.Config) -> None:
    check_installed_copy(REPO_ROOT)


def pytest_report_header(config: pytest.Config) -> str:
    return (
        f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} "
        f"RMW_IMPLEMENTATION={os.environ['RMW_IMPLEMENTATION']} "
        f"FASTRTPS_DEFAULT_PROFILES_FILE={os.environ['FASTRTPS_DEFAULT_PROFILES_FILE']}"
    )


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    # Outside CI a venv without ROS may run the pure tests; in CI a missing rclpy must fail.
    in_ci = os.environ.get("CI", "").lower() in {"1", "true", "yes"}
    if in_ci or importlib.util.find_spec("rclpy") is not None:
        return
    skip_ros = pytest.mark.skip(reason="rclpy is not importable (no ROS 2 in this environment)")
    for item in items:
        if "ros" in item.keywords:
            item.add_marker(skip_ros)
