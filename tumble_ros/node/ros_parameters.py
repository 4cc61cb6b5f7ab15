"""The node's ROS parameters, declared from the schema of :mod:`tumble_ros.parameters`.

Every parameter of the schema is declared at construction, in every lifecycle state, with a
``ParameterDescriptor`` (description with its unit and range, a ``FloatingPointRange``/
``IntegerRange`` where the schema has bounds), its default from the shipped
``config/predictor.yaml``, overridden by ``--params-file``. A start-up value that the schema
refuses is not taken: the parameter keeps its default, and the refusal is held
(:attr:`SchemaParameters.startup_errors`) until the parameter is set; ``configure`` fails with it
(:meth:`SchemaParameters.configure`), so that the node says why and stays unconfigured. Set-time
changes go through the schema's validation and a check that the whole set still builds a model
(its files loaded, :mod:`tumble_ros.node.resources`); a refused value keeps the old one and says
why (log line and ``SetParametersResult.reason``).

:class:`PredictorConfig` is what a forecast reads: the fall model, the geodetic origin, the frames,
the loaded resources and the record context, built from one consistent parameter set and replaced
as a whole.
"""

from __future__ import annotations

import array
import sys
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from tumble_ros.forecast.dispersions import Dispersions
from tumble_ros.forecast.geodesy import GeodeticOrigin
from tumble_ros.forecast.release_fall import check_world_model
from tumble_ros.forecast.termination_record import RecordContext, parameters_hash
from tumble_ros.node.resources import Resources, load_resources
from tumble_ros.parameters import (
    PARAMETERS,
    RETIRED_PARAMETERS,
    ParameterError,
    ParameterSpec,
    ParameterValue,
    default_parameters,
    number,
    validate_parameter,
)
from tumble_ros.physics.body import Body
from tumble_ros.physics.fall import FallModel, ModelSettings
from tumble_ros.physics.wind import WindProfile

_ROS_TYPES: dict[type, Parameter.Type] = {
    bool: Parameter.Type.BOOL,
    int: Parameter.Type.INTEGER,
    float: Parameter.Type.DOUBLE,
    str: Parameter.Type.STRING,
    list: Parameter.Type.DOUBLE_ARRAY,
}
_INT64_MAX = 2**63 - 1
#: Parameters of the node's running (life cycle, audit file, console, tests), not of a forecast:
#: they do not enter the parameter hash of the records.
NODE_ONLY_PARAMETERS = frozenset(
    {
        "autostart",
        "audit.path",
        "audit.max_bytes",
        "audit.keep",
        "console.port",
        "console.host",
        "debug.inject_fault",
    }
)


def ros_type(spec: ParameterSpec) -> Parameter.Type:
    """The ROS parameter type of a schema entry (lists are arrays of doubles)."""
    return _ROS_TYPES[spec.type]


def descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    """The ``ParameterDescriptor`` of a schema entry: description with unit and range, bounds.

    ROS ranges are inclusive at both ends and absent for arrays; an exclusive minimum, the choices
    of a string and the bounds of an array's elements are said in ``additional_constraints`` and
    enforced by the set-time validation.
    """
    text = spec.description
    if spec.units:
        text += f" [{spec.units}]"
    constraint = spec.describe_range()
    if spec.type is list and constraint:
        constraint = f"each element {constraint}"
    result = ParameterDescriptor(
        name=spec.name,
        type=ros_type(spec).value,
        description=text,
        additional_constraints=constraint,
        read_only=False,
    )
    has_bounds = spec.minimum is not None or spec.maximum is not None
    if has_bounds and spec.type is float:
        result.floating_point_range = [
            FloatingPointRange(
                from_value=float(spec.minimum) if spec.minimum is not None else -sys.float_info.max,
                to_value=float(spec.maximum) if spec.maximum is not None else sys.float_info.max,
                step=0.0,
            )
        ]
    elif has_bounds and spec.type is int:
        result.integer_range = [
            IntegerRange(
                from_value=int(spec.minimum) if spec.minimum is not None else -_INT64_MAX,
                to_value=int(spec.maximum) if spec.maximum is not None else _INT64_MAX,
                step=1,
            )
        ]
    return result


def parameter_value(parameter: Parameter) -> Any:
    """A ROS parameter's value in the schema's terms (arrays as lists)."""
    value = parameter.value
    if isinstance(value, array.array | tuple):
        return list(value)
    return value


def check_parameter(parameter: Parameter) -> ParameterValue:
    """Validate one ROS parameter of the schema: its ROS type, then the schema's checks.

    Raises
    ------
    ParameterError
        Naming the parameter, the expected type or range and the value given.
    """
    spec = PARAMETERS[parameter.name]
    expected = ros_type(spec)
    if parameter.type_ != expected:
        raise ParameterError(
            f"{parameter.name}: expected a {expected.name.lower()} "
            f"(got {parameter.type_.name.lower()} {parameter_value(parameter)!r})"
        )
    return validate_parameter(parameter.name, parameter_value(parameter))


def _widened(parameter: Parameter) -> Parameter:
    """An integer given for a double parameter, as that double (``ros2 param set x 5``)."""
    spec = PARAMETERS.get(parameter.name)
    if spec is None:
        return parameter
    if spec.type is float and parameter.type_ == Parameter.Type.INTEGER:
        return Parameter(parameter.name, Parameter.Type.DOUBLE, float(parameter.value))
    if spec.type is list and parameter.type_ == Parameter.Type.INTEGER_ARRAY:
        return Parameter(
            parameter.name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in parameter.value]
        )
    return parameter


@dataclass(frozen=True)
class PredictorConfig:
    """One consistent parameter set and what the forecasts build from it.

    Attributes
    ----------
    values : dict
        Every schema parameter, validated.
    model : FallModel
        The fall model of ``model.*``, ``vehicle.*``, the ground and the origin altitude.
    origin : GeodeticOrigin
        The world frame's origin (``origin.*``).
    parameters_hash : str
        Fingerprint of ``values`` (without `NODE_ONLY_PARAMETERS`) for the audit record.
    resources : Resources
        What the parameters' files hold (`load_resources`).
    """

    values: dict[str, ParameterValue]
    model: FallModel = field(repr=False)
    origin: GeodeticOrigin
    parameters_hash: str
    resources: Resources = field(default_factory=Resources, repr=False)

    @classmethod
    def build(
        cls, values: Mapping[str, ParameterValue], previous: PredictorConfig | None = None
    ) -> PredictorConfig:
        """Load the files and build the model and origin of a validated parameter set.

        Parameters
        ----------
        values : mapping
            The parameter set.
        previous : PredictorConfig, optional
            The configuration it replaces: files whose parameter is unchanged are not read again.

        Raises
        ------
        ParameterError
            If the set does not make a model (an unreadable aero table, inconsistent values) or
            an ensemble (one weight per debris class).
        """
        values = dict(values)
        try:
            resources = load_resources(values, None if previous is None else previous.resources)
            wind = WindProfile.still() if resources.wind is None else resources.wind
            model = FallModel(
                Body.from_parameters(values),
                ModelSettings.from_parameters(values),
                resources.aero_table,
                # without sigma columns, the wind's dispersion is ensemble.wind_sigma_m_s
                wind.with_default_sigma(number(values, "ensemble.wind_sigma_m_s")),
            )
            check_world_model(model)  # the 3-D model's body and kind
            Dispersions.from_parameters(values)  # the debris catalogue, retired parameters
            origin = GeodeticOrigin.from_parameters(values)
        except ParameterError as exc:
            raise ParameterError(f"the parameters do not make a forecast: {exc}") from None
        except (ValueError, OSError, KeyError) as exc:
            raise ParameterError(f"the parameters do not make a forecast: {exc}") from None
        forecast_values = {k: v for k, v in values.items() if k not in NODE_ONLY_PARAMETERS}
        return cls(
            values=values,
            model=model,
            origin=origin,
            parameters_hash=parameters_hash(forecast_values),
            resources=resources,
        )

    @property
    def world_frame(self) -> str:
        return str(self.values["world_frame"])

    @property
    def body_frame(self) -> str:
        return str(self.values["body_frame"])

    @property
    def max_age_s(self) -> float:
        return number(self.values, "state.max_age_s")

    def record_context(self) -> RecordContext:
        return RecordContext.of(
            self.model,
            ensemble_seed=int(number(self.values, "ensemble.seed")),
            parameters_hash=self.parameters_hash,
            world_frame=self.world_frame,
            ensemble_size=int(number(self.values, "ensemble.size")),
            debris_catalogue=str(self.values["ensemble.debris_catalogue"]) or "intact vehicle",
        )


class SchemaParameters:
    """Declares the schema's parameters on a node and guards every later change.

    Parameters
    ----------
    node : rclpy.node.Node
        The node to declare on (before any other use of these parameters).
    on_change : callable
        Called with the new :class:`PredictorConfig` after a change was accepted and set, once
        the node is configured (`configure` has built one).

    Attributes
    ----------
    values : dict
        The current value of every schema parameter (valid: a refused start-up value is held as
        the default).
    startup_errors : dict
        Why a start-up value was refused, by parameter; cleared when the parameter is set.
    config : PredictorConfig or None
        The configuration `configure` built and changes since have replaced; None before.

    Raises
    ------
    ParameterError
        If rclpy refuses to declare a parameter for another reason than its value.
    """

    def __init__(self, node: Node, on_change: Callable[[PredictorConfig], None]) -> None:
        self._node = node
        self._on_change = on_change
        self._lock = threading.Lock()
        defaults = default_parameters()
        self.startup_errors: dict[str, str] = {}
        # An integer in the parameter file for a double (``mass_kg: 780000``) is that double, as
        # for tumble-forecast --params and a live set (_pre_set). A value the schema refuses is
        # taken out and held as the reason configure will give. rclpy checks the declared type
        # and range against the override before any callback of ours runs, and has no public
        # accessor for the overrides.
        overrides = node._parameter_overrides  # noqa: SLF001
        for name in RETIRED_PARAMETERS:
            if name in overrides:
                self.startup_errors[name] = RETIRED_PARAMETERS[name]
                del overrides[name]
        for name in PARAMETERS:
            if name in overrides:
                overrides[name] = _widened(overrides[name])
                try:
                    check_parameter(overrides[name])
                except ParameterError as exc:
                    self.startup_errors[name] = str(exc)
                    del overrides[name]
        values: dict[str, ParameterValue] = {}
        for name, spec in PARAMETERS.items():
            try:
                declared = node.declare_parameter(name, defaults[name], descriptor(spec))
            except ParameterException as exc:
                raise ParameterError(f"{name}: {exc}") from None
            values[name] = check_parameter(declared)
        self.values = values
        self.config: PredictorConfig | None = None
        node.add_pre_set_parameters_callback(self._pre_set)
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    def configure(self) -> PredictorConfig:
        """Check the current values and build their configuration (for ``on_configure``).

        Raises
        ------
        ParameterError
            With every start-up value refused (``--params-file``), or why the set does not make
            a forecast.
        """
        with self._lock:
            if self.startup_errors:
                reasons = "; ".join(self.startup_errors.values())
                raise ParameterError(
                    f"invalid parameters: {reasons} (the parameter file's value is not taken: "
                    "set the parameter, then configure)"
                )
            self.config = PredictorConfig.build(self.values, self.config)
            return self.config

    def unconfigure(self) -> None:
        """Forget the configuration (``on_cleanup``); changes are only checked until the next."""
        with self._lock:
            self.config = None

    def _refuse(self, reason: str) -> SetParametersResult:
        self._node.get_logger().warning(f"parameter change refused: {reason}")
        return SetParametersResult(successful=False, reason=reason)

    def _pre_set(self, parameters: list[Parameter]) -> list[Parameter]:
        # Runs before rclpy's own descriptor checks (type, range), which refuse without a log
        # line of ours: say here why a value will be refused.
        widened = [_widened(p) for p in parameters]
        for parameter in widened:
            if parameter.name in RETIRED_PARAMETERS:  # not declared: rclpy refuses it after this
                self._node.get_logger().warning(
                    f"parameter change refused: {RETIRED_PARAMETERS[parameter.name]}"
                )
            if parameter.name in PARAMETERS:
                try:
                    check_parameter(parameter)
                except ParameterError as exc:
                    self._node.get_logger().warning(f"parameter change refused: {exc}")
        return widened

    def _on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        current = self.values
        candidate = dict(current)
        try:
            for parameter in parameters:
                if parameter.name in PARAMETERS:
                    candidate[parameter.name] = check_parameter(parameter)
        except ParameterError as exc:
            # Already logged by _pre_set.
            return SetParametersResult(successful=False, reason=str(exc))
        if candidate == current:
            return SetParametersResult(successful=True)
        try:
            PredictorConfig.build(candidate, self.config)
        except ParameterError as exc:
            changed = sorted(n for n in candidate if candidate[n] != current[n])
            return self._refuse(f"{', '.join(changed)}: {exc}")
        return SetParametersResult(successful=True)

    def _post_set(self, parameters: list[Parameter]) -> None:
        with self._lock:
            values = dict(self.values)
            changed = False
            for parameter in parameters:
                if parameter.name in PARAMETERS:
                    values[parameter.name] = check_parameter(parameter)
                    self.startup_errors.pop(parameter.name, None)
                    changed = True
            if not changed or values == self.values:
                return
            self.values = values
            if self.config is None:
                return
            self.config = PredictorConfig.build(values, self.config)
            config = self.config
        self._on_change(config)
