"""The import rules between the layers of tumble_ros (docs/architecture.md).

Each rule is checked twice: statically, over the import statements of every source file of the
layer (those inside functions too, so an import that only runs on some path is caught), and,
for the rules about ROS, dynamically: the layer's modules are imported in a fresh interpreter
and ``sys.modules`` must then hold no ROS module (an import hidden behind a helper is caught).
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
PACKAGE_DIR = REPO_ROOT / "tumble_ros"


@dataclass(frozen=True)
class LayerRule:
    """What a layer (a subpackage of tumble_ros) must not import."""

    forbidden_layers: frozenset[str]
    no_ros: bool


# Outer layers (node, bag, cli, study, report, console) are never imported by the core
# (physics, forecast); physics does not import forecast.
_OUTER = frozenset({"node", "bag", "cli", "study", "report", "console"})
RULES = {
    "physics": LayerRule(_OUTER | {"forecast"}, no_ros=True),
    "forecast": LayerRule(_OUTER, no_ros=True),
    "node": LayerRule(frozenset({"cli", "study"}), no_ros=False),
    "bag": LayerRule(frozenset({"cli", "node", "study", "report", "console"}), no_ros=False),
    "cli": LayerRule(frozenset({"node"}), no_ros=False),
    "study": LayerRule(frozenset({"node", "cli", "console"}), no_ros=True),
    "report": LayerRule(frozenset({"node", "cli", "console"}), no_ros=True),
    "console": LayerRule(frozenset({"node"}), no_ros=True),
}
# The command-line tools that talk DDS; every other module of tumble_ros.cli is an offline tool
# and imports no ROS module either.
ROS_FACING_CLI = {"tumble_ros.cli.replay", "tumble_ros.cli.record", "tumble_ros.cli.demo"}
# Top-level modules of ROS 2 itself (rosbags, a pure-Python bag library, is not one).
ROS_TOP_LEVEL = {"rclpy", "ament_index_python", "rpyutils", "std_srvs"}
ROS_SUFFIXES = ("_msgs", "_srvs", "_interfaces")


def is_ros_module(name: str) -> bool:
    top = name.split(".", 1)[0]
    return top in ROS_TOP_LEVEL or top.startswith("rosidl") or top.endswith(ROS_SUFFIXES)


def module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO_ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported_modules(path: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in a source file, at any depth."""
    return imports_in(
        path.read_text(encoding="utf-8"), module_name(path), is_package=path.name == "__init__.py"
    )


def imports_in(source: str, module: str, *, is_package: bool) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in the source of ``module``."""
    tree = ast.parse(source)
    package = module.split(".") if is_package else module.split(".")[:-1]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                base = node.module or ""
            else:
                parent = package[: len(package) - node.level + 1]
                base = ".".join(parent + ([node.module] if node.module else []))
            found.append((node.lineno, base))
            # `from tumble_ros import node` imports the subpackage tumble_ros.node.
            found += [(node.lineno, f"{base}.{alias.name}") for alias in node.names]
    return found


def layer_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "tumble_ros" else None


def layer_files(layer: str) -> list[Path]:
    return sorted((PACKAGE_DIR / layer).rglob("*.py"))


def existing_layers() -> list[str]:
    return sorted(layer for layer in RULES if (PACKAGE_DIR / layer).is_dir())


def test_every_subpackage_has_a_rule() -> None:
    # A new layer states what it may import before it lands.
    subpackages = {p.parent.name for p in PACKAGE_DIR.glob("*/__init__.py")}
    assert subpackages - set(RULES) == set()


def test_the_scan_sees_relative_and_nested_imports() -> None:
    # The static check is only as good as the scan: relative imports and one inside a
    # function come out as absolute module names.
    source = (
        "from ..physics import body\n"
        "from . import geodesy\n"
        "def later():\n"
        "    import rclpy.node\n"
        "    from tumble_ros import node\n"
    )
    names = {name for _, name in imports_in(source, "tumble_ros.forecast.x", is_package=False)}
    assert names == {
        "tumble_ros.physics",
        "tumble_ros.physics.body",
        "tumble_ros.forecast",
        "tumble_ros.forecast.geodesy",
        "rclpy.node",
        "tumble_ros",
        "tumble_ros.node",
    }
    assert layer_of("tumble_ros.node") == "node"
    assert is_ros_module("rclpy.node") and is_ros_module("geometry_msgs.msg")
    assert not is_ros_module("rosbags.rosbag2")


@pytest.mark.parametrize("layer", existing_layers())
def test_layer_imports_no_forbidden_layer(layer: str) -> None:
    rule = RULES[layer]
    violations = [
        f"{path.relative_to(REPO_ROOT)}:{line}: imports {name}"
        for path in layer_files(layer)
        for line, name in imported_modules(path)
        if layer_of(name) in rule.forbidden_layers
    ]
    assert violations == []


def shared_module_files() -> list[Path]:
    """The modules directly in tumble_ros/ (the parameter schema, the array types)."""
    return sorted(p for p in PACKAGE_DIR.glob("*.py") if p.name != "__init__.py")


def test_shared_modules_import_no_layer_and_no_ros() -> None:
    # Every layer, the core included, may import them: they import no layer themselves.
    assert shared_module_files()
    violations = [
        f"{path.relative_to(REPO_ROOT)}:{line}: imports {name}"
        for path in shared_module_files()
        for line, name in imported_modules(path)
        if layer_of(name) in RULES or is_ros_module(name)
    ]
    assert violations == []


@pytest.mark.parametrize("layer", [layer for layer in existing_layers() if RULES[layer].no_ros])
def test_layer_imports_no_ros_statically(layer: str) -> None:
    violations = [
        f"{path.relative_to(REPO_ROOT)}:{line}: imports {name}"
        for path in layer_files(layer)
        for line, name in imported_modules(path)
        if is_ros_module(name)
    ]
    assert violations == []


def offline_cli_files() -> list[Path]:
    return [p for p in layer_files("cli") if module_name(p) not in ROS_FACING_CLI]


def offline_cli_modules() -> list[str]:
    return [module_name(p) for p in offline_cli_files()]


def test_offline_tools_import_no_ros_statically() -> None:
    violations = [
        f"{path.relative_to(REPO_ROOT)}:{line}: imports {name}"
        for path in offline_cli_files()
        for line, name in imported_modules(path)
        if is_ros_module(name)
    ]
    assert violations == []


def test_the_ros_facing_tools_exist() -> None:
    # The exemption names real modules: a renamed tool must not slip out of the rule.
    for module in ROS_FACING_CLI:
        assert (REPO_ROOT / (module.replace(".", "/") + ".py")).is_file(), module


def _loaded_after_importing(modules: list[str]) -> list[str]:
    """Every module in sys.modules of a fresh interpreter after importing ``modules``."""
    probe = (
        "import importlib, json, sys\n"
        f"for name in {modules!r}:\n"
        "    importlib.import_module(name)\n"
        "print(json.dumps(sorted(sys.modules)))\n"
    )
    completed = subprocess.run(
        [sys.executable, "-c", probe],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert completed.returncode == 0, completed.stderr
    return list(json.loads(completed.stdout.splitlines()[-1]))


def _dynamic_groups() -> dict[str, list[str]]:
    groups = {
        layer: [module_name(p) for p in layer_files(layer)]
        for layer in existing_layers()
        if RULES[layer].no_ros
    }
    groups["offline cli"] = offline_cli_modules()
    return groups


@pytest.mark.parametrize("group", sorted(_dynamic_groups()))
def test_importing_the_layer_loads_no_ros_module(group: str) -> None:
    modules = _dynamic_groups()[group]
    loaded = _loaded_after_importing(modules)
    assert set(modules) <= set(loaded)
    assert [name for name in loaded if is_ros_module(name)] == []
    assert [name for name in loaded if name.startswith("tumble_ros.node")] == []


def test_the_dynamic_check_sees_ros() -> None:
    # The node does load rclpy: the check above would see a ROS import if there were one.
    loaded = _loaded_after_importing(["tumble_ros.node.qos"])
    assert "rclpy" in loaded


# scipy's subpackages that take a quarter to half a second each to import, and that the node's
# start with the default parameters does not use (the aero table's splines, the GNSS source's
# rotations): they are imported where they are used, so that each predictor (and its footprint
# worker) starts without them.
SLOW_SCIPY = ("scipy.stats", "scipy.interpolate", "scipy.spatial", "scipy.ndimage")
NODE_START = [
    "tumble_ros.node.predictor_node",
    "tumble_ros.node.executor",
    "tumble_ros.node.footprint_process",
]


def test_the_node_starts_without_scipys_slow_subpackages() -> None:
    loaded = _loaded_after_importing(NODE_START)
    assert [name for name in loaded if name in SLOW_SCIPY] == []
    # The check sees one where it is used.
    assert "scipy.spatial" in _loaded_after_importing(["tumble_ros.forecast.gnss_converter"])
