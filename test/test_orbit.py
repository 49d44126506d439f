"""Gravity-only orbits with the integrator (invariants) and frames against pymap3d."""
import math

from forrocket_ros.constants import A, GM
from forrocket_ros.core import frames as fr
from forrocket_ros.core import integrator as it
import pymap3d
import pytest

D = math.pi / 180.0


def central_gravity(t, y):
    r = math.sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2])
    k = -GM / (r * r * r)
    return [y[3], y[4], y[5], k * y[0], k * y[1], k * y[2]]


def _invariants(y):
    r, v = y[:3], y[3:]
    energy = 0.5 * fr.dot(v, v) - GM / fr.norm(r)
    return energy, fr.cross(r, v)


@pytest.mark.parametrize('altitude,ecc,revs,rtol,bound', [
    (400e3, 0.0, 5, 1e-10, 1e-8),
    (300e3, 0.3, 4, 1e-10, 1e-8),
    (500e3, 0.1, 3, 1e-7, 1e-5),
])
def test_orbit_conserves_energy_and_angular_momentum(altitude, ecc, revs, rtol, bound):
    # An explicit RK method does not conserve the invariants exactly; the drift per step is
    # bounded by the local error (~ rtol relative) and accumulates over the steps, so over a
    # few revolutions (a few hundred steps) we require relative drift < 100 rtol.
    rp = A + altitude
    a = rp / (1.0 - ecc)
    vp = math.sqrt(GM * (1.0 + ecc) / rp)
    incl = 51.6 * D
    y0 = [rp, 0.0, 0.0, 0.0, vp * math.cos(incl), vp * math.sin(incl)]
    period = 2 * math.pi * math.sqrt(a ** 3 / GM)
    e0, h0 = _invariants(y0)
    res = it.solve(central_gravity, (0.0, revs * period), y0, rtol=rtol, atol=rtol * 1e-3 * rp)
    worst_e = worst_h = 0.0
    for y in res.y:
        e, h = _invariants(y)
        worst_e = max(worst_e, abs(e / e0 - 1.0))
        worst_h = max(worst_h, fr.norm([p - q for p, q in zip(h, h0)]) / fr.norm(h0))
    assert worst_e < bound
    assert worst_h < bound
    # and after whole revolutions the vehicle is back at perigee (position error
    # < 1e4 rtol times the orbit radius: phase error grows linearly with time)
    end = res.y[-1]
    assert fr.norm([p - q for p, q in zip(end[:3], y0[:3])]) < 1e4 * rtol * rp


# geodetic points [deg, deg, m]: poles, equator, antimeridian, high and negative heights
PYMAP_POINTS = [
    (0.0, 0.0, 0.0), (90.0, 0.0, 0.0), (-90.0, 45.0, 1000.0), (0.0, 180.0, 10.0),
    (0.0, -180.0, 10.0), (12.3, 179.9999, -50.0), (-45.0, -179.99, 35786e3),
    (35.7, 139.7, -4000.0), (89.9999, -12.0, 8e5), (-0.0001, 90.0, 1e6), (60.0, 25.0, 0.5),
]


@pytest.mark.parametrize('lat,lon,h', PYMAP_POINTS)
def test_llh_ecef_against_pymap3d(lat, lon, h):
    # pymap3d's geodetic2ecef is the same closed form: 1e-6 m. Its ecef2geodetic is an
    # independent algorithm: latitudes agree to 1e-12 rad (6e-6 m at the surface) and
    # heights to 1e-6 m. Above 200 km pymap3d's inverse loses accuracy (measured: its own
    # round trip is off by 5e-8 deg at 1000 km and 8e-5 deg at 35786 km), so there the
    # reference is the exact input of pymap3d's (accurate) forward conversion.
    ours = fr.llh_to_ecef(lat * D, lon * D, h)
    ref = pymap3d.geodetic2ecef(lat, lon, h)
    assert max(abs(a - float(b)) for a, b in zip(ours, ref)) < 1e-6
    lat2, lon2, h2 = fr.ecef_to_llh(*ours)
    if h <= 2e5:
        rlat, rlon, rh = (float(v) for v in pymap3d.ecef2geodetic(*ours, deg=False))
    else:
        rlat, rlon, rh = lat * D, lon * D, h
    assert abs(lat2 - rlat) < 1e-12
    assert abs(h2 - rh) < 1e-6
    if abs(lat) < 89.99:
        assert abs(math.remainder(lon2 - rlon, 2 * math.pi)) < 1e-12


@pytest.mark.parametrize('lat0,lon0,h0,offset', [
    (35.0, 139.0, 10.0, (1000.0, -2000.0, 300.0)),
    (0.0, 180.0, 0.0, (5e4, 5e4, 1e4)),
    (-89.9, 0.0, 0.0, (10.0, 20.0, -5.0)),
    (45.0, -179.999, 100.0, (-3e5, 2e5, 1e5)),
])
def test_ecef_to_enu_against_pymap3d(lat0, lon0, h0, offset):
    # a rotation of a difference vector: both exact, 1e-6 m
    origin = fr.llh_to_ecef(lat0 * D, lon0 * D, h0)
    p = tuple(o + d for o, d in zip(origin, offset))
    ours = fr.ecef_to_enu(p, lat0 * D, lon0 * D, origin)
    ref = pymap3d.ecef2enu(*p, lat0, lon0, h0)
    assert max(abs(a - float(b)) for a, b in zip(ours, ref)) < 1e-6
