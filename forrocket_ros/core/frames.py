"""
Frames, direction-cosine matrices and quaternions (pure Python, tuples of floats).

Conventions (``shared/docs/model.md``):

- ``C^KJ`` takes a vector expressed in frame J to frame K, ``v^K = C^KJ v^J``; the function
  ``dcm_k_j`` returns ``C^KJ`` (so ``dcm_ned_ecef`` is ``C^NE``, ``dcm_ecef_eci`` is ``C^EI``).
- Matrices are row-major tuples of three row tuples (``state.Mat3``); vectors are 3-tuples.
- ECI coincides with ECEF at t = 0 and ECEF rotates about Z at ``OMEGA_E`` [rad/s].
- Quaternions are scalar-last ``q = (q0, q1, q2, q3)``, ``q3`` the scalar part, and the
  quaternion of a frame rotation J->K gives ``C^KJ`` by equation (40) of the ForRocket
  document: ``C = (q3^2 - |qv|^2) I + 2 qv qv^T - 2 q3 [qv x]``. For a frame rotated by an
  angle ``a`` about the unit axis ``e``, ``q = (e sin(a/2), cos(a/2))``.
- Kinematics (document eq. 42): ``dq/dt = 1/2 Omega(omega) q`` with ``omega`` the rate of
  frame K relative to frame J expressed in K (body rates for the ECI->body quaternion).
- Angles in radians, lengths in metres, times in seconds.
"""
import math

from forrocket_ros.constants import A, E2, OMEGA_E

# ------------------------------------------------------------------ small linear algebra


def dot(a, b):
    """Return the dot product a . b of two 3-vectors (units: product of the inputs)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a, b):
    """Return the cross product a x b of two 3-vectors as a tuple."""
    return (a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0])


def norm(a):
    """Return the Euclidean length |a| of a 3-vector (same unit as a)."""
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def mat_vec(m, v):
    """Return the product M v of a 3x3 row-major matrix and a 3-vector."""
    r0, r1, r2 = m
    return (r0[0] * v[0] + r0[1] * v[1] + r0[2] * v[2],
            r1[0] * v[0] + r1[1] * v[1] + r1[2] * v[2],
            r2[0] * v[0] + r2[1] * v[1] + r2[2] * v[2])


def mat_t_vec(m, v):
    """Return M^T v (the transpose of a 3x3 matrix times a 3-vector), e.g. C^IB v^B from C^BI."""
    r0, r1, r2 = m
    return (r0[0] * v[0] + r1[0] * v[1] + r2[0] * v[2],
            r0[1] * v[0] + r1[1] * v[1] + r2[1] * v[2],
            r0[2] * v[0] + r1[2] * v[1] + r2[2] * v[2])


def transpose(m):
    """Return the transpose of a 3x3 row-major matrix (C^JK from C^KJ)."""
    return ((m[0][0], m[1][0], m[2][0]),
            (m[0][1], m[1][1], m[2][1]),
            (m[0][2], m[1][2], m[2][2]))


def mat_mul(a, b):
    """Return the matrix product A B of two 3x3 matrices (chain C^KJ C^JI = C^KI)."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = a
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = b
    return ((a00 * b00 + a01 * b10 + a02 * b20,
             a00 * b01 + a01 * b11 + a02 * b21,
             a00 * b02 + a01 * b12 + a02 * b22),
            (a10 * b00 + a11 * b10 + a12 * b20,
             a10 * b01 + a11 * b11 + a12 * b21,
             a10 * b02 + a11 * b12 + a12 * b22),
            (a20 * b00 + a21 * b10 + a22 * b20,
             a20 * b01 + a21 * b11 + a22 * b21,
             a20 * b02 + a21 * b12 + a22 * b22))


# ------------------------------------------------------------------ geodesy (WGS84)


def llh_to_ecef(lat, lon, h):
    """Return the ECEF position [m] of geodetic latitude, longitude [rad], ellipsoid height [m]."""
    slat = math.sin(lat)
    clat = math.cos(lat)
    n = A / math.sqrt(1.0 - E2 * slat * slat)   # prime-vertical radius of curvature [m]
    rho = (n + h) * clat
    return (rho * math.cos(lon), rho * math.sin(lon), (n * (1.0 - E2) + h) * slat)


_E4 = E2 * E2
_A2 = A * A


def _ecef_to_llh_iterative(x, y, z):
    """Geodetic coordinates by Newton iteration on the reduced-latitude equation (any point)."""
    rho = math.hypot(x, y)
    lon = math.atan2(y, x)
    lat = math.atan2(z, rho * (1.0 - E2))
    for _ in range(50):
        s = math.sin(lat)
        n = A / math.sqrt(1.0 - E2 * s * s)
        new = math.atan2(z + n * E2 * s, rho)
        if abs(new - lat) < 1e-15:
            lat = new
            break
        lat = new
    s = math.sin(lat)
    c = math.cos(lat)
    n = A / math.sqrt(1.0 - E2 * s * s)
    # height along the normal, well conditioned at every latitude
    h = rho * c + z * s - n * (1.0 - E2 * s * s)
    return lat, lon, h


def ecef_to_llh(x, y, z):
    """
    Return geodetic (lat [rad], lon [rad], h [m]) of an ECEF point [m] on WGS84.

    Vermeille's closed form (J. Geodesy 76, 2002): exact to rounding (well below 1 mm)
    from deep below the surface to far above it, including the poles (lon = 0 there by
    atan2 convention), the equator and negative heights. Points within ~43 km of the
    Earth's centre (inside the evolute of the meridian ellipse, where the closed form's
    cube root argument turns negative) fall back to a converged fixed-point iteration.
    """
    rho2 = x * x + y * y
    p = rho2 / _A2
    q = (1.0 - E2) / _A2 * z * z
    r = (p + q - _E4) / 6.0
    if not r > 0.0:
        return _ecef_to_llh_iterative(x, y, z)
    s = _E4 * p * q / (4.0 * r * r * r)
    t = (1.0 + s + math.sqrt(s * (2.0 + s))) ** (1.0 / 3.0)
    u = r * (1.0 + t + 1.0 / t)
    v = math.sqrt(u * u + _E4 * q)
    w = E2 * (u + v - q) / (2.0 * v)
    k = math.sqrt(u + v + w * w) - w
    rho = math.sqrt(rho2)
    d = k * rho / (k + E2)
    dz = math.hypot(d, z)
    lat = 2.0 * math.atan2(z, d + dz)
    h = (k + E2 - 1.0) / k * dz
    return lat, math.atan2(y, x), h


def geocentric_radius(lat, h=0.0):
    """Return the distance [m] from the Earth's centre of geodetic lat [rad], height h [m]."""
    x, _, z = llh_to_ecef(lat, 0.0, h)
    return math.hypot(x, z)


def dcm_ned_ecef(lat, lon):
    """Return C^NE [-]: takes ECEF vectors to the NED frame at geodetic lat, lon [rad]."""
    sl = math.sin(lat)
    cl = math.cos(lat)
    so = math.sin(lon)
    co = math.cos(lon)
    return ((-sl * co, -sl * so, cl),
            (-so, co, 0.0),
            (-cl * co, -cl * so, -sl))


def dcm_ecef_eci(t):
    """Return C^EI [-]: takes ECI vectors to ECEF at time t [s] (ECI == ECEF at t = 0)."""
    a = OMEGA_E * t
    c = math.cos(a)
    s = math.sin(a)
    return ((c, s, 0.0), (-s, c, 0.0), (0.0, 0.0, 1.0))


def dcm_eci_ecef(t):
    """Return C^IE [-] = (C^EI)^T: takes ECEF vectors to ECI at time t [s]."""
    a = OMEGA_E * t
    c = math.cos(a)
    s = math.sin(a)
    return ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))


def eci_to_ecef(r_eci, v_eci, t):
    """
    Return (r_ecef [m], v_ecef [m/s]) from an ECI position/velocity at time t [s].

    The ECEF velocity is relative to the rotating Earth: ``v_E = C^EI (v_I - w_E x r_I)``.
    """
    c = dcm_ecef_eci(t)
    w = (0.0, 0.0, OMEGA_E)
    wxr = cross(w, r_eci)
    v_rel = (v_eci[0] - wxr[0], v_eci[1] - wxr[1], v_eci[2] - wxr[2])
    return mat_vec(c, r_eci), mat_vec(c, v_rel)


def ecef_to_eci(r_ecef, v_ecef, t):
    """
    Return (r_eci [m], v_eci [m/s]) from an ECEF position and Earth-relative velocity at t [s].

    ``v_I = C^IE (v_E + w_E x r_E)``: a point at rest on the pad has the inertial velocity
    ``w_E x r``.
    """
    c = dcm_eci_ecef(t)
    wxr = cross((0.0, 0.0, OMEGA_E), r_ecef)
    v_in = (v_ecef[0] + wxr[0], v_ecef[1] + wxr[1], v_ecef[2] + wxr[2])
    return mat_vec(c, r_ecef), mat_vec(c, v_in)


def ecef_to_enu(r, origin_lat, origin_lon, origin_r):
    """
    Return the ENU position [m] of ECEF point r [m] relative to ECEF origin_r [m].

    The ENU axes are those of the tangent plane at geodetic origin_lat, origin_lon [rad]
    (normally the pad); origin_r is the ECEF position of that origin.
    """
    d = (r[0] - origin_r[0], r[1] - origin_r[1], r[2] - origin_r[2])
    return ned_to_enu(mat_vec(dcm_ned_ecef(origin_lat, origin_lon), d))


def ecef_vector_to_enu(v, lat, lon):
    """Return an ECEF vector v (e.g. a velocity [m/s]) in the ENU axes at lat, lon [rad]."""
    return ned_to_enu(mat_vec(dcm_ned_ecef(lat, lon), v))


def ned_to_enu(v):
    """Return a NED vector in ENU axes: (y, x, -z) (any unit)."""
    return (v[1], v[0], -v[2])


def enu_to_ned(v):
    """Return an ENU vector in NED axes: (y, x, -z) (any unit)."""
    return (v[1], v[0], -v[2])


def frd_to_flu(v):
    """Return a body FRD vector in FLU axes (ROS REP 103): (x, -y, -z) (any unit)."""
    return (v[0], -v[1], -v[2])


def flu_to_frd(v):
    """Return a body FLU vector in FRD axes: (x, -y, -z) (any unit)."""
    return (v[0], -v[1], -v[2])


# ------------------------------------------------------------------ Euler angles


def euler321_to_dcm(psi, theta, phi):
    """
    Return C^BN [-] from 3-2-1 Euler angles NED->body: azimuth psi, elevation theta, roll phi.

    Angles in radians; document eq. (38): rotate about N-frame Z by psi, then about the new Y
    by theta, then about the new X by phi.
    """
    cps = math.cos(psi)
    sps = math.sin(psi)
    cth = math.cos(theta)
    sth = math.sin(theta)
    cph = math.cos(phi)
    sph = math.sin(phi)
    return ((cps * cth, sps * cth, -sth),
            (-sps * cph + cps * sth * sph, cps * cph + sps * sth * sph, cth * sph),
            (sps * sph + cps * sth * cph, -cps * sph + sps * sth * cph, cth * cph))


def dcm_to_euler321(c):
    """
    Return (psi, theta, phi) [rad] of a C^BN matrix (inverse of euler321_to_dcm).

    psi in (-pi, pi], theta in [-pi/2, pi/2], phi in (-pi, pi]. At theta = +-pi/2 (gimbal
    lock) only psi -+ phi is defined; phi is then reported as 0.
    """
    s = -c[0][2]
    s = 1.0 if s > 1.0 else (-1.0 if s < -1.0 else s)
    theta = math.asin(s)
    if abs(s) > 1.0 - 1e-12:
        # gimbal lock: rows 1-2 hold psi -+ phi; put everything into psi
        phi = 0.0
        psi = math.atan2(-c[1][0], c[1][1])
        return psi, theta, phi
    return math.atan2(c[0][1], c[0][0]), theta, math.atan2(c[1][2], c[2][2])


# ------------------------------------------------------------------ quaternions


def quat_to_dcm(q):
    """
    Return the DCM C^KJ [-] of the J->K quaternion q = (q0, q1, q2, q3), q3 scalar (eq. 40).

    q need not be exactly unit: it is normalised here (the matrix is then orthonormal).
    """
    q0, q1, q2, q3 = q
    n = q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3
    s = 1.0 / n
    return (((q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3) * s,
             2.0 * (q0 * q1 + q2 * q3) * s,
             2.0 * (q0 * q2 - q1 * q3) * s),
            (2.0 * (q0 * q1 - q2 * q3) * s,
             (q1 * q1 - q0 * q0 - q2 * q2 + q3 * q3) * s,
             2.0 * (q1 * q2 + q0 * q3) * s),
            (2.0 * (q0 * q2 + q1 * q3) * s,
             2.0 * (q1 * q2 - q0 * q3) * s,
             (q2 * q2 - q0 * q0 - q1 * q1 + q3 * q3) * s))


def dcm_to_quat(c):
    """
    Return the unit quaternion (q0, q1, q2, q3), q3 >= 0, whose quat_to_dcm is C (Shepperd).

    The branch with the largest diagonal term is used, so the result is accurate for every
    rotation including 180 degrees.
    """
    (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = c
    tr = c00 + c11 + c22
    # 4 q_i^2 for the scalar and the three vector components
    cand = (1.0 + tr, 1.0 + 2.0 * c00 - tr, 1.0 + 2.0 * c11 - tr, 1.0 + 2.0 * c22 - tr)
    i = max(range(4), key=cand.__getitem__)
    if i == 0:
        q3 = 0.5 * math.sqrt(cand[0])
        f = 0.25 / q3
        q = ((c12 - c21) * f, (c20 - c02) * f, (c01 - c10) * f, q3)
    elif i == 1:
        q0 = 0.5 * math.sqrt(cand[1])
        f = 0.25 / q0
        q = (q0, (c01 + c10) * f, (c02 + c20) * f, (c12 - c21) * f)
    elif i == 2:
        q1 = 0.5 * math.sqrt(cand[2])
        f = 0.25 / q1
        q = ((c01 + c10) * f, q1, (c12 + c21) * f, (c20 - c02) * f)
    else:
        q2 = 0.5 * math.sqrt(cand[3])
        f = 0.25 / q2
        q = ((c02 + c20) * f, (c12 + c21) * f, q2, (c01 - c10) * f)
    if q[3] < 0.0:
        q = (-q[0], -q[1], -q[2], -q[3])
    return quat_normalize(q)


def quat_normalize(q):
    """Return q / |q| as a tuple (raises ValueError for a zero or non-finite quaternion)."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if not 0.0 < n < math.inf:
        raise ValueError(f'cannot normalise quaternion {tuple(q)!r}: norm {n!r}')
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def quat_mul(a, b):
    """
    Return the composition a * b, defined so that quat_to_dcm(a * b) = C(a) C(b).

    With a = q^KJ (J->K) and b = q^JI (I->J) the product is q^KI (I->K), matching the DCM
    chain ``C^KI = C^KJ C^JI``. (This is the Shuster "natural order" product, i.e. the
    Hamilton product of the arguments in reverse order.)
    """
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    # vector part: a3 bv + b3 av - av x bv; scalar: a3 b3 - av . bv
    return (a3 * b0 + b3 * a0 - (a1 * b2 - a2 * b1),
            a3 * b1 + b3 * a1 - (a2 * b0 - a0 * b2),
            a3 * b2 + b3 * a2 - (a0 * b1 - a1 * b0),
            a3 * b3 - a0 * b0 - a1 * b1 - a2 * b2)


def quat_conj(q):
    """Return the conjugate (inverse for a unit q): the K->J quaternion from a J->K one."""
    return (-q[0], -q[1], -q[2], q[3])


def quat_rate(q, omega):
    """
    Return dq/dt [1/s] = 1/2 Omega(omega) q (document eq. 42) as a tuple.

    omega = (p, q, r) [rad/s] is the rate of frame K relative to J expressed in K (for the
    ECI->body quaternion: the body rates a gyro measures). Consistent with quat_to_dcm:
    dC^KJ/dt = -[omega x] C^KJ.
    """
    q0, q1, q2, q3 = q
    p, qq, r = omega
    return (0.5 * (r * q1 - qq * q2 + p * q3),
            0.5 * (-r * q0 + p * q2 + qq * q3),
            0.5 * (qq * q0 - p * q1 + r * q3),
            0.5 * (-p * q0 - qq * q1 - r * q2))


def quat_from_axis_angle(axis, angle):
    """Return the quaternion of a frame rotation by angle [rad] about the unit axis (any unit)."""
    n = norm(axis)
    s = math.sin(0.5 * angle) / n
    return (axis[0] * s, axis[1] * s, axis[2] * s, math.cos(0.5 * angle))
