"""The debris catalogue: the classes of pieces a breakup makes, and the pieces the ensemble draws.

A catalogue is a CSV file with the header::

    name, count, mass_kg, reference_area_m2, cd_factor, cl_factor, cm_factor, delta_v_sigma_m_s

one row per class: how many pieces of it one breakup makes, each piece's mass and reference area
(its mean projected area, which also stands in the casualty area), the factors on the vehicle's
drag, lift and pitching-moment coefficients, and the 1-sigma breakup velocity given to each
piece, per axis (isotropic in 3-D, as ``ensemble.delta_v_sigma_m_s``). Lines starting with ``#``
are comments. The intact vehicle falling whole is a catalogue too: one row, count 1
(`intact_vehicle`). The shipped catalogues and the reasoning behind the default one are in
docs/risk.md.

Each dispersed member of an ensemble is one piece: its class is drawn with probability
proportional to the class's count (`sample_piece_classes`), so every piece of the breakup counts
once, in the footprint and in the casualty expectation alike. No ROS imports.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tumble_ros.forecast.data_files import DataFileError, resolve_data_file

CATALOGUE_HEADER = (
    "name",
    "count",
    "mass_kg",
    "reference_area_m2",
    "cd_factor",
    "cl_factor",
    "cm_factor",
    "delta_v_sigma_m_s",
)
#: The breakup catalogue shipped for the default (Ariane 5-like) vehicle.
DEFAULT_CATALOGUE = "debris_catalogue.csv"
#: The intact default vehicle as a catalogue file (`intact_vehicle` builds it for any vehicle).
INTACT_VEHICLE_CATALOGUE = "intact_vehicle.csv"
#: Projected area of a standing person seen from above, m^2 (a 0.6 m square): the basic
#: casualty area model (RCC 321; FAA Flight Safety Analysis Handbook, 2011).
PERSON_AREA_M2 = 0.36
# The pieces of a breakup may weigh up to the vehicle's mass plus this relative slack (so that a
# catalogue written with rounded masses is not refused for a rounding).
_MASS_RTOL = 1e-9


class CatalogueError(ValueError):
    """A debris catalogue that cannot be used; the one-line message names the file and row."""


def casualty_area_m2(reference_area_m2: Any) -> Any:
    """Basic casualty area of a piece: (sqrt(A_person) + sqrt(A_piece))^2, m^2.

    The area within which a standing person (A_person = 0.36 m^2 seen from above) is hit by an
    inert piece falling vertically with projected area A_piece (RCC 321; FAA Flight Safety
    Analysis Handbook, 2011). Takes a float or an array.
    """
    return (math.sqrt(PERSON_AREA_M2) + np.sqrt(reference_area_m2)) ** 2


@dataclass(frozen=True)
class DebrisClass:
    """One row of a catalogue (units in the field names; factors are dimensionless)."""

    name: str
    count: int
    mass_kg: float
    reference_area_m2: float
    cd_factor: float
    cl_factor: float
    cm_factor: float
    delta_v_sigma_m_s: float

    @property
    def casualty_area_m2(self) -> float:
        """Basic casualty area of one piece, m^2."""
        return float(casualty_area_m2(self.reference_area_m2))


@dataclass(frozen=True)
class DebrisCatalogue:
    """The classes of one breakup.

    Attributes
    ----------
    classes : tuple of DebrisClass
        In file order; names unique, at least one piece in all.
    source : str
        Where it came from, for messages.

    Raises
    ------
    CatalogueError
        If it has no pieces or a name is used twice.
    """

    classes: tuple[DebrisClass, ...]
    source: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "classes", tuple(self.classes))
        where = self.source or "debris catalogue"
        if self.piece_count <= 0:
            raise CatalogueError(f"{where}: the catalogue has no pieces (every count is 0)")
        names = [c.name for c in self.classes]
        if len(set(names)) != len(names):
            raise CatalogueError(f"{where}: class names must be unique")

    @property
    def piece_count(self) -> int:
        """Pieces of one breakup, over all classes."""
        return sum(c.count for c in self.classes)

    @property
    def counts(self) -> NDArray[np.int64]:
        return np.array([c.count for c in self.classes], dtype=np.int64)

    @property
    def probabilities(self) -> NDArray[np.float64]:
        """Probability that a member is a piece of each class: count / piece_count."""
        return self.counts / float(self.piece_count)

    @property
    def total_mass_kg(self) -> float:
        """Sum over the classes of count x mass, kg."""
        return float(sum(c.count * c.mass_kg for c in self.classes))

    @property
    def casualty_area_m2_total(self) -> float:
        """Sum over the pieces of their basic casualty areas, m^2."""
        return float(sum(c.count * c.casualty_area_m2 for c in self.classes))

    @property
    def is_intact(self) -> bool:
        """One class of one piece: a body falling whole."""
        return len(self.classes) == 1 and self.classes[0].count == 1

    def check_vehicle_mass(self, vehicle_mass_kg: float) -> None:
        """Refuse a catalogue whose pieces weigh more than the vehicle.

        Raises
        ------
        CatalogueError
            If the total mass exceeds ``vehicle_mass_kg``.
        """
        if self.total_mass_kg > vehicle_mass_kg * (1.0 + _MASS_RTOL):
            raise CatalogueError(
                f"{self.source or 'debris catalogue'}: the pieces weigh "
                f"{self.total_mass_kg:.6g} kg in all (sum of count x mass_kg), more than the "
                f"vehicle's {vehicle_mass_kg:.6g} kg"
            )

    def as_rows(self) -> list[dict[str, Any]]:
        """The classes as dicts keyed by the CSV header."""
        return [{key: getattr(c, key) for key in CATALOGUE_HEADER} for c in self.classes]


def _number(row: Mapping[str, str], key: str, where: str) -> float:
    text = (row.get(key) or "").strip()
    try:
        value = float(text)
    except ValueError:
        raise CatalogueError(f"{where}: {key} is not a number ({text!r})") from None
    if not math.isfinite(value):
        raise CatalogueError(f"{where}: {key} must be finite (got {text!r})")
    return value


def _debris_class(row: Mapping[str, str], where: str) -> DebrisClass:
    name = (row.get("name") or "").strip()
    if not name:
        raise CatalogueError(f"{where}: the name is empty")
    where = f"{where} ({name})"
    count_value = _number(row, "count", where)
    if count_value < 0.0 or count_value != math.floor(count_value):
        raise CatalogueError(f"{where}: count must be a whole number >= 0 (got {row['count']!r})")
    values = {}
    for key in CATALOGUE_HEADER[2:]:
        value = _number(row, key, where)
        positive = key in ("mass_kg", "reference_area_m2")
        if value < 0.0 or (positive and value == 0.0):
            bound = "> 0" if positive else ">= 0"
            raise CatalogueError(f"{where}: {key} must be {bound} (got {value:g})")
        values[key] = value
    return DebrisClass(name=name, count=int(count_value), **values)


def parse_catalogue(text: str, source: str) -> DebrisCatalogue:
    """A catalogue from CSV text (see the module docstring for the format).

    Raises
    ------
    CatalogueError
        One line naming the source and the row: a wrong header, a missing or extra field, a value
        that is not a finite number, a negative count, mass, area, factor or delta-v (mass and
        area must be > 0), a count that is not whole, a repeated name, or no pieces at all.
    """
    lines = [
        line for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#")
    ]
    if not lines:
        raise CatalogueError(f"{source}: the catalogue has no header and no rows")
    reader = csv.reader(io.StringIO("\n".join(lines)))
    header = [field.strip() for field in next(reader)]
    if tuple(header) != CATALOGUE_HEADER:
        raise CatalogueError(
            f"{source}: the header must be {','.join(CATALOGUE_HEADER)} (got {','.join(header)})"
        )
    classes: list[DebrisClass] = []
    seen: set[str] = set()
    for number, fields in enumerate(reader, start=1):
        where = f"{source}: row {number}"
        if len(fields) != len(CATALOGUE_HEADER):
            raise CatalogueError(
                f"{where}: expected {len(CATALOGUE_HEADER)} fields, got {len(fields)}"
            )
        debris = _debris_class(dict(zip(CATALOGUE_HEADER, fields, strict=True)), where)
        if debris.name in seen:
            raise CatalogueError(f"{where} ({debris.name}): the name is used by an earlier row")
        seen.add(debris.name)
        classes.append(debris)
    if not classes:
        raise CatalogueError(f"{source}: the catalogue has no pieces (no rows)")
    return DebrisCatalogue(tuple(classes), source)


def read_catalogue(path: str | Path, vehicle_mass_kg: float | None = None) -> DebrisCatalogue:
    """Read a catalogue file (a bare name is looked up in the package data).

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file.
    vehicle_mass_kg : float, optional
        Refuse the catalogue if its pieces weigh more than this, kg.

    Raises
    ------
    CatalogueError
        If the file is missing or unreadable, or fails `parse_catalogue` or the mass check.
    """
    try:
        resolved = resolve_data_file(str(path), "debris catalogue")
    except DataFileError as exc:
        raise CatalogueError(str(exc)) from None
    if resolved is None:
        raise CatalogueError("debris catalogue: no path given")
    try:
        text = resolved.read_text(encoding="utf-8")
    except OSError as exc:
        raise CatalogueError(f"cannot read debris catalogue {resolved}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise CatalogueError(f"debris catalogue {resolved} is not UTF-8 text") from None
    catalogue = parse_catalogue(text, str(resolved))
    if vehicle_mass_kg is not None:
        catalogue.check_vehicle_mass(vehicle_mass_kg)
    return catalogue


def intact_vehicle(mass_kg: float, reference_area_m2: float) -> DebrisCatalogue:
    """The vehicle falling whole: one class, one piece, the vehicle's own coefficients."""
    return DebrisCatalogue(
        (
            DebrisClass(
                name="intact_vehicle",
                count=1,
                mass_kg=float(mass_kg),
                reference_area_m2=float(reference_area_m2),
                cd_factor=1.0,
                cl_factor=1.0,
                cm_factor=1.0,
                delta_v_sigma_m_s=0.0,
            ),
        ),
        "intact vehicle",
    )


def vehicle_reference_area_m2(params: Mapping[str, Any]) -> float:
    """``vehicle.reference_area_m2``, or pi R^2 when it is 0, m^2."""
    area = float(params["vehicle.reference_area_m2"])
    return area if area > 0.0 else math.pi * float(params["vehicle.radius_m"]) ** 2


def catalogue_from_parameters(params: Mapping[str, Any]) -> DebrisCatalogue:
    """The catalogue ``ensemble.debris_catalogue`` names, checked against ``vehicle.mass_kg``.

    The empty string is the intact vehicle of the ``vehicle.*`` parameters; a bare name is a
    shipped file (``debris_catalogue.csv``, ``intact_vehicle.csv``).

    Raises
    ------
    CatalogueError
        If the file cannot be used (the message starts with the parameter's name).
    """
    value = str(params["ensemble.debris_catalogue"])
    mass_kg = float(params["vehicle.mass_kg"])
    if value == "":
        return intact_vehicle(mass_kg, vehicle_reference_area_m2(params))
    try:
        return read_catalogue(value, mass_kg)
    except CatalogueError as exc:
        raise CatalogueError(f"ensemble.debris_catalogue: {exc}") from None


def sample_piece_classes(
    catalogue: DebrisCatalogue, size: int, rng: np.random.Generator
) -> NDArray[np.int64]:
    """Class index of ``size`` pieces drawn with probability proportional to the class counts.

    Parameters
    ----------
    catalogue : DebrisCatalogue
        The classes.
    size : int
        How many members to draw (>= 0).
    rng : numpy.random.Generator
        The draws come from it, so a seeded generator reproduces them. It gives ``size``
        uniform draws whatever the number of classes (one class too), so that the draws an
        ensemble makes after this one do not move when a catalogue gains or loses a class.
    """
    if size < 0:
        raise ValueError(f"size must be >= 0, got {size}")
    return np.asarray(
        rng.choice(len(catalogue.classes), size=size, p=catalogue.probabilities), dtype=np.int64
    )


@dataclass(frozen=True)
class PieceProperties:
    """Per-member properties of the drawn pieces (arrays of one length, units in the names)."""

    class_index: NDArray[np.int64]
    mass_kg: NDArray[np.float64]
    reference_area_m2: NDArray[np.float64]
    cd_factor: NDArray[np.float64]
    cl_factor: NDArray[np.float64]
    cm_factor: NDArray[np.float64]
    delta_v_sigma_m_s: NDArray[np.float64]

    @property
    def casualty_area_m2(self) -> NDArray[np.float64]:
        return np.asarray(casualty_area_m2(self.reference_area_m2), dtype=np.float64)


def piece_properties(catalogue: DebrisCatalogue, class_index: Any) -> PieceProperties:
    """The properties of the pieces ``class_index`` (from `sample_piece_classes`) names."""
    index = np.asarray(class_index, dtype=np.int64)
    if index.size and (index.min() < 0 or index.max() >= len(catalogue.classes)):
        raise ValueError(
            f"class indices must be in [0, {len(catalogue.classes)}), got "
            f"[{index.min()}, {index.max()}]"
        )

    def column(key: str) -> NDArray[np.float64]:
        values = np.array([getattr(c, key) for c in catalogue.classes], dtype=np.float64)
        return values[index]

    return PieceProperties(
        class_index=index,
        mass_kg=column("mass_kg"),
        reference_area_m2=column("reference_area_m2"),
        cd_factor=column("cd_factor"),
        cl_factor=column("cl_factor"),
        cm_factor=column("cm_factor"),
        delta_v_sigma_m_s=column("delta_v_sigma_m_s"),
    )
