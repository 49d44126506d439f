"""
Instantaneous impact point (IIP): where the vehicle would land if thrust stopped now.

Non-iterative method of Ahn & Roh (J. Guidance, Control, and Dynamics 35(2), 2012): the
vacuum ballistic arc from the inertial state is a Keplerian conic of central gravity
``GM / r^2``; its descending intersection with a sphere of radius R gives the range angle in
closed form from the conic equation, the time of flight follows from Kepler's equation, and
the Earth's rotation during that time (``OMEGA_E * tof`` about Z) turns the inertial impact
point into an Earth-fixed one, converted to geodetic latitude/longitude on WGS84.

The ground is the ellipsoid at a given ellipsoidal height; the method needs a sphere. R is
the geocentric radius of the ground at the latitude of the previous estimate: first the
latitude under the vehicle, then that of the predicted impact point, for a fixed number of
closed-form passes (``passes``, default 3; no convergence loop). Derivation of the residual
(used as the test tolerance): a radius error dR moves the impact along the ground by
``dR / tan|gamma|`` (gamma: flight-path angle at impact); the ellipsoid's geocentric radius
varies with latitude by ``|dR/dphi| <= a f = 21.4 km/rad``; so with a latitude change
``dphi0`` between vehicle and impact the miss after pass k is about
``R dphi0 (a f / (R tan|gamma|))^k``: ~1 km, ~3 m, ~1 cm after 1, 2, 3 passes for a 300 km
north-south range at 45 deg latitude and a 45 deg impact, and 0 for east-west ranges at the
equator or the poles. Drag, thrust and J2 are ignored by definition of the IIP.

Units: metres, seconds, radians.
"""
from dataclasses import dataclass
import math

from forrocket_ros.constants import GM
from forrocket_ros.core.frames import (cross, dcm_ecef_eci, dot, ecef_to_llh, geocentric_radius,
                                       mat_vec, norm)

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True, slots=True)
class ImpactPoint:
    """The predicted vacuum impact point."""

    lat: float                # geodetic latitude [rad]
    lon: float                # longitude [rad], (-pi, pi]
    time_of_flight: float     # time from now to impact [s]
    t_impact: float = math.nan  # simulation time of the impact [s] (t + time_of_flight)
    r_ecef: tuple = ()        # ECEF impact position [m]


def _arc(r, v, radius):
    """
    Return (range angle [rad], time of flight [s]) to the descending crossing of the sphere.

    None when the conic never reaches the sphere (orbit, escape). A vehicle already inside
    the sphere and descending (possible in an early pass, when the sphere is that of another
    latitude) gets the crossing just behind it: a small negative angle and time.
    """
    r0 = norm(r)
    v2 = dot(v, v)
    energy = 0.5 * v2 - GM / r0
    if not energy < 0.0:
        return None
    a = -GM / (2.0 * energy)
    n = math.sqrt(GM / (a * a * a))
    rv = dot(r, v)
    hvec = cross(r, v)
    h = norm(hvec)
    if h < 1e-12 * r0 * math.sqrt(v2) or h == 0.0:
        # rectilinear (radial) ellipse: r = a (1 - cos E), n t = E - sin E
        if radius > 2.0 * a:
            return None
        c0 = 1.0 - r0 / a
        e0 = math.atan2(math.copysign(math.sqrt(max(0.0, 1.0 - c0 * c0)), rv), c0) % _TWO_PI
        ei = _TWO_PI - math.acos(max(-1.0, min(1.0, 1.0 - radius / a)))
        if r0 < radius and rv < 0.0:
            ei -= _TWO_PI
            e0 = e0 - _TWO_PI if e0 > math.pi else e0
        return 0.0, (ei - math.sin(ei) - e0 + math.sin(e0)) / n
    p = h * h / GM
    # e cos(theta), e sin(theta) at the current point and at the crossing (descending)
    ec0 = p / r0 - 1.0
    es0 = math.sqrt(p / GM) * rv / r0
    e = math.hypot(ec0, es0)
    eci = p / radius - 1.0
    disc = e * e - eci * eci
    if disc < 0.0:
        return None
    esi = -math.sqrt(disc)
    theta0 = math.atan2(es0, ec0)
    theta_i = math.atan2(esi, eci)
    phi = (theta_i - theta0) % _TWO_PI
    behind = r0 < radius and rv < 0.0
    if behind and phi > math.pi:
        phi -= _TWO_PI
    # eccentric and mean anomalies
    sq = math.sqrt(max(0.0, 1.0 - e * e))
    big_e0 = math.atan2(sq * es0, e * e + ec0)
    big_ei = math.atan2(sq * esi, e * e + eci)
    m0 = big_e0 - e * math.sin(big_e0)
    mi = big_ei - e * math.sin(big_ei)
    dm = (mi - m0) % _TWO_PI
    if phi == 0.0:
        dm = 0.0
    elif phi < 0.0 and dm > math.pi:
        dm -= _TWO_PI
    return phi, dm / n


def impact_point(r_eci, v_eci, t, ground_height=0.0, passes=3):
    """
    Return the ImpactPoint of the vacuum arc from (r_eci [m], v_eci [m/s]) at time t [s].

    ground_height [m] is the ground's height above the WGS84 ellipsoid; passes (>= 1) the
    number of closed-form evaluations with the sphere radius updated to the previous
    estimate's latitude (see the module docstring). Returns None when there is no impact:
    unbound (escape) or orbiting arcs, or the vehicle already below the ground
    (its ellipsoidal height < ground_height).
    """
    r = tuple(float(c) for c in r_eci)
    v = tuple(float(c) for c in v_eci)
    if not all(math.isfinite(c) for c in r + v):
        raise ValueError(f'impact_point: non-finite state r={r!r}, v={v!r}')
    r0 = norm(r)
    if r0 == 0.0:
        return None
    lat, _, height = ecef_to_llh(*mat_vec(dcm_ecef_eci(t), r))
    if height < ground_height:
        return None
    u = (r[0] / r0, r[1] / r0, r[2] / r0)
    hvec = cross(r, v)
    hn = norm(hvec)
    if hn > 0.0:
        w = cross(hvec, u)
        wn = norm(w)
        w = (w[0] / wn, w[1] / wn, w[2] / wn)
    else:
        w = (0.0, 0.0, 0.0)
    result = None
    for _ in range(max(1, int(passes))):
        radius = geocentric_radius(lat, ground_height)
        arc = _arc(r, v, radius)
        if arc is None:
            return None
        phi, tof = arc
        c = math.cos(phi) * radius
        s = math.sin(phi) * radius
        r_imp = (c * u[0] + s * w[0], c * u[1] + s * w[1], c * u[2] + s * w[2])
        r_e = mat_vec(dcm_ecef_eci(t + tof), r_imp)
        lat, lon, _ = ecef_to_llh(*r_e)
        result = ImpactPoint(lat, lon, tof, t + tof, r_e)
    return result
