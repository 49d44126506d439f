"""US Standard Atmosphere 1976: the standard's tables, the ambiance oracle, continuations."""
import math

from ambiance import Atmosphere as AmbianceAtmosphere
from forrocket_ros.core.atmosphere import (geometric_height, geopotential_height,
                                           pressure_altitude, PRESSURE_ALTITUDE_MAX, us1976)
import pytest

# U.S. Standard Atmosphere 1976 (NOAA-S/T 76-1562), layer boundaries: geopotential height
# H [m'], kinetic temperature T [K], pressure p [Pa], density rho [kg/m^3] as tabulated
# (table 4 / table I; 84.852 km' is Z = 86 km where T = 186.87 K kinetic, 186.946 K molecular).
STANDARD_TABLE = [
    # H [m'],  T [K],   p [Pa],       rho [kg/m^3]
    (0.0, 288.15, 101325.0, 1.2250),
    (11000.0, 216.65, 22632.06, 0.36392),
    (20000.0, 216.65, 5474.889, 0.088035),
    (32000.0, 228.65, 868.0187, 0.013225),
    (47000.0, 270.65, 110.9063, 0.0014275),
    (51000.0, 270.65, 66.93887, 8.6160e-4),
    (71000.0, 214.65, 3.956420, 6.4211e-5),
    (84852.0, 186.87, 0.3733836, 6.958e-6),
]
# Tolerances: T to 0.005 K (table rounding to 0.01 K), p to 1e-6 relative (the table gives
# 7 significant figures), rho to 5e-5 relative (5 significant figures).


@pytest.mark.parametrize('h_geo,t,p,rho', STANDARD_TABLE)
def test_layer_boundaries_match_the_standard(h_geo, t, p, rho):
    a = us1976(geometric_height(h_geo))
    assert abs(a.temperature - t) < 0.005
    assert abs(a.pressure / p - 1.0) < 1e-6
    assert abs(a.density / rho - 1.0) < 5e-5


# Geometric heights from the standard's table I (Z [m]: T [K], p [Pa], rho [kg/m^3], a [m/s]):
# includes below sea level; 4-5 significant figures -> relative 1e-4 (T, a) and 2e-4 (p, rho)
TABLE_I = [
    (-5000.0, 320.68, 1.7776e5, 1.9311, 358.99),
    (-1000.0, 294.65, 1.1393e5, 1.3470, 344.11),
    (1000.0, 281.65, 8.9876e4, 1.1117, 336.43),
    (5000.0, 255.68, 5.4048e4, 7.3643e-1, 320.55),
    (10000.0, 223.25, 2.6500e4, 4.1351e-1, 299.53),
    (25000.0, 221.55, 2.5492e3, 4.0084e-2, 298.39),
    (50000.0, 270.65, 7.9779e1, 1.0269e-3, 329.80),
    (80000.0, 198.64, 1.0524, 1.8458e-5, 282.54),
    (86000.0, 186.87, 3.7338e-1, 6.958e-6, 274.10),
]


@pytest.mark.parametrize('z,t,p,rho,sound', TABLE_I)
def test_geometric_heights_match_table_i(z, t, p, rho, sound):
    a = us1976(z)
    assert abs(a.temperature / t - 1.0) < 1e-4
    assert abs(a.pressure / p - 1.0) < 2e-4
    assert abs(a.density / rho - 1.0) < 2e-4
    assert abs(a.sound_speed / sound - 1.0) < 1e-4


AMBIANCE_HEIGHTS = [-5000.0 + 1713.0 * i for i in range(50)]   # -5 km .. 78.9 km geometric


@pytest.mark.parametrize('z', AMBIANCE_HEIGHTS)
def test_against_ambiance(z):
    # ambiance implements ICAO 1993 (-5 to 81 km): the same layers, g0 and r0 as 1976
    # below 80 km geopotential, so temperature agrees to rounding (1e-12). It uses the
    # specific gas constant R = 287.05287 J/(kg K) where 1976 has R*/M0 = 287.05307
    # (7e-7 relative): sound speed differs by half that (tolerance 1e-6), density by 7e-7
    # at the ground, and the hydrostatic exponent g0/(R L) by 7e-7, i.e. pressure by
    # 7e-7 ln(p0/p) <= 9e-6 at 79 km (tolerance 1.5e-5 for p and rho).
    ref = AmbianceAtmosphere(z)
    a = us1976(z)
    assert abs(a.temperature / float(ref.temperature[0]) - 1.0) < 1e-12
    assert abs(a.pressure / float(ref.pressure[0]) - 1.0) < 1.5e-5
    assert abs(a.density / float(ref.density[0]) - 1.0) < 1.5e-5
    assert abs(a.sound_speed / float(ref.speed_of_sound[0]) - 1.0) < 1e-6


def test_above_86km_continuation_is_smooth_positive_monotonic():
    zs = [86000.0 + 250.0 * i for i in range(2000)] + [1e6, 1e7, 1e9, 1e15]
    atm = [us1976(z) for z in zs]
    for prev, cur in zip(atm, atm[1:]):
        assert cur.pressure <= prev.pressure
        assert cur.density <= prev.density
    for a in atm:
        assert all(math.isfinite(v) and v >= 0.0 for v in a)
        assert a.temperature > 0.0 and a.sound_speed > 0.0
    # continuity of value and slope at 86 km (dp/dz one-sided, relative 1e-4 for the
    # finite-difference step of 1 m)
    lo, mid, hi = us1976(85999.0), us1976(86000.0), us1976(86001.0)
    assert abs((mid.pressure - lo.pressure) / (hi.pressure - mid.pressure) - 1.0) < 1e-3
    assert abs(lo.temperature - mid.temperature) < 0.01
    # against the standard's tabulated density at 90 and 100 km (the documented 0.1 % / 4 %)
    assert abs(us1976(90000.0).density / 3.416e-6 - 1.0) < 2e-3
    assert abs(us1976(100000.0).density / 5.604e-7 - 1.0) < 0.04


def test_below_minus_5km_continues_and_bad_heights_raise():
    assert us1976(-20000.0).pressure > us1976(-5000.0).pressure
    for bad in (math.nan, math.inf, -math.inf, -2e6):
        with pytest.raises(ValueError, match='height'):
            us1976(bad)


@pytest.mark.parametrize('z', [-5000.0, -10.0, 0.0, 3000.0, 11019.0, 15000.0, 20063.1,
                               32161.9, 40000.0, 47350.0, 51413.0, 60000.0, 71802.0,
                               80000.0, 85999.0, 86000.0, 120000.0, 500000.0])
def test_pressure_altitude_inverts(z):
    # exact algebraic inverse: 1e-6 m (conditioning of log/pow at these pressures)
    assert abs(pressure_altitude(us1976(z).pressure) - z) < 1e-6


def test_pressure_altitude_limits():
    assert pressure_altitude(0.0) == PRESSURE_ALTITUDE_MAX
    assert pressure_altitude(-3.0) == PRESSURE_ALTITUDE_MAX
    with pytest.raises(ValueError, match='pressure'):
        pressure_altitude(math.nan)


def test_geopotential_conversion():
    # H = r0 Z / (r0 + Z): 11 km' is 11.019 km geometric (standard table 4), to 1 m
    assert abs(geometric_height(11000.0) - 11019.1) < 1.0
    assert abs(geopotential_height(geometric_height(47000.0)) - 47000.0) < 1e-9
