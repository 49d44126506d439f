"""
A ``Truth`` from prescribed kinematics (no dynamics), to drive the sensor models directly.

For sensor tests and benchmarks that must not depend on the flight model, and for replaying
a prescribed or recorded trajectory through the sensors. The derived fields follow the same
definitions as the flight model: WGS84 geodesy (``frames``), the 1976 atmosphere at the CG
height, central gravity ``-GM r / |r|^3``, air-relative velocity ``v - wind``.

Specific force: given directly, or from the kinematic acceleration ``accel_ned`` [m/s^2]
relative to the Earth as ``C^BN (a - g + w_E x (w_E x r))``: at rest it is the reaction to
effective gravity (the pad reading). The Coriolis term ``2 w_E x v`` (< 1.5e-4 v) is left out.
"""
import math

from forrocket_ros.constants import GM, OMEGA_E
from forrocket_ros.core.atmosphere import us1976
from forrocket_ros.core.frames import (cross, dcm_ned_ecef, ecef_to_enu, ecef_vector_to_enu,
                                       llh_to_ecef, mat_mul, mat_t_vec, mat_vec, transpose)
from forrocket_ros.core.state import Truth

IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
_ZERO3 = (0.0, 0.0, 0.0)
_NED_FROM_ENU = ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0))   # C^{N,ENU}


def kinematic_truth(t, lat, lon, height, *, v_ned=_ZERO3, dcm_bn=IDENTITY, omega_b=_ZERO3,
                    omega_dot_b=_ZERO3, accel_ned=_ZERO3, specific_force_b=None,
                    wind_ned=_ZERO3, pad=None, phase='pad', mass=0.0, thrust=0.0, x_cg=0.0):
    """
    Return the ``Truth`` of a vehicle at time t [s] with the given kinematics.

    lat, lon [rad], height [m above the WGS84 ellipsoid] of the CG; ``v_ned`` [m/s] relative
    to the Earth; ``dcm_bn`` C^BN; ``omega_b`` [rad/s], ``omega_dot_b`` [rad/s^2] body FRD;
    ``accel_ned`` [m/s^2] or ``specific_force_b`` [m/s^2, FRD] (the latter wins);
    ``wind_ned`` [m/s]; ``pad`` (lat [rad], lon [rad], height [m]) of the ENU origin
    (default: this point); mass [kg], thrust [N], x_cg [m] are copied.
    """
    r = llh_to_ecef(lat, lon, height)
    c_ne = dcm_ned_ecef(lat, lon)
    r_mag = math.sqrt(r[0] ** 2 + r[1] ** 2 + r[2] ** 2)
    k = -GM / r_mag ** 3
    g_ned = mat_vec(c_ne, (k * r[0], k * r[1], k * r[2]))
    if specific_force_b is None:
        w = (0.0, 0.0, OMEGA_E)
        centripetal = mat_vec(c_ne, cross(w, cross(w, r)))   # w x (w x r), NED [m/s^2]
        f_ned = tuple(accel_ned[i] - g_ned[i] + centripetal[i] for i in range(3))
        specific_force_b = mat_vec(dcm_bn, f_ned)
    pad_lat, pad_lon, pad_h = (lat, lon, height) if pad is None else pad
    pad_r = llh_to_ecef(pad_lat, pad_lon, pad_h)
    c_pad = dcm_ned_ecef(pad_lat, pad_lon)
    v_ecef = mat_t_vec(c_ne, v_ned)
    dcm_b_enu = mat_mul(dcm_bn, mat_mul(c_ne, mat_mul(transpose(c_pad), _NED_FROM_ENU)))
    atm = us1976(height)
    v_air = tuple(v_ned[i] - wind_ned[i] for i in range(3))
    airspeed = math.sqrt(sum(v * v for v in v_air))
    u, v, w_b = mat_vec(dcm_bn, v_air)
    # model.md: alpha = asin(w / V), beta = asin(-v / V), body axes FRD
    alpha = math.asin(max(-1.0, min(1.0, w_b / airspeed))) if airspeed > 0.0 else 0.0
    beta = math.asin(max(-1.0, min(1.0, -v / airspeed))) if airspeed > 0.0 else 0.0
    return Truth(
        t=float(t), phase=phase, lat=lat, lon=lon, height=height, r_ecef=r,
        v_ned=tuple(v_ned), pos_enu=ecef_to_enu(r, pad_lat, pad_lon, pad_r),
        vel_enu=ecef_vector_to_enu(v_ecef, pad_lat, pad_lon), dcm_bn=dcm_bn,
        dcm_b_enu=dcm_b_enu, omega_b=tuple(omega_b), omega_dot_b=tuple(omega_dot_b),
        specific_force_b=tuple(specific_force_b), gravity_ned=g_ned,
        wind_ned=tuple(wind_ned), airspeed=airspeed, mach=airspeed / atm.sound_speed,
        dynamic_pressure=0.5 * atm.density * airspeed * airspeed, alpha=alpha, beta=beta,
        pressure=atm.pressure, temperature=atm.temperature, density=atm.density,
        sound_speed=atm.sound_speed, mass=mass, thrust=thrust, x_cg=x_cg)
