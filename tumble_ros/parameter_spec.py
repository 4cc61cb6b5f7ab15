"""What one parameter is: its type, unit, allowed values and meaning, and how a value is checked.

`ParameterSpec` validates one value (type coercion without silent surprises, finite numbers,
ranges, choices) and raises `ParameterError` with a message that names the parameter. The
table of every parameter is `tumble_ros.parameter_table`; reading parameter files and the
defaults is `tumble_ros.parameters`. This module imports no ROS code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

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
