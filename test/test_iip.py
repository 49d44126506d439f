"""IIP (Ahn & Roh) against integrating the vacuum trajectory to the ellipsoid ground."""
import math

from forrocket_ros.constants import GM
from forrocket_ros.core import frames as fr
from forrocket_ros.core import iip
from forrocket_ros.core import integrator as it
import pytest

D = math.pi / 180.0


def _launch_state(lat, lon, h0, speed, elev, az, t0):
    """ECI state of a vehicle at (lat, lon, h0) moving at speed [m/s], elevation/azimuth."""
    r_e = fr.llh_to_ecef(lat, lon, h0)
    v_ned = (speed * math.cos(elev) * math.cos(az), speed * math.cos(elev) * math.sin(az),
             -speed * math.sin(elev))
    v_e = fr.mat_t_vec(fr.dcm_ned_ecef(lat, lon), v_ned)
    return fr.ecef_to_eci(r_e, v_e, t0)


def _integrate_to_ground(r_i, v_i, t0, ground_height):
    """Vacuum central-gravity arc in ECI, landing event on the rotating ellipsoid."""
    def fun(t, y):
        r = math.sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2])
        k = -GM / (r * r * r)
        return [y[3], y[4], y[5], k * y[0], k * y[1], k * y[2]]

    def ground(t, y):
        return fr.ecef_to_llh(*fr.mat_vec(fr.dcm_ecef_eci(t), y[:3]))[2] - ground_height
    ground.terminal = True
    ground.direction = -1
    res = it.solve(fun, (t0, t0 + 5000.0), list(r_i) + list(v_i), rtol=1e-12, atol=1e-6,
                   events=[ground])
    assert res.status == 1
    te, ye = res.t_events[0][0], res.y_events[0][0]
    lat, lon, _ = fr.ecef_to_llh(*fr.mat_vec(fr.dcm_ecef_eci(te), ye[:3]))
    return lat, lon, te


# (lat, lon [rad], start height [m], speed [m/s], elevation, azimuth [rad], ground height
# [m], start time [s]); ranges from 0.3 km (near vertical) to 310 km
CASES = [
    (0.6, 2.4, 100.0, 300.0, 89 * D, 0.3, 0.0, 0.0),            # vertical-ish, 0.3 km
    (0.6, 2.4, 100.0, 1000.0, 45 * D, 0.0, 0.0, 0.0),           # 45 deg north, 103 km
    (0.6, 2.4, 100.0, 1500.0, 45 * D, math.pi, 0.0, 0.0),       # south, 234 km
    (0.0, 0.0, 0.0, 1200.0, 40 * D, math.pi / 2, 0.0, 0.0),     # equator east, 149 km
    (80 * D, -3.0, 500.0, 1700.0, 50 * D, 1.0, 0.0, 0.0),       # high latitude, 309 km
    (-35 * D, 3.1, 1000.0, 1400.0, 35 * D, -2.0, 200.0, 50.0),  # antimeridian, ground 200 m
    (45 * D, 0.5, 0.0, 1700.0, 40 * D, 0.0, 0.0, 0.0),          # worst case: 300 km north
    (90 * D, 0.0, 0.0, 1000.0, 90 * D, 0.0, 0.0, 0.0),          # pole, purely radial arc
    (20 * D, -100 * D, 3000.0, 600.0, -30 * D, 0.7, 0.0, 0.0),  # already descending
]


@pytest.mark.parametrize('lat,lon,h0,speed,elev,az,ground,t0', CASES)
def test_iip_matches_integrated_vacuum_trajectory(lat, lon, h0, speed, elev, az, ground, t0):
    # Tolerance 0.1 m and 1e-4 s. Derivation (module docstring): the sphere radius error
    # after k passes moves the impact by about R dphi0 (a f / (R tan|gamma|))^k; for the
    # worst case here (300 km north-south at 45 deg, 50 deg impact) that is ~1e3, ~4, ~0.02 m
    # after 1, 2, 3 passes. The integration (rtol 1e-12) and event location (1e-10 s) add
    # < 1 mm. Measured with 3 passes: at most 2 cm and 1.5e-5 s.
    r_i, v_i = _launch_state(lat, lon, h0, speed, elev, az, t0)
    ip = iip.impact_point(r_i, v_i, t0, ground)
    lat_ref, lon_ref, t_ref = _integrate_to_ground(r_i, v_i, t0, ground)
    north = (ip.lat - lat_ref) * 6.37e6
    east = math.remainder(ip.lon - lon_ref, 2 * math.pi) * 6.37e6 * math.cos(lat_ref)
    assert math.hypot(north, east) < 0.1
    assert abs(ip.t_impact - t_ref) < 1e-4
    assert abs(ip.time_of_flight - (t_ref - t0)) < 1e-4
    assert -math.pi < ip.lon <= math.pi


def test_one_pass_is_the_plain_sphere_and_misses_by_the_derived_amount():
    # single pass = Ahn & Roh on the sphere through the ground under the vehicle: for the
    # 300 km north shot at 45 deg the predicted miss is R dphi0 a f / (R tan gamma) ~ 1 km
    r_i, v_i = _launch_state(45 * D, 0.5, 0.0, 1700.0, 40 * D, 0.0, 0.0)
    lat_ref, _, _ = _integrate_to_ground(r_i, v_i, 0.0, 0.0)
    one = iip.impact_point(r_i, v_i, 0.0, 0.0, passes=1)
    two = iip.impact_point(r_i, v_i, 0.0, 0.0, passes=2)
    miss1 = abs(one.lat - lat_ref) * 6.37e6
    miss2 = abs(two.lat - lat_ref) * 6.37e6
    assert 300.0 < miss1 < 3000.0
    assert 0.5 < miss2 < 20.0


def test_earth_rotation_is_included():
    # the same inertial state at a later epoch lands OMEGA_E * dt further west in ECEF
    r_i, v_i = _launch_state(0.3, 0.2, 10.0, 800.0, 60 * D, 1.0, 0.0)
    a = iip.impact_point(r_i, v_i, 0.0)
    b = iip.impact_point(r_i, v_i, 1000.0)
    assert abs(math.remainder(a.lon - b.lon - 7.2921151467e-5 * 1000.0, 2 * math.pi)) < 1e-9
    assert abs(a.lat - b.lat) < 1e-12


@pytest.mark.parametrize('case', ['orbit', 'escape', 'below_ground'])
def test_no_impact_returns_none(case):
    r = fr.llh_to_ecef(0.0, 0.0, 200e3)
    rn = fr.norm(r)
    if case == 'orbit':
        v = (0.0, math.sqrt(GM / rn), 0.0)                 # circular orbit at 200 km
    elif case == 'escape':
        v = (0.0, 1.01 * math.sqrt(2 * GM / rn), 0.0)
    else:
        r = fr.llh_to_ecef(0.0, 0.0, -10.0)
        v = (0.0, 500.0, 0.0)
    assert iip.impact_point(r, v, 0.0) is None


def test_non_finite_state_raises():
    with pytest.raises(ValueError, match='non-finite'):
        iip.impact_point((math.nan, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
