"""A sensitivity sweep's forecasts as tables: markdown, CSV and the cells they share.

A sweep (`Sweep`) is one nominal forecast per swept value and per column group (a model and,
for the free-fall model, a root: `ColumnGroup`); ``tumble-sweep`` (:mod:`tumble_ros.cli.sweep`)
runs it. The markdown table shows, per group, the fall mode, the period, the range of the
continuous angle of attack, the apex height and the impact point and fall time, or why there is
none; the CSV holds the same forecasts as raw numbers with their status and reason. This module
reads the forecasts' fields only: nothing here integrates.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tumble_ros.report.summary import fixed

if TYPE_CHECKING:  # the annotations only; importing the physics would load numba
    from tumble_ros.physics.fall import FallForecast

#: Per column group, the fields of ``--csv`` (after the KEY column), named ``GROUP.FIELD``.
CSV_FIELDS = (
    "status",
    "mode",
    "period_s",
    "alpha_min_deg",
    "alpha_max_deg",
    "apex_z_m",
    "impact_x_m",
    "fall_time_s",
    "reason",
)

#: Per column group, the markdown columns (after the KEY column).
MARKDOWN_FIELDS = (
    "mode",
    "period (s)",
    "alpha (deg)",
    "apex Z (m)",
    "impact X (m)",
    "fall time (s)",
)


@dataclass(frozen=True)
class ColumnGroup:
    """One model and, for the free-fall model, one root of eq. 27 (or the physical route)."""

    model: str
    root: str | None = None

    @property
    def label(self) -> str:
        """``exact`` or ``free_fall/plus``: the group's name in headers and legends."""
        return self.model if self.root is None else f"{self.model}/{self.root}"


@dataclass(frozen=True)
class Sweep:
    """The forecasts of a sweep: ``forecasts[i][j]`` is value ``i`` in group ``j``.

    ``documents[i][j]``, when given, is the same cell's ``tumble-forecast --json`` object (the
    fall in the world, its vacuum IIP, the limits); empty when the sweep made none.
    """

    key: str
    values: tuple[float, ...]
    groups: tuple[ColumnGroup, ...]
    forecasts: tuple[tuple[FallForecast, ...], ...]
    documents: tuple[tuple[dict[str, Any], ...], ...] = ()

    def series(self, group: ColumnGroup) -> list[FallForecast]:
        """The forecasts of one group, in the order of the values."""
        column = self.groups.index(group)
        return [row[column] for row in self.forecasts]


def format_value(value: float) -> str:
    """A swept value as written: integers without a decimal point, others in 6 digits."""
    if value.is_integer() and abs(value) < 1e15:
        return f"{int(value):d}"
    return f"{value:.6g}"


def _fixed(value: float | None, decimals: int) -> str:
    """A table cell: ``value`` with ``decimals`` decimals, empty when absent or non-finite."""
    return fixed(value, decimals, missing="")


def alpha_range(forecast: FallForecast) -> str:
    """The continuous angle of attack's range, ``min..max`` in deg (one decimal)."""
    return f"{_fixed(forecast.alpha_min_deg, 1)}..{_fixed(forecast.alpha_max_deg, 1)}"


def outcome_cells(forecast: FallForecast) -> tuple[str, str]:
    """(impact X in m, fall time in s), or the reason there is no impact point."""
    if forecast.impact:
        return _fixed(forecast.impact_x_m, 1), _fixed(forecast.fall_time_s, 2)
    if forecast.status == "no_impact":
        return f"no impact within {_fixed(forecast.end_time_s, 0)} s", ""
    reason = forecast.reason or "no reason given"
    return f"{forecast.status} at t = {_fixed(forecast.end_time_s, 2)} s: {reason}", ""


def markdown_cells(forecast: FallForecast) -> tuple[str, ...]:
    """One group's markdown cells (MARKDOWN_FIELDS) for one value.

    A failed forecast shows only why: its mode and ranges describe a fall cut short.
    """
    impact_x, fall_time = outcome_cells(forecast)
    if forecast.status == "failed":
        return ("", "", "", "", impact_x, fall_time)
    return (
        forecast.mode,
        _fixed(forecast.period_s, 2),
        alpha_range(forecast),
        _fixed(forecast.apex_z_m, 0),
        impact_x,
        fall_time,
    )


def markdown_table(
    header: Sequence[str], rows: Sequence[Sequence[str]], right: Sequence[bool]
) -> str:
    """A markdown table with padded columns; ``right[i]`` aligns column i to the right."""
    widths = [max(3, len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]

    def line(cells: Sequence[str]) -> str:
        padded = [
            c.rjust(w) if r else c.ljust(w) for c, w, r in zip(cells, widths, right, strict=True)
        ]
        return "| " + " | ".join(padded) + " |"

    rule = ["-" * (w - 1) + ":" if r else "-" * w for w, r in zip(widths, right, strict=True)]
    return "\n".join([line(header), "| " + " | ".join(rule) + " |", *(line(r) for r in rows)])


def format_markdown(sweep: Sweep) -> str:
    """The sweep as a markdown table: one row per value, MARKDOWN_FIELDS per group."""
    header = [sweep.key] + [f"{g.label} {field}" for g in sweep.groups for field in MARKDOWN_FIELDS]
    right = [True] + [field != "mode" for _ in sweep.groups for field in MARKDOWN_FIELDS]
    rows = [
        [format_value(value)] + [cell for forecast in row for cell in markdown_cells(forecast)]
        for value, row in zip(sweep.values, sweep.forecasts, strict=True)
    ]
    return markdown_table(header, rows, right)


def csv_header(sweep: Sweep) -> list[str]:
    """The KEY, then ``GROUP.FIELD`` for every group and CSV_FIELDS."""
    return [sweep.key] + [f"{g.label}.{field}" for g in sweep.groups for field in CSV_FIELDS]


def _csv_cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        # repr: the shortest text that reads back as the same float, so that the CSV
        # holds exactly what tumble-forecast --json prints
        return repr(value + 0.0) if math.isfinite(value) else ""
    return str(value)


def write_csv(sweep: Sweep, path: str | Path) -> None:
    """The sweep as CSV: header :func:`csv_header`, one row per value, raw numbers.

    Angles in deg, lengths in m, times in s; a field without a value (no period, no impact)
    is empty. Mode, ranges and apex are the fall as integrated, also when it failed
    (``status`` and ``reason`` say so).
    """
    with open(path, "w", newline="", encoding="utf-8") as stream:
        writer = csv.writer(stream)
        writer.writerow(csv_header(sweep))
        for value, row in zip(sweep.values, sweep.forecasts, strict=True):
            cells = [_csv_cell(value)]
            for forecast in row:
                record = forecast.to_json_dict()
                cells += [_csv_cell(record[field]) for field in CSV_FIELDS]
            writer.writerow(cells)
