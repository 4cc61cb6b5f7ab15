"""Full-circle aerodynamic coefficients (paper section 3, eqs. 17-23) and tabulated CSVs.

The analytic coefficients are checked against the paper's formulas written out here
(sin 2 alpha, cos 2 alpha: a different evaluation path from the module's sin * cos), the
tabulated route against the same formulas sampled into a CSV, with the cubic-spline
error bound as tolerance.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tumble_ros.physics.aerodynamics import AeroTable, coefficients
from tumble_ros.physics.body import Body

# Paper Table 1 (Ariane 5): C_L_alpha, a, l, C_D0, K.
CL_ALPHA = 0.0955
CP_OFFSET_M = -1.5
LENGTH_M = 50.5
CM_ALPHA = CP_OFFSET_M / LENGTH_M * CL_ALPHA  # eq. 20
CD0 = 0.05
K_INDUCED = 1.24

# The full circle and beyond (the coefficients must be 2 pi periodic), 0.25 deg steps, plus
# the exact multiples of 90 deg.
ALPHA = np.concatenate(
    [np.linspace(-2.0 * math.pi, 4.0 * math.pi, 4321), np.arange(-4, 9) * (math.pi / 2)]
)

# Agreement of two evaluations of the same formula (sin a cos a vs sin(2a)/2, ...): a few
# rounding errors of numbers of order 1.
ROUNDING = 1e-15


def analytic(alpha: np.ndarray, wake: str) -> tuple[np.ndarray, ...]:
    """C_L, C_D, C_M, dC_M/dalpha of eqs. 17, 23, 19 and 22, written out independently."""
    cl = 0.5 * CL_ALPHA * np.sin(2.0 * alpha)  # eq. 17
    cm = 0.5 * CM_ALPHA * np.sin(2.0 * alpha)  # eq. 19
    dcm = CM_ALPHA * np.cos(2.0 * alpha)  # eq. 22 divided by alpha'
    if wake == "abs":
        s = np.abs(np.sin(alpha))
    elif wake == "signed":
        s = np.sin(alpha)
    else:
        s = np.zeros_like(alpha)
    wake_term = 2.0 * math.pi * s / (4.0 + math.pi * s)  # eq. 23, third term
    cd = CD0 + K_INDUCED * cl**2 + wake_term  # eq. 23
    return cl, cd, cm, dcm


def module(alpha: np.ndarray, wake: str, table: AeroTable | None = None) -> np.ndarray:
    return coefficients(alpha, CL_ALPHA, CM_ALPHA, CD0, K_INDUCED, wake, table)


@pytest.mark.parametrize("wake", ["abs", "signed", "off"])
def test_coefficients_match_eqs_17_19_22_23_over_the_full_circle(wake: str) -> None:
    """Tolerance: ROUNDING (1e-15 absolute; all coefficients are O(1) or smaller)."""
    cl, cd, cm, dcm = module(ALPHA, wake)
    ref_cl, ref_cd, ref_cm, ref_dcm = analytic(ALPHA, wake)
    np.testing.assert_allclose(cl, ref_cl, rtol=0, atol=ROUNDING)
    np.testing.assert_allclose(cd, ref_cd, rtol=0, atol=ROUNDING)
    np.testing.assert_allclose(cm, ref_cm, rtol=0, atol=ROUNDING)
    np.testing.assert_allclose(dcm, ref_dcm, rtol=0, atol=ROUNDING)


def test_moment_slope_is_the_derivative_of_the_moment() -> None:
    """dC_M/dalpha (eq. 22) against a central difference of C_M (eq. 19).

    Tolerance: the central difference's truncation error h^2/6 max|C_M'''| =
    h^2/6 * 4 |C_M_alpha| plus its rounding 1e-16/h; with h = 1e-4 that is ~2e-11.
    """
    h = 1e-4
    _, _, cm_plus, _ = module(ALPHA + h, "abs")
    _, _, cm_minus, _ = module(ALPHA - h, "abs")
    _, _, _, dcm = module(ALPHA, "abs")
    tolerance = h**2 / 6.0 * 4.0 * abs(CM_ALPHA) + 1e-16 / h
    np.testing.assert_allclose(dcm, (cm_plus - cm_minus) / (2.0 * h), rtol=0, atol=tolerance)


def test_abs_wake_drag_is_never_below_friction_drag() -> None:
    _, cd, _, _ = module(ALPHA, "abs")
    assert np.all(cd >= CD0)
    # and the wake term is really there: broadside (90 deg) it is 2 pi/(4 + pi) = 0.88
    _, cd90, _, _ = module(np.array([math.pi / 2]), "abs")
    assert cd90[0] == pytest.approx(CD0 + 2.0 * math.pi / (4.0 + math.pi), abs=ROUNDING)


def test_signed_wake_gives_negative_wake_drag_where_sin_alpha_is_negative() -> None:
    cl, cd, _, _ = module(ALPHA, "signed")
    wake_drag = cd - CD0 - K_INDUCED * cl**2
    negative_side = np.sin(ALPHA) < -1e-3
    positive_side = np.sin(ALPHA) > 1e-3
    assert negative_side.sum() > 1000
    assert np.all(wake_drag[negative_side] < 0.0)
    assert np.all(wake_drag[positive_side] > 0.0)


def test_wake_off_drops_the_wake_term() -> None:
    """Tolerance: ROUNDING."""
    cl, cd, _, _ = module(ALPHA, "off")
    np.testing.assert_allclose(cd, CD0 + K_INDUCED * cl**2, rtol=0, atol=ROUNDING)
    # the abs variant differs by exactly the wake term
    _, cd_abs, _, _ = module(ALPHA, "abs")
    s = np.abs(np.sin(ALPHA))
    np.testing.assert_allclose(
        cd_abs - cd, 2.0 * math.pi * s / (4.0 + math.pi * s), rtol=0, atol=ROUNDING
    )


def test_lift_has_period_pi_and_vanishes_broadside() -> None:
    """Eq. 17's three requirements. Tolerance: ROUNDING (sin(pi/2) cos(pi/2) ~ 6e-17)."""
    cl, _, _, _ = module(ALPHA, "abs")
    cl_shifted, _, _, _ = module(ALPHA + math.pi, "abs")
    np.testing.assert_allclose(cl_shifted, cl, rtol=0, atol=ROUNDING)
    broadside = np.array([0.5, 1.5, -0.5, 2.5]) * math.pi
    cl_broadside, _, cm_broadside, _ = module(broadside, "abs")
    np.testing.assert_allclose(cl_broadside, 0.0, rtol=0, atol=ROUNDING)
    np.testing.assert_allclose(cm_broadside, 0.0, rtol=0, atol=ROUNDING)
    # small angles: C_L -> C_L_alpha alpha (eq. 16/30a), relative error 2 alpha^2/3
    small = np.array([1e-4, -1e-3, 1e-2])
    cl_small, _, cm_small, _ = module(small, "abs")
    np.testing.assert_allclose(cl_small, CL_ALPHA * small, rtol=(2.0 / 3.0) * 1e-4 * 1.01)
    np.testing.assert_allclose(cm_small, CM_ALPHA * small, rtol=(2.0 / 3.0) * 1e-4 * 1.01)


def test_moment_slope_is_cp_offset_over_length_times_lift_slope() -> None:
    """Eq. 20, and eq. 21: C_M / C_L = a / l at every alpha where C_L != 0."""
    body = Body(
        mass_kg=1.0,
        reference_area_m2=1.0,
        length_m=LENGTH_M,
        radius_of_gyration_m=1.0,
        cl_alpha=CL_ALPHA,
        cp_offset_m=CP_OFFSET_M,
        cd0=CD0,
        k_induced=K_INDUCED,
    )
    assert body.cm_alpha == pytest.approx(CP_OFFSET_M / LENGTH_M * CL_ALPHA, rel=1e-15)
    assert body.cm_alpha < 0.0  # a < 0: statically stable (docs/model.md, section 1)
    cl, _, cm, _ = coefficients(ALPHA, body.cl_alpha, body.cm_alpha, CD0, K_INDUCED, "abs")
    lifting = np.abs(cl) > 1e-6
    np.testing.assert_allclose(cm[lifting] / cl[lifting], CP_OFFSET_M / LENGTH_M, rtol=1e-12)


# --- tabulated coefficients ---------------------------------------------------------------


def write_table(path: Path, step_deg: float, wake: str, closing_row: bool) -> Path:
    """The analytic coefficients sampled at step_deg from 0 (and optionally at 360)."""
    alpha_deg = np.arange(0.0, 360.0 + (0.5 * step_deg if closing_row else 0.0), step_deg)
    if not closing_row:
        alpha_deg = alpha_deg[alpha_deg < 360.0 - 1e-9]
    cl, cd, cm, _ = analytic(np.radians(alpha_deg), wake)
    lines = ["alpha_deg,cl,cd,cm"]
    for row in zip(alpha_deg, cl, cd, cm, strict=True):
        lines.append(",".join(repr(float(value)) for value in row))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


# Dense evaluation points, all strictly between the 5-deg (and 2.5-deg) nodes.
BETWEEN = np.radians(np.arange(0.0, 360.0, 0.625) + 0.3125)


def spline_errors(table: AeroTable, wake: str) -> np.ndarray:
    """Max |tabulated - analytic| of C_L, C_D, C_M, dC_M/dalpha on BETWEEN."""
    got = module(BETWEEN, wake, table)
    ref = np.array(analytic(BETWEEN, wake))
    return np.max(np.abs(got - ref), axis=1)


@pytest.mark.parametrize("closing_row", [False, True], ids=["0-355", "0-360"])
def test_tabulated_smooth_coefficients_within_the_cubic_spline_bound(
    tmp_path: Path, closing_row: bool
) -> None:
    """A 5-deg table of eqs. 17, 19, 23 (wake off: smooth) read back from CSV.

    Tolerance: the error bound of periodic cubic spline interpolation,
    |f - s| <= 5/384 h^4 max|f''''| and |f' - s'| <= 1/24 h^3 max|f''''| (Hall 1968;
    Hall & Meyer 1976), with max|f''''| = 8 |C_L_alpha| for C_L, 8 |C_M_alpha| for C_M and
    32 K C_L_alpha^2 for C_D = C_D0 + K C_L_alpha^2 (1 - cos 4 alpha)/8. At h = 5 deg:
    5.8e-7 (C_L), 2.7e-7 (C_D), 1.7e-8 (C_M), 6.3e-7 (dC_M/dalpha).
    """
    table = AeroTable.from_csv(write_table(tmp_path / "aero.csv", 5.0, "off", closing_row))
    h = math.radians(5.0)
    fourth = np.array([8 * CL_ALPHA, 32 * K_INDUCED * CL_ALPHA**2, 8 * abs(CM_ALPHA)])
    value_bound = 5.0 / 384.0 * h**4 * fourth
    slope_bound = h**3 / 24.0 * fourth[2]
    errors = spline_errors(table, "off")
    assert np.all(errors[:3] <= value_bound), (errors, value_bound)
    assert errors[3] <= slope_bound, (errors[3], slope_bound)
    # on the nodes the table is reproduced to rounding
    nodes = np.radians(np.arange(0.0, 360.0, 5.0))
    np.testing.assert_allclose(
        module(nodes, "off", table)[:3], np.array(analytic(nodes, "off"))[:3], atol=1e-15
    )


def test_a_closing_360_row_changes_nothing(tmp_path: Path) -> None:
    without = AeroTable.from_csv(write_table(tmp_path / "a.csv", 5.0, "abs", False))
    with_row = AeroTable.from_csv(write_table(tmp_path / "b.csv", 5.0, "abs", True))
    np.testing.assert_array_equal(without.breaks, with_row.breaks)
    np.testing.assert_array_equal(without.coef, with_row.coef)


def test_tabulated_error_converges_as_h_to_the_fourth(tmp_path: Path) -> None:
    """Halving the spacing (5 -> 2.5 deg) divides the value errors by 2^4 = 16 and the
    slope error by 2^3 = 8. Tolerance: 12..20 and 6..10, the asymptotic ratio with room for
    the next-order term (observed 16.0-16.2 and 8.0)."""
    coarse = spline_errors(
        AeroTable.from_csv(write_table(tmp_path / "c.csv", 5.0, "off", False)), "off"
    )
    fine = spline_errors(
        AeroTable.from_csv(write_table(tmp_path / "f.csv", 2.5, "off", False)), "off"
    )
    ratios = coarse / fine
    assert np.all((ratios[:3] > 12.0) & (ratios[:3] < 20.0)), ratios
    assert 6.0 < ratios[3] < 10.0, ratios


def test_tabulated_abs_wake_drag_is_only_first_order_at_its_kinks(tmp_path: Path) -> None:
    """|sin alpha| has a slope jump of pi (in the wake term's units) at 0 and 180 deg, where
    no cubic spline can be h^4-accurate: the error there scales as h (halving h halves it),
    of the order of h * jump / 10 (2.3e-2 at 5 deg). Tolerance: ratio 1.7..2.3, and the
    5-deg error below h * pi / 10. (A user's table of a drag with a kink should be dense
    near the kink.)"""
    coarse = spline_errors(
        AeroTable.from_csv(write_table(tmp_path / "c.csv", 5.0, "abs", False)), "abs"
    )
    fine = spline_errors(
        AeroTable.from_csv(write_table(tmp_path / "f.csv", 2.5, "abs", False)), "abs"
    )
    assert 1.7 < coarse[1] / fine[1] < 2.3, (coarse[1], fine[1])
    assert coarse[1] < math.radians(5.0) * math.pi / 10.0


# --- malformed tables ---------------------------------------------------------------------


def write_rows(path: Path, header: str, alpha_deg: np.ndarray) -> Path:
    cl, cd, cm, _ = analytic(np.radians(alpha_deg), "abs")
    columns = {"alpha_deg": alpha_deg, "cl": cl, "cd": cd, "cm": cm}
    names = header.split(",")
    rows = [",".join(repr(float(columns[n][i])) for n in names) for i in range(alpha_deg.size)]
    path.write_text(header + "\n" + "\n".join(rows) + "\n", encoding="utf-8")
    return path


FULL = np.arange(0.0, 360.0, 5.0)


def test_missing_column_is_refused(tmp_path: Path) -> None:
    path = write_rows(tmp_path / "t.csv", "alpha_deg,cl,cd", FULL)
    with pytest.raises(ValueError, match=r"(?i)columns.*cm"):
        AeroTable.from_csv(path)


def test_non_increasing_alpha_is_refused(tmp_path: Path) -> None:
    alpha = FULL.copy()
    alpha[[10, 11]] = alpha[[11, 10]]
    with pytest.raises(ValueError, match="increasing"):
        AeroTable.from_csv(write_rows(tmp_path / "swap.csv", "alpha_deg,cl,cd,cm", alpha))
    repeated = np.insert(FULL, 20, FULL[20])
    with pytest.raises(ValueError, match="increasing"):
        AeroTable.from_csv(write_rows(tmp_path / "rep.csv", "alpha_deg,cl,cd,cm", repeated))


def test_table_not_starting_at_zero_is_refused(tmp_path: Path) -> None:
    path = write_rows(tmp_path / "t.csv", "alpha_deg,cl,cd,cm", FULL[1:])
    with pytest.raises(ValueError, match="start at alpha_deg = 0"):
        AeroTable.from_csv(path)


@pytest.mark.parametrize("last_deg", [175.0, 270.0, 330.0])
def test_table_short_of_the_full_circle_is_refused(tmp_path: Path, last_deg: float) -> None:
    """A table must cover 0-360 deg. One that stops at 270 deg leaves a 90-deg gap that
    the periodic spline bridges with a single cubic: nothing of the table is there.

    The criterion used here: the gap from the last row to 360 deg may be no wider than
    the table's own widest spacing (5 deg for these tables)."""
    alpha = FULL[FULL <= last_deg]
    path = write_rows(tmp_path / "t.csv", "alpha_deg,cl,cd,cm", alpha)
    with pytest.raises(ValueError, match="full circle"):
        AeroTable.from_csv(path)


def test_full_circle_table_with_the_usual_closing_gap_is_accepted(tmp_path: Path) -> None:
    """The counterpart of the refusal above: 0..355 at 5 deg is a full circle."""
    table = AeroTable.from_csv(write_rows(tmp_path / "t.csv", "alpha_deg,cl,cd,cm", FULL))
    assert table.alpha_rad.size == FULL.size


def test_closing_row_that_disagrees_with_the_first_is_refused(tmp_path: Path) -> None:
    alpha = np.append(FULL, 360.0)
    path = write_rows(tmp_path / "t.csv", "alpha_deg,cl,cd,cm", alpha)
    text = path.read_text(encoding="utf-8").splitlines()
    fields = text[-1].split(",")
    fields[2] = "0.5"  # cd at 360 deg != cd at 0 deg
    text[-1] = ",".join(fields)
    path.write_text("\n".join(text) + "\n", encoding="utf-8")
    with pytest.raises(ValueError, match="360"):
        AeroTable.from_csv(path)
