"""The parameter schema shared by the node and the command-line tools.

One table says, for every parameter, its type, unit, range and meaning. The node
declares its ROS parameters from it (descriptors and set-time validation), the
command line validates ``--params``/``--set`` with it. The default *values* live in
``config/predictor.yaml`` (shipped as package data), so there is one place to edit
them; :func:`default_parameters` reads that file.

This module imports no ROS code.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

NODE_NAME = "predictor"
#: Parameters of every ROS 2 node, accepted (and ignored here) in parameter files.
ROS_STANDARD_PARAMETERS = frozenset({"use_sim_time", "start_type_description_service"})
ParameterValue = bool | int | float | str | list[float]


class ParameterError(ValueError):
    """A parameter value, name or file that cannot be used; the message names it."""


@dataclass(frozen=True)
class ParameterSpec:
    """What one parameter is: type, unit, allowed values and meaning."""

    name: str
    type: type
    description: str
    units: str = ""
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    choices: tuple[str, ...] = ()

    def describe_range(self) -> str:
        """A short human-readable range, e.g. ``> 0`` or ``[0, 1]``."""
        if self.choices:
            return "one of " + ", ".join(self.choices)
        lo = self.minimum
        hi = self.maximum
        if lo is not None and hi is not None:
            left = "(" if self.exclusive_minimum else "["
            return f"{left}{lo:g}, {hi:g}]"
        if lo is not None:
            return f"{'>' if self.exclusive_minimum else '>='} {lo:g}"
        if hi is not None:
            return f"<= {hi:g}"
        return ""

    def validate(self, value: Any) -> ParameterValue:
        """Return ``value`` coerced to this parameter's type, or raise ParameterError."""
        value = _coerce(self, value)
        if isinstance(value, list):
            element = ParameterSpec(
                self.name,
                float,
                self.description,
                self.units,
                self.minimum,
                self.maximum,
                self.exclusive_minimum,
            )
            return [float(element.validate(v)) for v in value]  # type: ignore[arg-type]
        if isinstance(value, float | int) and not isinstance(value, bool):
            if isinstance(value, float) and not math.isfinite(value):
                raise ParameterError(f"{self.name}: must be finite (got {value})")
            lo, hi = self.minimum, self.maximum
            if lo is not None and (value <= lo if self.exclusive_minimum else value < lo):
                raise ParameterError(
                    f"{self.name}: must be {self.describe_range()} {self.units}".rstrip()
                    + f" (got {value:g})"
                )
            if hi is not None and value > hi:
                raise ParameterError(
                    f"{self.name}: must be {self.describe_range()} {self.units}".rstrip()
                    + f" (got {value:g})"
                )
        if self.choices and value not in self.choices:
            raise ParameterError(
                f"{self.name}: must be one of {', '.join(self.choices)} (got {value!r})"
            )
        return value


def _coerce(spec: ParameterSpec, value: Any) -> ParameterValue:
    """Coerce YAML/CLI values to the declared type without silent surprises."""
    if spec.type is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "false"):
            return value.lower() == "true"
        raise ParameterError(f"{spec.name}: expected true or false (got {value!r})")
    if spec.type is list:
        if isinstance(value, tuple):
            value = list(value)
        if not isinstance(value, list) or not value:
            raise ParameterError(
                f"{spec.name}: expected a non-empty list of numbers (got {value!r})"
            )
        return value
    if spec.type is float:
        if isinstance(value, bool):
            raise ParameterError(f"{spec.name}: expected a number (got {value!r})")
        try:
            return float(value)
        except (TypeError, ValueError):
            raise ParameterError(f"{spec.name}: expected a number (got {value!r})") from None
    if spec.type is int:
        if isinstance(value, bool):
            raise ParameterError(f"{spec.name}: expected an integer (got {value!r})")
        if isinstance(value, float) and not value.is_integer():
            raise ParameterError(f"{spec.name}: expected an integer (got {value!r})")
        try:
            return int(value)
        except (TypeError, ValueError):
            raise ParameterError(f"{spec.name}: expected an integer (got {value!r})") from None
    if not isinstance(value, str):
        raise ParameterError(f"{spec.name}: expected a string (got {value!r})")
    return value


def _spec(name: str, type_: type, description: str, units: str = "", **kw: Any) -> ParameterSpec:
    return ParameterSpec(name=name, type=type_, description=description, units=units, **kw)


_POSITIVE = {"minimum": 0.0, "exclusive_minimum": True}

PARAMETERS: dict[str, ParameterSpec] = {
    s.name: s
    for s in (
        _spec("world_frame", str, "frame id of the ENU world frame (origin at the launch site)"),
        _spec("body_frame", str, "frame id of the vehicle body (twists in it are rotated)"),
        _spec(
            "origin.latitude_deg",
            float,
            "geodetic latitude of the world frame origin (WGS-84)",
            "deg",
            minimum=-90.0,
            maximum=90.0,
        ),
        _spec(
            "origin.longitude_deg",
            float,
            "geodetic longitude of the world frame origin (WGS-84)",
            "deg",
            minimum=-180.0,
            maximum=180.0,
        ),
        _spec(
            "origin.altitude_m",
            float,
            "height of the world frame origin above the WGS-84 ellipsoid",
            "m",
            minimum=-500.0,
            maximum=10000.0,
        ),
        _spec(
            "ground_altitude_m",
            float,
            "ground height above the WGS-84 ellipsoid; impact = crossing it downward "
            "(flat Earth: world z = ground_altitude_m - origin.altitude_m)",
            "m",
            minimum=-500.0,
            maximum=10000.0,
        ),
        _spec("vehicle.mass_kg", float, "mass of the falling body", "kg", **_POSITIVE),
        _spec("vehicle.radius_m", float, "body radius R (reference area pi R^2)", "m", **_POSITIVE),
        _spec("vehicle.length_m", float, "reference length l (the body length)", "m", **_POSITIVE),
        _spec(
            "vehicle.cp_offset_m",
            float,
            "the paper's a: centre of pressure minus centre of mass along the nose axis; "
            "a < 0 (behind) is statically stable",
            "m",
            minimum=-1000.0,
            maximum=1000.0,
        ),
        _spec(
            "vehicle.cl_alpha",
            float,
            "lift-curve slope C_L_alpha",
            "1/rad",
            minimum=-100.0,
            maximum=100.0,
        ),
        _spec("vehicle.cd0", float, "friction drag C_D0", "", minimum=0.0, maximum=100.0),
        _spec(
            "vehicle.k_induced",
            float,
            "induced-drag factor K (C_D += K C_L^2)",
            "",
            minimum=0.0,
            maximum=100.0,
        ),
        _spec(
            "vehicle.reference_area_m2",
            float,
            "reference area override; 0 = pi R^2",
            "m^2",
            minimum=0.0,
        ),
        _spec(
            "vehicle.radius_of_gyration_m",
            float,
            "pitch radius of gyration override; 0 = sqrt(r1 r2) of eqs. 60-61",
            "m",
            minimum=0.0,
        ),
        _spec(
            "vehicle.aero_table",
            str,
            "CSV of alpha_deg, cl, cd, cm over 0-360 deg; empty = the paper's analytic "
            "coefficients (eqs. 17, 19, 23)",
        ),
        _spec(
            "model.kind",
            str,
            "exact = rigid body with gravity (planar on a flat Earth in still air, 3-D on the "
            "round Earth or in wind); free_fall = the paper's third-order model",
            choices=("exact", "free_fall"),
        ),
        _spec(
            "model.root",
            str,
            "free_fall only: physical, or the paper's plus / minus root of eq. 27",
            choices=("physical", "plus", "minus"),
        ),
        _spec(
            "model.wake",
            str,
            "eq. 23 wake drag with abs(sin alpha), as printed (signed), or none (off)",
            choices=("abs", "signed", "off"),
        ),
        _spec(
            "model.earth",
            str,
            "round = WGS-84, rotating, J2 gravity (3-D tumbling body); flat = constant gravity, "
            "no rotation; auto = round for exact, flat for free_fall (round + free_fall is "
            "refused)",
            choices=("auto", "round", "flat"),
        ),
        _spec(
            "model.gravity_m_s2",
            float,
            "constant gravity of the flat Earth",
            "m/s^2",
            minimum=0.0,
            maximum=100.0,
        ),
        _spec(
            "model.max_fall_time_s",
            float,
            "give up (no impact) after this fall time",
            "s",
            minimum=0.0,
            maximum=100000.0,
            exclusive_minimum=True,
        ),
        _spec(
            "model.rtol",
            float,
            "relative tolerance of the Dormand-Prince integrator",
            "",
            minimum=1e-13,
            maximum=1e-3,
        ),
        _spec(
            "model.max_step_s",
            float,
            "largest integration step; 0 = unlimited",
            "s",
            minimum=0.0,
            maximum=1000.0,
        ),
        _spec(
            "ensemble.size",
            int,
            "members of the dispersed debris ensemble (1 = nominal only)",
            "",
            minimum=1,
            maximum=100000,
        ),
        _spec("ensemble.seed", int, "seed of the ensemble sampling", "", minimum=0),
        _spec(
            "ensemble.position_sigma_m",
            float,
            "1-sigma error of the vehicle position, per axis",
            "m",
            minimum=0.0,
            maximum=10000.0,
        ),
        _spec(
            "ensemble.velocity_sigma_m_s",
            float,
            "1-sigma error of the vehicle velocity, per axis",
            "m/s",
            minimum=0.0,
            maximum=1000.0,
        ),
        _spec(
            "ensemble.state_covariance",
            str,
            "what the pre-breakup position and velocity are dispersed with: auto = the "
            "tracker's covariance (Odometry, NavSatFix, fix velocity) where it is usable, else "
            "position_sigma_m / velocity_sigma_m_s; parameters = always those; message = as "
            "auto, a fallback is a warning",
            choices=("auto", "parameters", "message"),
        ),
        _spec(
            "ensemble.alpha0_spread_deg",
            float,
            "half-width of the uniform angle-of-attack dispersion at breakup; 180 = any",
            "deg",
            minimum=0.0,
            maximum=180.0,
        ),
        _spec(
            "ensemble.rate_sigma_deg_s",
            float,
            "1-sigma pitch-rate dispersion at breakup",
            "deg/s",
            minimum=0.0,
            maximum=1000.0,
        ),
        _spec(
            "ensemble.mass_sigma",
            float,
            "log-normal sigma of the mass factor within a class",
            "",
            minimum=0.0,
            maximum=3.0,
        ),
        _spec(
            "ensemble.drag_sigma",
            float,
            "log-normal sigma of the drag factor (C_D)",
            "",
            minimum=0.0,
            maximum=3.0,
        ),
        _spec(
            "ensemble.lift_sigma",
            float,
            "log-normal sigma of the lift factor (C_L)",
            "",
            minimum=0.0,
            maximum=3.0,
        ),
        _spec(
            "ensemble.moment_sigma",
            float,
            "log-normal sigma of the pitching-moment factor (C_M slope)",
            "",
            minimum=0.0,
            maximum=3.0,
        ),
        _spec(
            "ensemble.density_sigma",
            float,
            "log-normal sigma of the air-density factor",
            "",
            minimum=0.0,
            maximum=3.0,
        ),
        _spec(
            "ensemble.wind_sigma_m_s",
            float,
            "1-sigma wind dispersion per horizontal component at every height, for a wind "
            "profile without sigma columns (each member draws once, fully correlated in height)",
            "m/s",
            minimum=0.0,
            maximum=100.0,
        ),
        _spec(
            "wind.profile_csv",
            str,
            "CSV of altitude_m,east_m_s,north_m_s[,sigma_east_m_s,sigma_north_m_s] (ellipsoidal "
            "heights; linear between rows, constant beyond); empty = still air",
        ),
        _spec(
            "iip.rate_hz",
            float,
            "largest refresh rate of the vacuum instantaneous impact point (debris/iip), on "
            "the node's clock",
            "Hz",
            minimum=0.0,
            maximum=100.0,
        ),
        _spec(
            "ensemble.debris_catalogue",
            str,
            "CSV of the breakup's debris classes (docs/risk.md); a bare name is a shipped file; "
            "empty = the intact vehicle",
        ),
        _spec(
            "footprint.rate_hz",
            float,
            "refresh rate of the rolling footprint and the IIP while state flows; 0 = off",
            "Hz",
            minimum=0.0,
            maximum=50.0,
        ),
        _spec(
            "footprint.window_s",
            float,
            "the rolling footprint is the union over the states of the last window_s",
            "s",
            minimum=0.0,
            maximum=3600.0,
        ),
        _spec(
            "footprint.margin_m",
            float,
            "buffer added around the footprint",
            "m",
            minimum=0.0,
            maximum=100000.0,
        ),
        _spec(
            "footprint.containment",
            float,
            "fraction of the impact distribution the footprint must hold (members that do not "
            "land count as not held)",
            "",
            minimum=0.5,
            maximum=1.0,
        ),
        _spec(
            "footprint.confidence",
            float,
            "probability that the footprint holds footprint.containment (distribution-free; "
            "a smaller ensemble reports the confidence it achieves)",
            "",
            minimum=0.0,
            exclusive_minimum=True,
            maximum=0.999999,
        ),
        _spec(
            "footprint.ensemble_size",
            int,
            "members of the live footprint's ensemble (1 = nominal only); (0.997, 0.95) takes "
            "1997: half calibrate, all of those kept",
            "",
            minimum=1,
            maximum=100000,
        ),
        _spec(
            "footprint.lead_s",
            float,
            "the rolling footprint also covers the state this far ahead of the newest, "
            "extrapolated with its measured acceleration (command and data delay)",
            "s",
            minimum=0.0,
            maximum=60.0,
        ),
        _spec(
            "footprint.hull",
            str,
            "shape around the contained impact points",
            choices=("convex", "concave"),
        ),
        _spec(
            "footprint.concave_ratio",
            float,
            "concave hull only: shapely's ratio (0 = most concave, 1 = convex)",
            "",
            minimum=0.0,
            maximum=1.0,
        ),
        _spec(
            "state.max_age_s",
            float,
            "pose/twist older than this at a termination are stale",
            "s",
            **_POSITIVE,
            maximum=3600.0,
        ),
        _spec(
            "state.source",
            str,
            "the vehicle-state input: pose_twist = vehicle/pose + vehicle/twist; odometry = "
            "vehicle/odom; gnss = vehicle/fix + vehicle/fix_velocity + vehicle/imu (the others "
            "are not subscribed)",
            choices=("pose_twist", "odometry", "gnss"),
        ),
        _spec(
            "console.port",
            int,
            "TCP port of the Foxglove WebSocket console (foxglove.sdk.v1); 0 = off",
            minimum=0,
            maximum=65535,
        ),
        _spec(
            "console.host",
            str,
            "address the console listens on: 127.0.0.1 keeps it on this machine, "
            "0.0.0.0 exposes it to the network",
        ),
        _spec(
            "limits.geojson",
            str,
            "GeoJSON of keep-out areas and corridors (docs/risk.md); a bare name is a shipped "
            "file; empty = none",
        ),
        _spec(
            "limits.horizon_s",
            float,
            "the IIP's track is extrapolated this far for the time to violation",
            "s",
            **_POSITIVE,
            maximum=3600.0,
        ),
        _spec(
            "limits.warning_s",
            float,
            "a time to violation below this raises the alarm state to warning",
            "s",
            minimum=0.0,
            maximum=3600.0,
        ),
        _spec(
            "risk.population_geojson",
            str,
            "GeoJSON of population polygons for the casualty expectation; a bare name is a "
            "shipped file; empty = no risk estimate",
        ),
        _spec(
            "risk.limit",
            float,
            "conditional expected casualties above which the risk is flagged; 1e-2 is the "
            "criterion of 14 CFR 450.101(c)",
            "",
            **_POSITIVE,
            maximum=1e6,
        ),
        _spec(
            "autostart",
            bool,
            "node only: configure and activate at start-up (lifecycle); false = wait for "
            "predictor/change_state",
        ),
        _spec(
            "audit.path",
            str,
            "node only: JSON Lines file that every termination record is appended to; auto = "
            "tumble_ros/audit.jsonl under the ROS log directory; empty = no file",
        ),
        _spec(
            "audit.max_bytes",
            int,
            "node only: the audit file rotates before it would exceed this size",
            "B",
            minimum=1000,
            maximum=10**12,
        ),
        _spec(
            "audit.keep",
            int,
            "node only: rotated audit files kept besides the current one",
            "",
            minimum=1,
            maximum=1000,
        ),
        _spec(
            "debug.inject_fault",
            str,
            "tests only: each change to a place arms one exception there (docs/node.md); "
            "none = off",
            choices=(
                "none",
                "pose_callback",
                "termination_callback",
                "termination_worker",
                "diagnostics_timer",
                "footprint_tick",
                "footprint_publish",
                "footprint_process",
            ),
        ),
    )
}


#: Parameters that no longer exist, with what replaced them: a value for one is refused with
#: this message rather than as an unknown name, so that an old parameter file says what to do.
RETIRED_PARAMETERS: dict[str, str] = {
    "ensemble.fragment_mass_fractions": (
        "ensemble.fragment_mass_fractions is retired: the debris classes are the rows of the CSV "
        "that ensemble.debris_catalogue names (mass, area, factors, count per class; "
        "docs/risk.md)"
    ),
    "ensemble.fragment_weights": (
        "ensemble.fragment_weights is retired: each class of ensemble.debris_catalogue is drawn "
        "in proportion to its count of pieces (docs/risk.md)"
    ),
    "ensemble.delta_v_sigma_m_s": (
        "ensemble.delta_v_sigma_m_s is retired: the breakup velocity is each class's "
        "delta_v_sigma_m_s column in ensemble.debris_catalogue (the intact vehicle gets none; "
        "docs/risk.md)"
    ),
}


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
