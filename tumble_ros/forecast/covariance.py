"""The tracker's covariance: checked, rotated into the world frame, and chosen for the ensemble.

A tracker publishes the uncertainty of the state it estimates in the covariance fields of its
messages: the row-major 6x6 of ``geometry_msgs/PoseWithCovariance`` and ``TwistWithCovariance``
(x, y, z, rotation about x, y, z), the 3x3 of ``sensor_msgs/NavSatFix`` (east, north, up at the
fix, with ``position_covariance_type``) and of ``sensor_msgs/Imu``. This module takes the
position (or linear-velocity) block of such a matrix and says what it is:

- **usable**: finite, non-negative variances, symmetric and positive semi-definite up to
  round-off (the matrix returned is symmetrised);
- **absent**: nothing is known. All zeros (the ROS convention for "covariance unknown"), a
  NavSatFix ``COVARIANCE_TYPE_UNKNOWN``, or, where ``sensor_msgs/Imu`` defines it, -1 in element
  0 ("no estimate": the data itself is missing, not only its covariance);
- **bad**: NaN or inf, a negative variance, not symmetric, or not positive semi-definite: an
  error upstream, said with a reason.

Absent and bad both mean the ensemble falls back to the ``ensemble.position_sigma_m`` and
``ensemble.velocity_sigma_m_s`` parameters; :func:`select_state_covariance` makes that choice
with the ``ensemble.state_covariance`` parameter and says which source was used and why.

Frames: a covariance rotates as ``R P R^T`` (:func:`rotate_covariance`) with the rotation of the
vectors it describes: :func:`local_enu_to_world` for the ENU axes at a fix into the world (ENU of
the origin) axes, ``quaternion_to_matrix`` of the attitude for the body frame.

No ROS here: the node (and the bag reader) pass the message fields as numbers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from tumble_ros.arrays import FloatArray
from tumble_ros.forecast.geodesy import GeodeticOrigin

CovarianceStatus = Literal["usable", "absent", "bad"]
CovarianceSource = Literal["message", "parameters"]
StateCovarianceMode = Literal["auto", "parameters", "message"]

#: The values of ``ensemble.state_covariance``.
STATE_COVARIANCE_MODES: tuple[StateCovarianceMode, ...] = ("auto", "parameters", "message")

#: Relative asymmetry, max |P - P^T| / max |P|, put down to round-off. Producers that compute
#: their covariance in float32 leave about 1e-7; an asymmetry larger than 1e-6 is an error.
SYMMETRY_RTOL = 1e-6

#: An eigenvalue below -PSD_RTOL * max |P| makes a matrix not positive semi-definite. A rank-
#: deficient (singular) covariance computed in float32 has eigenvalues of about -1e-7 times its
#: scale; one of -1e-6 times the scale or below is a real negative variance in some direction.
PSD_RTOL = 1e-6

#: ``sensor_msgs/NavSatFix`` ``position_covariance_type`` values.
NAVSAT_COVARIANCE_UNKNOWN = 0
NAVSAT_COVARIANCE_APPROXIMATED = 1
NAVSAT_COVARIANCE_DIAGONAL_KNOWN = 2
NAVSAT_COVARIANCE_KNOWN = 3

#: The ``sensor_msgs/Imu`` flag in element 0 of a covariance: "no estimate of this quantity".
IMU_NO_ESTIMATE = -1.0


@dataclass(frozen=True, eq=False)
class CovarianceCheck:
    """What a covariance from a message is, and the matrix when it can be used.

    Attributes
    ----------
    status : {'usable', 'absent', 'bad'}
        See the module docstring.
    matrix : numpy.ndarray, shape (3, 3), or None
        The symmetrised matrix when usable (read-only), else None. Unit of the message's
        quantity squared (m^2, (m/s)^2, rad^2).
    reason : str
        Why it is absent or bad (names the field), for a log line and the audit record; empty
        when usable.
    no_estimate : bool
        True for the ``sensor_msgs/Imu`` "-1 in element 0" flag: the quantity itself is missing.
    """

    status: CovarianceStatus
    matrix: FloatArray | None
    reason: str = ""
    no_estimate: bool = False

    @property
    def usable(self) -> bool:
        """Whether the matrix can be used."""
        return self.status == "usable"


def _absent(reason: str, no_estimate: bool = False) -> CovarianceCheck:
    return CovarianceCheck("absent", None, reason, no_estimate)


def _bad(reason: str) -> CovarianceCheck:
    return CovarianceCheck("bad", None, reason)


def _as_array(values: ArrayLike, name: str, size: int) -> FloatArray | CovarianceCheck:
    """``values`` as a float array of ``size`` elements, or the bad check saying why not."""
    try:
        array = np.array(values, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        return _bad(f"{name} is not numeric")
    if array.size != size:
        return _bad(f"{name} has {array.size} elements, expected {size}")
    return array


def check_covariance(
    values: ArrayLike, name: str, *, imu_no_estimate_flag: bool = False
) -> CovarianceCheck:
    """Check a 3x3 covariance (row-major 9 values or a 3x3 array).

    Parameters
    ----------
    values : array_like, 9 elements or shape (3, 3)
        The covariance, row-major; unit of the quantity squared.
    name : str
        What it is, for the reason (``"vehicle/odom pose covariance"``).
    imu_no_estimate_flag : bool, optional
        Honour the ``sensor_msgs/Imu`` convention: -1 in element 0 means "no estimate".

    Returns
    -------
    CovarianceCheck
        Usable (symmetrised), absent (all zeros; the -1 flag) or bad (NaN or inf, a negative
        variance, not symmetric beyond `SYMMETRY_RTOL`, an eigenvalue below -`PSD_RTOL` times the
        largest element), with the reason.
    """
    array = _as_array(values, name, 9)
    if isinstance(array, CovarianceCheck):
        return array
    if imu_no_estimate_flag and array[0] == IMU_NO_ESTIMATE:
        return _absent(f"{name}: element 0 is -1 (no estimate)", no_estimate=True)
    if not np.all(np.isfinite(array)):
        return _bad(f"{name} is not finite (NaN or inf)")
    if not np.any(array):
        return _absent(f"{name} is all zeros (unknown)")
    matrix = array.reshape(3, 3)
    diagonal = np.diag(matrix)
    if np.any(diagonal < 0.0):
        return _bad(f"{name} has a negative variance on its diagonal ({_format(diagonal)})")
    scale = float(np.max(np.abs(matrix)))
    asymmetry = float(np.max(np.abs(matrix - matrix.T)))
    if asymmetry > SYMMETRY_RTOL * scale:
        return _bad(
            f"{name} is not symmetric (largest |P - P^T| {asymmetry:.3g}, "
            f"{asymmetry / scale:.3g} of its largest element)"
        )
    symmetric = 0.5 * (matrix + matrix.T)
    smallest = float(np.linalg.eigvalsh(symmetric)[0])
    if smallest < -PSD_RTOL * scale:
        return _bad(
            f"{name} is not positive semi-definite (eigenvalue {smallest:.3g}, "
            f"largest element {scale:.3g})"
        )
    symmetric.setflags(write=False)
    return CovarianceCheck("usable", symmetric)


def _format(values: FloatArray) -> str:
    return ", ".join(f"{value:.6g}" for value in values.tolist())


def translation_block(values: ArrayLike, name: str) -> CovarianceCheck:
    """Check the translational 3x3 block of a ROS 6x6 covariance.

    The 6x6 of ``PoseWithCovariance`` (x, y, z, rotation about x, y, z; m^2 in the block) and of
    ``TwistWithCovariance`` (linear, angular; (m/s)^2 in the block), row-major, 36 values. Only
    the block is judged: an orientation part that is unknown or odd does not spoil the position.

    Parameters
    ----------
    values : array_like, 36 elements or shape (6, 6)
        The covariance, row-major.
    name : str
        What it is, for the reason.

    Returns
    -------
    CovarianceCheck
        As :func:`check_covariance` for the block (rows and columns 0-2).
    """
    array = _as_array(values, name, 36)
    if isinstance(array, CovarianceCheck):
        return array
    return check_covariance(array.reshape(6, 6)[:3, :3], f"{name} (translational block)")


def navsat_covariance(values: ArrayLike, covariance_type: int, name: str) -> CovarianceCheck:
    """Check the ``position_covariance`` of a ``sensor_msgs/NavSatFix``.

    Parameters
    ----------
    values : array_like, 9 elements
        East, north, up at the fix, row-major, m^2.
    covariance_type : int
        ``position_covariance_type``: UNKNOWN (0) is absent whatever the values;
        DIAGONAL_KNOWN (2) keeps only the diagonal (the message says the rest is not known);
        APPROXIMATED (1) and KNOWN (3) are used as given; anything else is bad.
    name : str
        What it is, for the reason.

    Returns
    -------
    CovarianceCheck
        In the ENU axes at the fix (rotate with :func:`local_enu_to_world`).
    """
    kind = int(covariance_type)
    if kind == NAVSAT_COVARIANCE_UNKNOWN:
        return _absent(f"{name}: position_covariance_type is COVARIANCE_TYPE_UNKNOWN")
    if kind not in (
        NAVSAT_COVARIANCE_APPROXIMATED,
        NAVSAT_COVARIANCE_DIAGONAL_KNOWN,
        NAVSAT_COVARIANCE_KNOWN,
    ):
        return _bad(f"{name}: position_covariance_type {kind} is not one of 0-3")
    array = _as_array(values, name, 9)
    if isinstance(array, CovarianceCheck):
        return array
    if kind == NAVSAT_COVARIANCE_DIAGONAL_KNOWN:
        array = np.diag(np.diag(array.reshape(3, 3))).reshape(9)
    return check_covariance(array, name)


def imu_orientation_known(values: ArrayLike, name: str) -> CovarianceCheck:
    """Whether a ``sensor_msgs/Imu`` orientation can be used, from its ``orientation_covariance``.

    The message's definition: -1 in element 0 means the IMU gives no orientation estimate (the
    orientation is to be disregarded); all zeros means the covariance is unknown, the
    orientation itself still being data (to be used with a covariance from elsewhere). So the
    orientation is used when the check is usable or absent without ``no_estimate``, and refused
    when ``no_estimate`` is set or the check is bad (a NaN or negative variance says the
    producer's orientation output is broken).

    Returns
    -------
    CovarianceCheck
        As :func:`check_covariance` with the -1 flag honoured.
    """
    return check_covariance(values, name, imu_no_estimate_flag=True)


# --------------------------------------------------------------------------------------------
# Frames
# --------------------------------------------------------------------------------------------


def rotate_covariance(covariance: ArrayLike, rotation: ArrayLike) -> FloatArray:
    """A covariance in another frame: ``R P R^T`` (symmetrised against round-off).

    Parameters
    ----------
    covariance : array_like, shape (3, 3)
        Covariance of a vector in frame A (any unit squared).
    rotation : array_like, shape (3, 3)
        ``R`` with ``v_B = R v_A``.

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        The covariance of the same vector in frame B, same unit.
    """
    p = np.asarray(covariance, dtype=np.float64)
    r = np.asarray(rotation, dtype=np.float64)
    rotated = r @ p @ r.T
    return np.asarray(0.5 * (rotated + rotated.T))


def local_enu_to_world(
    latitude_deg: float, longitude_deg: float, origin: GeodeticOrigin
) -> FloatArray:
    """Rotation from the ENU axes at a geodetic point to the world (ENU of the origin) axes.

    ``R = B_origin B_point^T`` with ``B`` the rows east, north, up in ECEF
    (:func:`tumble_ros.physics.earth.enu_basis`): local ENU to ECEF, then ECEF to the world. The
    two sets of axes differ by about 1 deg per 111 km from the origin.

    Parameters
    ----------
    latitude_deg, longitude_deg : float
        Geodetic latitude and longitude of the point, deg.
    origin : GeodeticOrigin
        The world frame's origin.

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        ``R`` with ``v_world = R v_local_enu``.
    """
    # Imported here: physics.earth loads numba, which importing the state history (and with it
    # this module) should not cost.
    from tumble_ros.physics.earth import enu_basis

    point = enu_basis(latitude_deg, longitude_deg)
    return np.asarray(enu_basis(origin.latitude_deg, origin.longitude_deg) @ point.T)


# --------------------------------------------------------------------------------------------
# Which covariance the ensemble uses
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class StateCovariance:
    """The covariance of the pre-breakup state the ensemble samples, and where it came from.

    Attributes
    ----------
    position_m2 : numpy.ndarray, shape (3, 3), or None
        World-frame position covariance, m^2; None: use ``ensemble.position_sigma_m``.
    velocity_m2_s2 : numpy.ndarray, shape (3, 3), or None
        World-frame velocity covariance, (m/s)^2; None: use ``ensemble.velocity_sigma_m_s``.
    position_source, velocity_source : {'message', 'parameters'}
        Where each came from.
    reason : str
        Why, in one line (for the audit record).
    warning : str or None
        Set when ``ensemble.state_covariance`` is ``message`` but the message's covariance could
        not be used (the fallback is then worth a warning).
    """

    position_m2: FloatArray | None
    velocity_m2_s2: FloatArray | None
    position_source: CovarianceSource
    velocity_source: CovarianceSource
    reason: str
    warning: str | None = None

    @property
    def source(self) -> Literal["message", "parameters", "mixed"]:
        """``message`` or ``parameters`` when both blocks agree, else ``mixed``."""
        if self.position_source == self.velocity_source:
            return self.position_source
        return "mixed"

    def record(self) -> dict[str, object]:
        """The audit record's entry: sources, the diagonal of what the message gave, the reason."""
        return {
            "source": self.source,
            "position_source": self.position_source,
            "velocity_source": self.velocity_source,
            "position_variance_m2": _diagonal(self.position_m2),
            "velocity_variance_m2_s2": _diagonal(self.velocity_m2_s2),
            "reason": self.reason,
        }


def _diagonal(matrix: FloatArray | None) -> list[float] | None:
    return None if matrix is None else [float(v) for v in np.diag(matrix)]


def _checked_world_matrix(matrix: ArrayLike | None, name: str) -> tuple[FloatArray | None, str]:
    if matrix is None:
        return None, f"no {name} covariance in the message"
    check = check_covariance(matrix, f"{name} covariance")
    if not check.usable:
        return None, check.reason
    return check.matrix, ""


def select_state_covariance(
    mode: str,
    position_m2: ArrayLike | None,
    velocity_m2_s2: ArrayLike | None,
    notes: Sequence[str] = (),
) -> StateCovariance:
    """Decide which covariance the ensemble samples the pre-breakup state from.

    Parameters
    ----------
    mode : {'auto', 'parameters', 'message'}
        ``ensemble.state_covariance``: ``auto`` uses the message's covariance where it is
        usable and the parameters elsewhere; ``parameters`` always the parameters; ``message``
        as ``auto``, but a fallback is a warning.
    position_m2, velocity_m2_s2 : array_like, shape (3, 3), or None
        The world-frame covariances the state carries (``StateAtInstant``), None when it has
        none. Checked again here (a bad matrix falls back).
    notes : sequence of str
        Why the state carries none (``StateAtInstant.covariance_notes``), for the reason.

    Returns
    -------
    StateCovariance
        Per block the message's matrix or None (the parameters), the sources and the reason.

    Raises
    ------
    ValueError
        If ``mode`` is not one of `STATE_COVARIANCE_MODES`.
    """
    if mode not in STATE_COVARIANCE_MODES:
        raise ValueError(
            f"ensemble.state_covariance must be one of {', '.join(STATE_COVARIANCE_MODES)}, "
            f"got {mode!r}"
        )
    if mode == "parameters":
        return StateCovariance(
            None,
            None,
            "parameters",
            "parameters",
            "ensemble.state_covariance is parameters: ensemble.position_sigma_m and "
            "ensemble.velocity_sigma_m_s",
        )
    position, position_why = _checked_world_matrix(position_m2, "position")
    velocity, velocity_why = _checked_world_matrix(velocity_m2_s2, "velocity")
    missing = [why for why in (position_why, velocity_why) if why]
    parts = []
    if position is not None and velocity is not None:
        parts.append("the message's position and velocity covariance")
    elif position is not None:
        parts.append("the message's position covariance, ensemble.velocity_sigma_m_s")
    elif velocity is not None:
        parts.append("ensemble.position_sigma_m, the message's velocity covariance")
    else:
        parts.append("ensemble.position_sigma_m and ensemble.velocity_sigma_m_s")
    explanation = "; ".join(dict.fromkeys([*missing, *notes]))
    if explanation:
        parts.append(f"({explanation})")
    reason = " ".join(parts)
    warning = None
    if mode == "message" and missing:
        warning = (
            "ensemble.state_covariance is message, but the message's covariance could not be "
            f"used: {explanation}; fell back to the ensemble.*_sigma parameters"
        )
    return StateCovariance(
        position,
        velocity,
        "message" if position is not None else "parameters",
        "message" if velocity is not None else "parameters",
        reason,
        warning,
    )
