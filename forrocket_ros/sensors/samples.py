"""
Sensor samples: what the simulated parts output, in the sensor's own frame and SI units.

Every sample carries ``t``, the simulation time [s] at which it was taken (for GNSS, the time
of the measurement; ``t_available`` is when latency lets it out). Frames are the model's: the
sensor frame is FRD-aligned with the body (x toward the nose); the ROS node converts to FLU
and the MAVLink encoder keeps FRD/NED.
"""
from dataclasses import dataclass

from forrocket_ros.core.state import Vec3


@dataclass(frozen=True, slots=True)
class ImuSample:
    t: float                  # sample time [s]
    accel: Vec3               # specific force at the IMU, sensor frame FRD [m/s^2]
    gyro: Vec3                # angular rate relative to inertial space, FRD [rad/s]
    accel_saturated: bool     # any accelerometer axis clipped at its range
    gyro_saturated: bool      # any gyro axis clipped at its range
    temperature: float        # die temperature reported with the sample [degC]


@dataclass(frozen=True, slots=True)
class BaroSample:
    t: float                  # sample time [s]
    pressure: float           # static pressure [Pa]
    temperature: float        # air temperature at the sensor [degC]
    pressure_altitude: float  # altitude from pressure by the 1976 standard [m]
    pressure_variance: float  # noise variance [Pa^2] (standard deviation squared)


@dataclass(frozen=True, slots=True)
class GnssSample:
    t: float                  # measurement time [s]
    t_available: float        # time the receiver outputs it (t + latency) [s]
    fix: bool                 # False: no fix (limits, reacquisition); position fields NaN
    lat: float                # geodetic latitude [deg]
    lon: float                # longitude [deg]
    height: float             # height above the WGS84 ellipsoid [m]
    vel_ned: Vec3             # velocity, NED [m/s]
    h_acc: float              # horizontal 1-sigma accuracy [m]
    v_acc: float              # vertical 1-sigma accuracy [m]
    speed_acc: float          # velocity 1-sigma accuracy [m/s]
    satellites: int           # satellites used
    position_covariance_enu: tuple  # 9 floats, row-major ENU [m^2]


@dataclass(frozen=True, slots=True)
class MagSample:
    t: float                  # sample time [s]
    field: Vec3               # magnetic flux density, sensor frame FRD [T]
