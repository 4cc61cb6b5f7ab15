"""The parameter schema shared by the node and the command-line tools: its public face.

The table of every parameter (type, unit, range, meaning) is `tumble_ros.parameter_table`,
one parameter's checks `tumble_ros.parameter_spec`; this module validates names and values
against them, reads ROS 2 parameter files and the shipped defaults, and prints the README's
table (``python -m tumble_ros.parameters``). The node declares its ROS parameters from the
table (descriptors and set-time validation), the command line validates ``--params``/``--set``
with it. The default *values* live in ``config/predictor.yaml`` (shipped as package data), so
there is one place to edit them; :func:`default_parameters` reads that file.

This module imports no ROS code.
"""

from __future__ import annotations

from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from tumble_ros.parameter_spec import ParameterError, ParameterSpec, ParameterValue
from tumble_ros.parameter_table import PARAMETERS, RETIRED_PARAMETERS

__all__ = [
    "NODE_NAME",
    "PARAMETERS",
    "RETIRED_PARAMETERS",
    "ROS_STANDARD_PARAMETERS",
    "ParameterError",
    "ParameterSpec",
    "ParameterValue",
    "default_parameters",
    "flatten",
    "markdown_table",
    "number",
    "parameters_from_document",
    "parse_assignment",
    "read_parameter_file",
    "validate_parameter",
    "validate_parameters",
]

NODE_NAME = "predictor"
#: Parameters of every ROS 2 node, accepted (and ignored here) in parameter files.
ROS_STANDARD_PARAMETERS = frozenset({"use_sim_time", "start_type_description_service"})


def validate_parameter(name: str, value: Any) -> ParameterValue:
    """Validate one parameter by dotted name; unknown and retired names raise ParameterError."""
    if name in RETIRED_PARAMETERS:
        raise ParameterError(RETIRED_PARAMETERS[name])
    spec = PARAMETERS.get(name)
    if spec is None:
        raise ParameterError(f"unknown parameter {name!r}")
    return spec.validate(value)


def validate_parameters(values: Mapping[str, Any]) -> dict[str, ParameterValue]:
    """Validate a whole set; returns a new dict with coerced values."""
    return {name: validate_parameter(name, value) for name, value in values.items()}


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Flatten nested YAML mappings into dotted names, as rcl does for ROS params."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


def read_parameter_file(path: str | Path, node_name: str = NODE_NAME) -> dict[str, ParameterValue]:
    """Read a ROS 2 parameter file (``node: ros__parameters: ...``) and validate it.

    Accepts the node's own section, ``/**`` wildcard sections, and a bare mapping
    of parameters. Only the values that the file sets are returned.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ParameterError(f"cannot read parameter file {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ParameterError(f"parameter file {path} is not UTF-8 text") from None
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ParameterError(f"parameter file {path} is not valid YAML: {exc}") from None
    return parameters_from_document(document, str(path), node_name)


def parameters_from_document(
    document: Any, source: str, node_name: str = NODE_NAME
) -> dict[str, ParameterValue]:
    """Extract and validate the parameters of ``node_name`` from a parsed YAML document."""
    if document is None:
        return {}
    if not isinstance(document, Mapping):
        raise ParameterError(f"{source}: expected a mapping at the top level")
    sections: list[Mapping[str, Any]] = []
    for key in ("/**", node_name, "/" + node_name):
        section = document.get(key)
        if isinstance(section, Mapping) and "ros__parameters" in section:
            sections.append(section["ros__parameters"] or {})
    if not sections:
        if any(isinstance(v, Mapping) and "ros__parameters" in v for v in document.values()):
            raise ParameterError(f"{source}: no section for node {node_name!r}")
        sections = [document]
    merged: dict[str, Any] = {}
    for section in sections:
        if not isinstance(section, Mapping):
            raise ParameterError(f"{source}: ros__parameters must be a mapping")
        merged.update(flatten(section))
    # parameters every ROS node has: not ours to validate, harmless in a shared file
    for name in list(merged):
        if name in ROS_STANDARD_PARAMETERS or name.startswith("qos_overrides."):
            del merged[name]
    try:
        return validate_parameters(merged)
    except ParameterError as exc:
        raise ParameterError(f"{source}: {exc}") from None


def number(values: Mapping[str, ParameterValue], name: str) -> float:
    """The numeric parameter ``name`` of a validated set, as a float.

    Raises
    ------
    ParameterError
        If it is not a number (a schema bug or an unvalidated set).
    """
    value = values[name]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(f"{name}: expected a number (got {value!r})")
    return float(value)


def default_parameters() -> dict[str, ParameterValue]:
    """The shipped defaults (``config/predictor.yaml``), complete and validated."""
    text = resources.files("tumble_ros").joinpath("data/predictor.yaml").read_text("utf-8")
    values = parameters_from_document(yaml.safe_load(text), "predictor.yaml (package data)")
    missing = sorted(set(PARAMETERS) - set(values))
    if missing:
        raise ParameterError(f"packaged predictor.yaml lacks {', '.join(missing)}")
    return values


def parse_assignment(text: str) -> tuple[str, ParameterValue]:
    """Parse ``KEY=VALUE`` (command line ``--set``) into a validated pair."""
    name, sep, raw = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise ParameterError(f"--set expects KEY=VALUE (got {text!r})")
    if name in RETIRED_PARAMETERS:
        raise ParameterError(RETIRED_PARAMETERS[name])
    spec = PARAMETERS.get(name)
    if spec is None:
        raise ParameterError(f"unknown parameter {name!r}")
    value: Any = raw.strip()
    if spec.type is not str:
        try:
            value = yaml.safe_load(value)
        except yaml.YAMLError:
            raise ParameterError(f"{name}: cannot parse {raw!r}") from None
    return name, spec.validate(value)


def markdown_table() -> str:
    """The parameter reference as a markdown table (README's), defaults from the YAML."""
    defaults = default_parameters()
    rows = ["| name | default | unit | range | meaning |", "| --- | --- | --- | --- | --- |"]
    for name, spec in PARAMETERS.items():
        value = defaults[name]
        shown = f'"{value}"' if isinstance(value, str) else str(value)
        rows.append(
            f"| `{name}` | `{shown}` | {spec.units} | {spec.describe_range()} | "
            f"{spec.description} |"
        )
    return "\n".join(rows)


if __name__ == "__main__":
    print(markdown_table())
