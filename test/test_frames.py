"""Frames: geodesy round trips, DCM conventions, quaternion consistency (eq. 40 / 42)."""
import math

from forrocket_ros.constants import A, B, OMEGA_E
from forrocket_ros.core import frames as fr
import pytest

D = math.pi / 180.0


def _mat_close(a, b, tol):
    return max(abs(x - y) for ra, rb in zip(a, b) for x, y in zip(ra, rb)) < tol


# (lat [rad], lon [rad], h [m]) incl. poles, equator, antimeridian, negative and high heights
LLH_CASES = [
    (0.0, 0.0, 0.0), (90 * D, 0.0, 0.0), (-90 * D, 0.0, -500.0), (0.0, 180 * D, 100.0),
    (0.0, -179.999999 * D, 0.0), (45 * D, 10 * D, -5000.0), (-33.5 * D, 151 * D, 2e5),
    (89.9999999 * D, 20 * D, 1e3), (1e-12, 1e-12, 3.6e7), (35 * D, 139 * D, -10000.0),
    (-0.3 * D, 90 * D, 8e5), (60 * D, -120 * D, 1e-3),
]


@pytest.mark.parametrize('lat,lon,h', LLH_CASES)
def test_llh_round_trip(lat, lon, h):
    # Vermeille's closed form is exact to rounding: 1e-9 m in height (doubles at 6.4e6 m
    # resolve ~1e-9 m) and 1e-14 rad (6e-8 m) in latitude.
    x, y, z = fr.llh_to_ecef(lat, lon, h)
    lat2, lon2, h2 = fr.ecef_to_llh(x, y, z)
    assert abs(lat2 - lat) < 1e-14
    assert abs(h2 - h) < 1e-8
    if abs(lat) < 89.99 * D:
        assert abs(math.remainder(lon2 - lon, 2 * math.pi)) < 1e-14


@pytest.mark.parametrize('xyz,expected', [
    ((0.0, 0.0, B + 10.0), (math.pi / 2, 0.0, 10.0)),          # north pole, exact
    ((0.0, 0.0, -B), (-math.pi / 2, 0.0, 0.0)),                # south pole on the ellipsoid
    ((A - 3.0, 0.0, 0.0), (0.0, 0.0, -3.0)),                   # equator, below the surface
    ((0.0, -A, 0.0), (0.0, -math.pi / 2, 0.0)),
])
def test_ecef_to_llh_special_points(xyz, expected):
    # the exact analytic answers; 1e-9 m / 1e-15 rad covers rounding only
    lat, lon, h = fr.ecef_to_llh(*xyz)
    assert abs(lat - expected[0]) < 1e-15
    assert abs(lon - expected[1]) < 1e-15
    assert abs(h - expected[2]) < 1e-9


def test_ecef_to_llh_near_centre_falls_back():
    # inside the evolute (tens of km from the centre) the iterative fallback still returns
    # a consistent point: llh_to_ecef of the result reproduces the input to 1e-6 m
    for p in [(1000.0, 2000.0, 3000.0), (10.0, 0.0, 20000.0), (30000.0, 0.0, 100.0)]:
        back = fr.llh_to_ecef(*fr.ecef_to_llh(*p))
        assert max(abs(a - b) for a, b in zip(back, p)) < 1e-6


@pytest.mark.parametrize('lat,lon', [(0.0, 0.0), (35 * D, 139 * D), (-60 * D, -45 * D),
                                     (90 * D, 0.0)])
def test_dcm_ned_ecef_axes(lat, lon):
    # N, E, D unit vectors: D is minus the ellipsoid normal (numerical derivative of h),
    # N points toward increasing latitude; orthonormal to 1e-15
    c = fr.dcm_ned_ecef(lat, lon)
    assert _mat_close(fr.mat_mul(c, fr.transpose(c)), ((1, 0, 0), (0, 1, 0), (0, 0, 1)), 1e-15)
    p0 = fr.llh_to_ecef(lat, lon, 0.0)
    p1 = fr.llh_to_ecef(lat, lon, 1.0)
    up = tuple(b - a for a, b in zip(p0, p1))
    assert all(abs(d + u) < 1e-9 for d, u in zip(c[2], up))
    pn = fr.llh_to_ecef(lat - 1e-7, lon, 0.0)
    north = tuple(a - b for a, b in zip(p0, pn))
    north = tuple(v / fr.norm(north) for v in north)
    assert fr.dot(north, c[0]) > 1.0 - 1e-9


def test_dcm_ecef_eci_rotation():
    # after a quarter sidereal turn, the ECI X axis appears along ECEF -Y
    t = (math.pi / 2) / OMEGA_E
    assert _mat_close(fr.dcm_ecef_eci(0.0), ((1, 0, 0), (0, 1, 0), (0, 0, 1)), 0.0 + 1e-300)
    x_in_e = fr.mat_vec(fr.dcm_ecef_eci(t), (1.0, 0.0, 0.0))
    assert all(abs(a - b) < 1e-12 for a, b in zip(x_in_e, (0.0, -1.0, 0.0)))
    assert _mat_close(fr.dcm_eci_ecef(t), fr.transpose(fr.dcm_ecef_eci(t)), 1e-16)


def test_eci_ecef_state_round_trip_and_pad_velocity():
    # a point at rest on the pad has inertial speed omega * rho (465.1 m/s at the equator)
    r_e = fr.llh_to_ecef(0.0, 0.0, 0.0)
    r_i, v_i = fr.ecef_to_eci(r_e, (0.0, 0.0, 0.0), 0.0)
    assert abs(fr.norm(v_i) - OMEGA_E * A) < 1e-9
    for t in (0.0, 123.4, 86164.0):
        r_i, v_i = fr.ecef_to_eci(r_e, (10.0, -20.0, 30.0), t)
        r2, v2 = fr.eci_to_ecef(r_i, v_i, t)
        assert max(abs(a - b) for a, b in zip(r2 + v2, r_e + (10.0, -20.0, 30.0))) < 1e-8


@pytest.mark.parametrize('conv,v,expected', [
    (fr.ned_to_enu, (1.0, 2.0, 3.0), (2.0, 1.0, -3.0)),
    (fr.enu_to_ned, (2.0, 1.0, -3.0), (1.0, 2.0, 3.0)),
    (fr.frd_to_flu, (1.0, 2.0, 3.0), (1.0, -2.0, -3.0)),
    (fr.flu_to_frd, (1.0, -2.0, -3.0), (1.0, 2.0, 3.0)),
])
def test_axis_swaps(conv, v, expected):
    # model.md: FRD->FLU is (x, -y, -z), NED->ENU is (y, x, -z); exact
    assert conv(v) == expected


EULER_CASES = [(0.0, 0.0, 0.0), (30 * D, 80 * D, 0.0), (-170 * D, 45 * D, 20 * D),
               (100 * D, -30 * D, -120 * D), (5 * D, 89.0 * D, 175 * D)]


@pytest.mark.parametrize('psi,theta,phi', EULER_CASES)
def test_euler_round_trip_and_document_eq38(psi, theta, phi):
    c = fr.euler321_to_dcm(psi, theta, phi)
    # body X (nose) in NED: azimuth psi from north, elevation theta above the horizon
    nose = fr.mat_t_vec(c, (1.0, 0.0, 0.0))
    assert abs(-nose[2] - math.sin(theta)) < 1e-15
    if abs(theta) < 89 * D:
        assert abs(math.atan2(nose[1], nose[0]) - psi) < 1e-12
    back = fr.dcm_to_euler321(c)
    assert all(abs(a - b) < 1e-9 for a, b in zip(back, (psi, theta, phi)))


def test_euler_gimbal_lock_reports_consistent_matrix():
    c = fr.euler321_to_dcm(0.4, math.pi / 2, 0.1)
    assert _mat_close(fr.euler321_to_dcm(*fr.dcm_to_euler321(c)), c, 1e-12)


@pytest.mark.parametrize('psi,theta,phi', EULER_CASES + [(180 * D, 0.0, 0.0),
                                                         (0.0, 0.0, 180 * D)])
def test_quat_dcm_round_trip(psi, theta, phi):
    # Shepperd's method is accurate for every rotation including 180 deg: 1e-15
    c = fr.euler321_to_dcm(psi, theta, phi)
    q = fr.dcm_to_quat(c)
    assert abs(sum(v * v for v in q) - 1.0) < 1e-15
    assert _mat_close(fr.quat_to_dcm(q), c, 2e-15)


def test_quat_axis_angle_is_frame_rotation():
    # q = (e sin(a/2), cos(a/2)) about NED Z by psi gives C^BN of a pure yaw psi (eq. 38)
    psi = 0.7
    q = fr.quat_from_axis_angle((0.0, 0.0, 1.0), psi)
    assert _mat_close(fr.quat_to_dcm(q), fr.euler321_to_dcm(psi, 0.0, 0.0), 1e-15)
    # eq. (40) element by element for a general quaternion
    q0, q1, q2, q3 = fr.quat_normalize((0.1, -0.5, 0.3, 0.8))
    c = fr.quat_to_dcm((q0, q1, q2, q3))
    assert abs(c[0][1] - 2 * (q0 * q1 + q2 * q3)) < 1e-15
    assert abs(c[1][2] - 2 * (q1 * q2 + q0 * q3)) < 1e-15
    assert abs(c[2][0] - 2 * (q0 * q2 + q1 * q3)) < 1e-15


def test_quat_mul_composes_like_dcms():
    a = fr.dcm_to_quat(fr.euler321_to_dcm(0.3, -0.2, 1.0))
    b = fr.dcm_to_quat(fr.euler321_to_dcm(-2.0, 0.9, 0.4))
    ab = fr.quat_mul(a, b)
    assert _mat_close(fr.quat_to_dcm(ab),
                      fr.mat_mul(fr.quat_to_dcm(a), fr.quat_to_dcm(b)), 1e-15)
    ident = fr.quat_mul(a, fr.quat_conj(a))
    assert all(abs(x - y) < 1e-15 for x, y in zip(ident, (0.0, 0.0, 0.0, 1.0)))


def test_quat_normalize_rejects_zero():
    with pytest.raises(ValueError, match='norm'):
        fr.quat_normalize((0.0, 0.0, 0.0, 0.0))


@pytest.mark.parametrize('omega', [(0.0, 0.0, 1.0), (0.3, -0.2, 0.5), (5.0, 0.0, 0.0)])
def test_quat_rate_integrates_to_closed_form(omega):
    # Integrating dq/dt = 1/2 Omega(omega) q (eq. 42) for a constant body rate must give
    # C(t) = R(axis, |omega| t) C(0) with R the frame rotation about the body axis (the
    # body turns by |omega| t about omega). RK4 with 2000 steps over 2 s: error ~(h w)^4
    # ~1e-12; tolerance 1e-9.
    q = fr.dcm_to_quat(fr.euler321_to_dcm(0.5, 0.3, -0.2))
    c0 = fr.quat_to_dcm(q)
    t_end, n = 2.0, 2000
    h = t_end / n
    for _ in range(n):
        k1 = fr.quat_rate(q, omega)
        k2 = fr.quat_rate(tuple(a + 0.5 * h * b for a, b in zip(q, k1)), omega)
        k3 = fr.quat_rate(tuple(a + 0.5 * h * b for a, b in zip(q, k2)), omega)
        k4 = fr.quat_rate(tuple(a + h * b for a, b in zip(q, k3)), omega)
        q = tuple(a + h / 6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(q, k1, k2, k3, k4))
    w = fr.norm(omega)
    rot = fr.quat_to_dcm(fr.quat_from_axis_angle(omega, w * t_end))
    assert _mat_close(fr.quat_to_dcm(q), fr.mat_mul(rot, c0), 1e-9)
    # and the DCM rate: dC/dt = -[omega x] C at t = 0, by a central difference (truncation
    # ~eps^2 |omega|^3 = 1e-12, rounding ~1e-16 / eps = 1e-10; tolerance 1e-8)
    q0 = fr.dcm_to_quat(c0)
    dq = fr.quat_rate(q0, omega)
    eps = 1e-6
    c_p = fr.quat_to_dcm(tuple(a + eps * b for a, b in zip(q0, dq)))
    c_m = fr.quat_to_dcm(tuple(a - eps * b for a, b in zip(q0, dq)))
    dc = [[(x - y) / (2 * eps) for x, y in zip(r1, r0)] for r1, r0 in zip(c_p, c_m)]
    p, qq, r = omega
    wx = ((0.0, -r, qq), (r, 0.0, -p), (-qq, p, 0.0))
    expected = fr.mat_mul(wx, c0)
    assert max(abs(a + b) for ra, rb in zip(dc, expected) for a, b in zip(ra, rb)) < 1e-8


def test_small_linear_algebra():
    a, b = (1.0, 2.0, 3.0), (-4.0, 0.5, 2.0)
    assert fr.cross(a, b) == (2.5, -14.0, 8.5)
    assert fr.dot(a, b) == 3.0
    assert fr.norm((3.0, 4.0, 12.0)) == 13.0
    m = ((1.0, 2.0, 3.0), (4.0, 5.0, 6.0), (7.0, 8.0, 10.0))
    assert fr.mat_vec(m, a) == (14.0, 32.0, 53.0)
    assert fr.mat_t_vec(m, a) == fr.mat_vec(fr.transpose(m), a)
    assert fr.mat_mul(m, ((1, 0, 0), (0, 1, 0), (0, 0, 1))) == m


def test_ecef_to_enu_local_offsets():
    # 100 m up and 1 m east of the origin; geodetic offsets small, so 1e-6 m
    lat, lon = 35 * D, 139 * D
    o = fr.llh_to_ecef(lat, lon, 10.0)
    up = fr.ecef_to_enu(fr.llh_to_ecef(lat, lon, 110.0), lat, lon, o)
    assert all(abs(a - b) < 1e-6 for a, b in zip(up, (0.0, 0.0, 100.0)))
    east = fr.ecef_vector_to_enu(fr.mat_t_vec(fr.dcm_ned_ecef(lat, lon), (0.0, 1.0, 0.0)),
                                 lat, lon)
    assert all(abs(a - b) < 1e-15 for a, b in zip(east, (1.0, 0.0, 0.0)))
