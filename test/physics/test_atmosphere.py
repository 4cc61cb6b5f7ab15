"""US Standard Atmosphere 1976 density (tumble_ros.physics.atmosphere).

The reference densities are PUBLISHED values of the 1976 standard at GEOMETRIC altitude Z, not
the module's own output:

    U.S. Committee on Extension to the Standard Atmosphere (COESA), "U.S. Standard Atmosphere,
    1976", NOAA-S/T 76-1562 / NASA-TM-X-74335, NOAA, NASA and USAF, U.S. Government Printing
    Office, Washington D.C., October 1976 (NTRS 19770009539). Part 4, Table I, "Geometric
    altitude, metric units", density column rho (kg/m^3).

Table I is printed twice in the book: one set of pages steps in geopotential altitude H, the
other in geometric altitude Z. All values below are from the GEOMETRIC pages. (At the same
nominal number the two differ by up to 12 %: 71 km geometric is 7.1966E-05 kg/m^3, 71 km'
geopotential is 6.4211E-05 kg/m^3.)

Where the digits were transcribed from (no value was copied from this module):

* 0, 11, 20, 32, 47, 51 and 71 km: the transcription of Table I (geometric pages) in the
  galata project, file tests/validation/reference/ussa1976.csv (GitHub celikgo/galata, commit
  2df674803a1651d6aac1d8b5f268c9a75a6f09f5). Its header records that the values were read
  from the page images of the NTRS scan, not from the scan's unusable OCR layer, and that a
  second independent reading agreed. Density is printed with 5 significant figures there.
* 86 km: 6.958E-06, read directly from the density column of Table I (geometric pages, printed
  pp. 68-70) in the "Open Reentry Platform" (ORP) US76 high-altitude extension module (NTRS
  19770009539 transcription). The same 4-digit value is in the rayference/ussa1976 test suite
  (tests/test_core.py, test_create_below_86_km_layers_boundary_altitudes, at the top level
  84.852 km' = 86 km). At and above 86 km the book prints density with 4 significant figures.
* Cross-check for 0, 11 and 20 km (not used as reference): ICAO Doc 7488/3, which is identical
  to the 1976 standard below 32 km, gives 1.225, 3.64801E-01 and 8.89097E-02 kg/m^3
  (transcribed in the ambiance project, tests/table_data.py).
"""

from __future__ import annotations

import math
from decimal import Decimal

import numpy as np
import pytest

from tumble_ros.physics.atmosphere import density, density_at

# --- USSA76 constants (the book's Table 2 / Part 1), written out here and not imported, so the
# --- closed-form checks below are independent of the module under test.
R0_M = 6356766.0  # effective Earth radius for geopotential altitude, r0 (m)
G0 = 9.80665  # g0' (m^2 s^-2 m'^-1)
R_STAR = 8314.32  # universal gas constant R* (J kmol^-1 K^-1)
M0 = 28.9644  # sea-level mean molecular weight (kg kmol^-1)
T0_K = 288.15  # sea-level temperature (K)
P0_PA = 101325.0  # sea-level pressure (Pa)
TROPOSPHERE_LAPSE_K_PER_M = -0.0065  # L_0, K per geopotential metre
#: Geopotential altitudes H_b of the seven layer bases (USSA76 Table 4), m'.
LAYER_BASES_GEOPOTENTIAL_M = (0.0, 11000.0, 20000.0, 32000.0, 47000.0, 51000.0, 71000.0)

# The table prints five significant digits (rounding: at most 5e-5 relative); 1e-4 leaves room
# for the model's own float arithmetic and still catches a wrong constant in any layer.
REL_TOL = 1e-4

# (geometric altitude Z in m, density as PRINTED in Table I, kg/m^3). Kept as strings so the
# number of printed digits, and so the rounding bound of each entry, is part of the data.
PUBLISHED_TABLE_I_DENSITY = (
    (0.0, "1.2250E+00"),
    (11000.0, "3.6480E-01"),
    (20000.0, "8.8910E-02"),
    (32000.0, "1.3555E-02"),
    (47000.0, "1.4965E-03"),
    (51000.0, "9.0690E-04"),
    (71000.0, "7.1966E-05"),
    (86000.0, "6.958E-06"),  # 4 significant figures, see test_density_matches_table_i
)


def geometric_from_geopotential(h_m: float) -> float:
    """Z = r0 H / (r0 - H): the inverse of the book's equation 18."""
    return R0_M * h_m / (R0_M - h_m)


def geopotential_from_geometric(z_m: float) -> float:
    """H = r0 Z / (r0 + Z), the book's equation 18."""
    return R0_M * z_m / (R0_M + z_m)


def half_unit_in_last_digit(printed: str) -> float:
    """Half a unit in the last printed digit of a table entry, in the entry's units."""
    exponent = Decimal(printed).as_tuple().exponent
    assert isinstance(exponent, int)
    return 0.5 * 10.0**exponent


@pytest.mark.parametrize(("altitude_m", "printed"), PUBLISHED_TABLE_I_DENSITY)
def test_density_matches_table_i(altitude_m: float, printed: str) -> None:
    reference = float(printed)
    # The printed value is only known to +/- half a unit in its last digit. For the 5-digit
    # entries that is at most 0.00005/1.2250 = 4.1e-5 relative; for the 4-digit 86 km entry
    # 6.958E-06 it is 5e-10 kg/m^3 = 7.2e-5 relative. Both are below 1e-4, so 1e-4 can be met
    # by an exact model despite the rounding and is kept for every entry. Only an entry whose
    # rounding bound exceeded 1e-4 (e.g. 4 digits with mantissa below 5) would get its
    # half-unit as tolerance instead of failing on the table's rounding: hence the max().
    rounding_bound = half_unit_in_last_digit(printed) / reference
    tolerance = max(REL_TOL, rounding_bound)
    assert tolerance == REL_TOL  # true for every entry transcribed above
    for computed in (density(altitude_m), density_at(altitude_m)):
        relative_error = abs(computed - reference) / reference
        assert relative_error <= tolerance, (
            f"Z = {altitude_m} m: computed {computed:.6e}, Table I {printed}, "
            f"relative error {relative_error:.2e} > {tolerance:.1e}"
        )


def test_reference_is_not_the_geopotential_table() -> None:
    # Guard on the references themselves: at 11 km the geopotential page prints 3.6392E-01
    # (H = 11 km', Z = 11019 m), 2.4e-3 away from the geometric 3.6480E-01 used above, far
    # outside the tolerance. If the two tables were ever confused the reference test would
    # be testing the wrong altitude; this fails loudly instead.
    geometric = dict(PUBLISHED_TABLE_I_DENSITY)
    assert abs(float(geometric[11000.0]) / 3.6392e-01 - 1.0) > 10 * REL_TOL
    assert abs(float(geometric[71000.0]) / 6.4211e-05 - 1.0) > 10 * REL_TOL


@pytest.mark.parametrize("altitude_m", [86001.0, 86100.0, 90000.0, 100000.0, 1.0e6])
def test_density_is_zero_above_86_km(altitude_m: float) -> None:
    assert density(altitude_m) == 0.0
    assert density_at(altitude_m) == 0.0


def test_density_is_zero_above_86_km_vectorised() -> None:
    rho = density(np.array([85999.0, 86000.0, 86001.0, 120000.0]))
    assert rho[0] > 0.0 and rho[1] > 0.0  # 86 km itself is still inside the model
    assert np.all(rho[2:] == 0.0)


@pytest.mark.parametrize("base_geopotential_m", LAYER_BASES_GEOPOTENTIAL_M)
def test_density_is_continuous_across_layer_bases(base_geopotential_m: float) -> None:
    z_base = geometric_from_geopotential(base_geopotential_m)
    # 1e-7 m either side: the physical change of density over 2e-7 m is ~3e-11 relative
    # (scale height >= 6 km), far below the 1e-9 bound, while still well above the double
    # spacing at these altitudes (~1.5e-11 m), so the two points are distinct and lie in
    # different layers.
    delta = 1e-7
    below, above = z_base - delta, z_base + delta
    assert geopotential_from_geometric(below) < base_geopotential_m
    assert geopotential_from_geometric(above) > base_geopotential_m
    rho_below, rho_above = density_at(below), density_at(above)
    assert abs(rho_above - rho_below) / rho_below < 1e-9
    rho_v = density(np.array([below, above]))
    assert abs(rho_v[1] - rho_v[0]) / rho_v[0] < 1e-9


def test_density_decreases_monotonically_from_minus_1_to_86_km() -> None:
    # 10 cm grid plus the exact geometric altitudes of the layer bases.
    bases = [geometric_from_geopotential(h) for h in LAYER_BASES_GEOPOTENTIAL_M]
    grid = np.unique(np.concatenate([np.linspace(-1000.0, 86000.0, 870_001), bases]))
    rho = density(grid)
    assert np.all(np.isfinite(rho)) and np.all(rho > 0.0)
    assert np.all(np.diff(rho) < 0.0)


def test_vectorised_call_equals_scalar_calls() -> None:
    rng = np.random.default_rng(1976)
    bases = [geometric_from_geopotential(h) for h in LAYER_BASES_GEOPOTENTIAL_M]
    altitudes = np.concatenate(
        [
            rng.uniform(-1000.0, 90000.0, 197),
            bases,
            [z for z, _ in PUBLISHED_TABLE_I_DENSITY],
            [-1000.0, 86000.0, 86001.0],
        ]
    )
    vectorised = density(altitudes)
    assert isinstance(vectorised, np.ndarray) and vectorised.shape == altitudes.shape
    scalar = np.array([density_at(float(z)) for z in altitudes])
    np.testing.assert_array_equal(vectorised, scalar)
    # Shape is kept for n-d input, and a scalar gives a Python float.
    grid = altitudes[:210].reshape(3, 7, 10)
    np.testing.assert_array_equal(density(grid), scalar[:210].reshape(3, 7, 10))
    value = density(12345.6)
    assert isinstance(value, float) and value == density_at(12345.6)


def test_below_sea_level_continues_the_troposphere_formula() -> None:
    z = -1000.0
    h = geopotential_from_geometric(z)  # -1000.157... m'
    temperature = T0_K + TROPOSPHERE_LAPSE_K_PER_M * h
    rho0 = P0_PA * M0 / (R_STAR * T0_K)  # 1.2250 kg/m^3
    exponent = -(1.0 + G0 * M0 / (R_STAR * TROPOSPHERE_LAPSE_K_PER_M))
    expected = rho0 * (temperature / T0_K) ** exponent
    assert math.isclose(rho0, 1.2250, rel_tol=1e-5)
    assert density_at(z) == pytest.approx(expected, rel=1e-12)
    assert density(z) == pytest.approx(expected, rel=1e-12)
    # The check discriminates the altitude conversion: feeding Z = -1000 m straight in as if it
    # were H gives a density 1.5e-5 lower, 1e7 times the tolerance above.
    with_z_as_h = rho0 * ((T0_K + TROPOSPHERE_LAPSE_K_PER_M * z) / T0_K) ** exponent
    assert abs(with_z_as_h / expected - 1.0) > 1e-5
