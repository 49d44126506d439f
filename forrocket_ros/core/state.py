"""
Named snapshots passed between modules: no raw state indices cross a module boundary.

Conventions (see ``shared/docs/model.md``): body frame is FRD (x toward the nose), local
frame NED at the vehicle, ROS frames (ENU/FLU) appear only in the ROS translation layer.
Angles in radians, SI units throughout, times in seconds of simulation time.
"""
from dataclasses import dataclass
from typing import Tuple

Vec3 = Tuple[float, float, float]
Mat3 = Tuple[Vec3, Vec3, Vec3]


@dataclass(frozen=True, slots=True)
class Truth:
    """
    The true vehicle at one simulation time: what every sensor model reads.

    Produced by ``flight.Flight.truth()``; consumed by sensors, the ROS node, the MAVLink
    bridge and the recorder.
    """

    t: float                  # simulation time [s]
    phase: str                # 'pad', 'rail', 'powered', 'coast', 'descent', 'landed'
    lat: float                # geodetic latitude of the CG [rad]
    lon: float                # longitude of the CG [rad]
    height: float             # CG height above the WGS84 ellipsoid [m]
    r_ecef: Vec3              # CG position, ECEF [m]
    v_ned: Vec3               # CG velocity relative to the rotating Earth, NED at the CG [m/s]
    pos_enu: Vec3             # CG position in the pad-centred ENU frame (tangent plane) [m]
    vel_enu: Vec3             # CG velocity relative to Earth, pad ENU axes [m/s]
    dcm_bn: Mat3              # C^BN: takes NED vectors to body FRD, v_b = C^BN v_n (row-major)
    dcm_b_enu: Mat3           # takes pad-ENU vectors to body FRD (for the ROS pose)
    omega_b: Vec3             # body rate relative to inertial space, FRD [rad/s] (gyro truth)
    omega_dot_b: Vec3         # angular acceleration, FRD [rad/s^2]
    specific_force_b: Vec3    # non-gravitational acceleration of the CG, FRD [m/s^2]
    gravity_ned: Vec3         # gravitational acceleration at the CG, NED [m/s^2]
    wind_ned: Vec3            # wind (velocity the air moves toward), NED [m/s]
    airspeed: float           # |v_air| [m/s]
    mach: float               # Mach number [-]
    dynamic_pressure: float   # 0.5 rho |v_air|^2 [Pa]
    alpha: float              # angle of attack [rad]
    beta: float               # sideslip angle [rad]
    pressure: float           # ambient static pressure at the CG [Pa]
    temperature: float        # ambient temperature at the CG [K]
    density: float            # ambient density [kg/m^3]
    sound_speed: float        # speed of sound [m/s]
    mass: float               # total mass [kg]
    thrust: float             # thrust magnitude after ambient-pressure correction [N]
    x_cg: float               # CG position from the body tail, toward the nose [m]


@dataclass(frozen=True, slots=True)
class Event:
    """
    A flight event, located in time by root-finding on the integrator's interpolant.

    ``name`` is one of: 'launch', 'ignition', 'rail_clear', 'burnout', 'max_q', 'apogee',
    'deploy' / 'open' (with ``detail`` the canopy name), 'throttle', 'landing'; in a
    sequence (``core.sequence``): 'separation' (value: mass shed [kg]), 'jettison' (detail:
    its name, value: mass [kg]), 'despin' (value: the roll rate before [rad/s]), 'program'
    (detail 'start' / 'end'); ``detail`` of 'separation', 'ignition', 'despin': the cause
    ('time', 'burnout', 'command'). ``body``: the stage name of the body that had it in a
    multi-stage flight (``simulation.loop``; '' for a single-stage vehicle).
    """

    name: str
    t: float                  # simulation time [s]
    height: float             # CG height above the ellipsoid [m]
    detail: str = ''          # canopy name, cause ('command', 'apogee', 'altitude', 'time'), ...
    value: float = float('nan')  # event's figure where it has one (max Q [Pa], throttle [-])
    body: str = ''            # stage name of the body in a multi-stage flight, '' otherwise
