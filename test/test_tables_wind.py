"""Tables (interpolation, outside rules, validation errors) and wind models."""
import math

from forrocket_ros.core.tables import Table1D
from forrocket_ros.core.wind import NoWind, PowerLawWind, WindTable
from forrocket_ros.errors import ConfigError
import numpy as np
import pytest

XS = [0.0, 0.5, 1.2, 2.0, 3.5]
YS = [4.9, 0.6, 0.55, 0.8, 0.3]


@pytest.mark.parametrize('x', [-1.0, 0.0, 0.1, 0.5, 0.77, 1.2, 1.999, 2.0, 3.0, 3.5, 9.0])
def test_hold_matches_numpy_interp(x):
    # numpy.interp is linear with held ends: the same definition, so rounding only (1e-15)
    t = Table1D(XS, YS, 'hold')
    assert abs(t(x) - float(np.interp(x, XS, YS))) < 1e-15


@pytest.mark.parametrize('x,expected', [(-0.1, 0.0), (0.0, 4.9), (3.5, 0.3), (3.6, 0.0),
                                        (1.6, 0.675)])
def test_zero_outside(x, expected):
    # thrust tables: zero outside, the end points themselves belong to the table
    assert abs(Table1D(XS, YS, 'zero')(x) - expected) < 1e-15


def test_integral_trapezoid_exact():
    # the integral of a piecewise-linear function is exact by the trapezoid rule (1e-12)
    t = Table1D([0.0, 1.0, 3.0], [0.0, 10.0, 10.0], 'zero')
    assert abs(t.integral(0.0, 3.0) - 25.0) < 1e-12
    assert abs(t.integral(-5.0, 10.0) - 25.0) < 1e-12
    assert abs(t.integral(0.5, 2.0) - (0.5 * (5 + 10) * 0.5 + 10.0)) < 1e-12
    h = Table1D([0.0, 1.0], [2.0, 4.0], 'hold')
    assert abs(h.integral(-1.0, 2.0) - (2.0 + 3.0 + 4.0)) < 1e-12


@pytest.mark.parametrize('xs,ys,key_part,reason', [
    ([0.0, 1.0, 1.0], [1, 2, 3], 'thrust.x[2]', 'strictly increasing'),
    ([0.0, 2.0, 1.0], [1, 2, 3], 'thrust.x[2]', 'strictly increasing'),
    ([0.0, 1.0], [1.0], 'thrust', 'length mismatch'),
    ([0.0], [1.0], 'thrust', 'at least 2'),
    ([0.0, math.nan], [1.0, 2.0], 'thrust.x[1]', 'finite'),
    ([0.0, 1.0], [1.0, math.inf], 'thrust.y[1]', 'finite'),
    ([0.0, 'a'], [1.0, 2.0], 'thrust.x', 'numbers'),
])
def test_bad_tables_name_source_key_value(xs, ys, key_part, reason):
    with pytest.raises(ConfigError, match=reason) as info:
        Table1D.checked(xs, ys, 'zero', 'sample_thrust.csv', 'thrust')
    err = info.value
    assert err.source == 'sample_thrust.csv'
    assert err.key == key_part
    assert 'sample_thrust.csv' in str(err)


def test_bad_outside_mode():
    with pytest.raises(ConfigError, match='outside'):
        Table1D([0, 1], [0, 1], outside='extrapolate')


def test_nan_lookup_raises():
    with pytest.raises(ValueError, match='cannot look up'):
        Table1D(XS, YS)(math.nan)


def test_no_wind():
    assert NoWind().ned(1000.0) == (0.0, 0.0, 0.0)


def test_wind_table_east_north_to_ned():
    # ForRocket's wind CSV: height, u = east, v = north (toward); linear, held ends
    w = WindTable([0.0, 1000.0, 2000.0], [1.0, 3.0, -2.0], [4.0, 0.0, 0.0])
    assert w.ned(500.0) == (2.0, 2.0, 0.0)
    assert w.ned(-10.0) == (4.0, 1.0, 0.0)
    assert w.ned(5000.0) == (0.0, -2.0, 0.0)


def test_wind_table_validation_names_column():
    with pytest.raises(ConfigError) as info:
        WindTable([0.0, 10.0, 5.0], [1, 2, 3], [1, 2, 3], source='wind.csv')
    assert info.value.key == 'wind.table.east.x[2]'
    assert info.value.source == 'wind.csv'


@pytest.mark.parametrize('direction_deg,expected_unit', [
    (0.0, (-1.0, 0.0)),     # wind from the north blows toward the south
    (90.0, (0.0, -1.0)),    # from the east blows toward the west
    (225.0, (math.sqrt(0.5), math.sqrt(0.5))),   # from the south-west toward the north-east
])
def test_power_law_direction_and_profile(direction_deg, expected_unit):
    # V = Vref (h_agl / href)^(1/n): at 10 x href with n = 6, V = Vref 10^(1/6) (1e-12)
    w = PowerLawWind(4.0, 5.0, 6.0, direction_from_deg=direction_deg, ground_height=100.0)
    v = w.ned(150.0)
    speed = 4.0 * 10.0 ** (1.0 / 6.0)
    assert abs(v[0] - speed * expected_unit[0]) < 1e-12
    assert abs(v[1] - speed * expected_unit[1]) < 1e-12
    assert v[2] == 0.0
    assert max(abs(c) for c in w.ned(100.0)) == 0.0
    assert max(abs(c) for c in w.ned(50.0)) == 0.0
    radians = PowerLawWind(4.0, 5.0, 6.0, math.radians(direction_deg), 100.0)
    assert all(abs(a - b) < 1e-12 for a, b in zip(radians.ned(150.0), v))


@pytest.mark.parametrize('kwargs,key', [
    ({'speed_ref': -1.0, 'height_ref': 5.0, 'exponent_n': 6.0, 'direction_from': 0.0},
     'wind.power_law.speed_ref'),
    ({'speed_ref': 1.0, 'height_ref': 0.0, 'exponent_n': 6.0, 'direction_from': 0.0},
     'wind.power_law.height_ref'),
    ({'speed_ref': 1.0, 'height_ref': 5.0, 'exponent_n': math.nan, 'direction_from': 0.0},
     'wind.power_law.exponent_n'),
    ({'speed_ref': 1.0, 'height_ref': 5.0, 'exponent_n': 6.0}, 'wind.power_law.direction_from'),
    ({'speed_ref': 1.0, 'height_ref': 5.0, 'exponent_n': 6.0, 'direction_from': 0.0,
      'direction_from_deg': 0.0}, 'wind.power_law.direction_from'),
])
def test_power_law_validation(kwargs, key):
    with pytest.raises(ConfigError) as info:
        PowerLawWind(source='cfg.yaml', **kwargs)
    assert info.value.key == key
    assert info.value.source == 'cfg.yaml'
