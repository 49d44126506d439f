"""
Pure conversion between the simulator's named values and MAVLink 2 message fields.

Every ``*_fields`` function returns a dict keyed by the field names of the common dialect
(pymavlink 2.4.50, ``dialects/v20/common.xml``), ready for ``MAVLink_<name>_message(**fields)``.
Frames: body FRD, local NED (the model's own; nothing is converted to ROS frames here).
Units on the wire: m/s^2, rad/s, gauss, hPa, degC, m (pressure altitude), degE7, mm, cm/s,
cdeg, mG. Times: ``time_usec`` is simulation time in microseconds plus an optional offset
(``time_usec_of``). No I/O, no clock, no rclpy.

Integer fields are rounded and saturated at their wire type's range (a rocket outruns the
int16 cm/s of HIL_GPS / HIL_STATE_QUATERNION above 327.67 m/s); functions that can saturate
return ``(fields, clipped)`` with ``clipped`` the names of the fields that were limited. NaN
or infinite inputs never reach the wire: floats become 0.0 (and their ``fields_updated`` bits
stay clear), integers take the field's "unknown" value.
"""
from dataclasses import dataclass
import math
from typing import Optional, Tuple

from forrocket_ros.constants import G0
from forrocket_ros.core.frames import dcm_to_quat
from forrocket_ros.core.state import Truth
from forrocket_ros.sensors.samples import BaroSample, GnssSample, ImuSample, MagSample
from pymavlink.dialects.v20 import common as mavlink

# HIL_SENSOR fields_updated bits (HIL_SENSOR_UPDATED_FLAGS).
ACCEL_BITS = (mavlink.HIL_SENSOR_UPDATED_XACC | mavlink.HIL_SENSOR_UPDATED_YACC
              | mavlink.HIL_SENSOR_UPDATED_ZACC)                           # bits 0-2
GYRO_BITS = (mavlink.HIL_SENSOR_UPDATED_XGYRO | mavlink.HIL_SENSOR_UPDATED_YGYRO
             | mavlink.HIL_SENSOR_UPDATED_ZGYRO)                           # bits 3-5
MAG_BITS = (mavlink.HIL_SENSOR_UPDATED_XMAG | mavlink.HIL_SENSOR_UPDATED_YMAG
            | mavlink.HIL_SENSOR_UPDATED_ZMAG)                             # bits 6-8
BARO_BITS = (mavlink.HIL_SENSOR_UPDATED_ABS_PRESSURE | mavlink.HIL_SENSOR_UPDATED_PRESSURE_ALT
             | mavlink.HIL_SENSOR_UPDATED_TEMPERATURE)                     # bits 9, 11, 12

TESLA_TO_GAUSS = 1.0e4        # 1 gauss = 1e-4 T
PA_TO_HPA = 1.0e-2
FIX_3D = 3                    # GPS_FIX_TYPE_3D_FIX
NO_FIX = 1                    # GPS_FIX_TYPE_NO_FIX (receiver on, no position)
UINT16_UNKNOWN = 65535        # HIL_GPS eph / epv / vel / cog "unknown"
UINT8_UNKNOWN = 255           # satellites_visible unknown
COG_MIN_SPEED = 0.1           # [m/s] below this ground speed the course is sent as unknown
VELOCITY_OUT_OF_RANGE = 'vel_ned'   # in ``clipped``: HIL_GPS sent without a fix (see below)

INT16 = (-32768, 32767)
UINT16 = (0, 65535)
INT32 = (-2147483648, 2147483647)
FLOAT32_MAX = 3.4028234e38

# Flight phase -> HEARTBEAT custom_mode (documented in docs/MAVLINK.md).
PHASES = ('pad', 'rail', 'powered', 'coast', 'descent', 'landed')


def time_usec_of(t, offset_usec=0):
    """
    Return the wire timestamp [us] of simulation time ``t`` [s] plus ``offset_usec`` [us].

    Never negative (uint64 on the wire).
    """
    return max(0, int(round(t * 1.0e6)) + int(offset_usec))


def finite_float(x):
    """Return ``x`` [any unit] as a float32-safe finite float (NaN/inf -> 0.0, huge -> clipped)."""
    if x != x or x in (math.inf, -math.inf):
        return 0.0
    if x > FLOAT32_MAX:
        return FLOAT32_MAX
    if x < -FLOAT32_MAX:
        return -FLOAT32_MAX
    return float(x)


def _all_finite(values):
    for v in values:
        if v != v or v in (math.inf, -math.inf):
            return False
    return True


def clamp_int(x, lo, hi, invalid):
    """
    Round ``x`` to the nearest int within [lo, hi]; NaN/inf gives ``invalid``.

    Returns ``(value, clipped)``: ``clipped`` True when ``x`` was outside the range.
    """
    if x != x or x in (math.inf, -math.inf):
        return invalid, False
    v = int(round(x))
    if v < lo:
        return lo, True
    if v > hi:
        return hi, True
    return v, False


def heartbeat_fields(phase):
    """
    HEARTBEAT of the simulated rocket: MAV_TYPE_ROCKET, MAV_AUTOPILOT_INVALID.

    ``base_mode`` = MAV_MODE_FLAG_HIL_ENABLED; ``custom_mode`` = index of ``phase`` in
    ``PHASES`` (pad 0 ... landed 5); ``system_status`` MAV_STATE_ACTIVE in flight (rail to
    descent), MAV_STATE_STANDBY on the pad and once landed.
    """
    try:
        mode = PHASES.index(phase)
    except ValueError:
        mode = 0
    status = (mavlink.MAV_STATE_ACTIVE if phase in ('rail', 'powered', 'coast', 'descent')
              else mavlink.MAV_STATE_STANDBY)
    return {'type': mavlink.MAV_TYPE_ROCKET, 'autopilot': mavlink.MAV_AUTOPILOT_INVALID,
            'base_mode': mavlink.MAV_MODE_FLAG_HIL_ENABLED, 'custom_mode': mode,
            'system_status': status, 'mavlink_version': 3}


def system_time_fields(t, epoch_offset_usec=0):
    """
    SYSTEM_TIME at simulation time ``t`` [s].

    ``time_unix_usec`` = sim time [us] + ``epoch_offset_usec`` (0 by default: the receiver
    sees 1970-01-01 plus the flight time); ``time_boot_ms`` = sim time [ms] (uint32, wraps
    after 49.7 days).
    """
    return {'time_unix_usec': time_usec_of(t, epoch_offset_usec),
            'time_boot_ms': int(t * 1000.0) & 0xFFFFFFFF}


@dataclass(frozen=True, slots=True)
class SensorHold:
    """Last barometer / magnetometer values, repeated (bits clear) in IMU-only HIL_SENSORs."""

    baro: Optional[BaroSample] = None
    mag: Optional[MagSample] = None


def hil_sensor_fields(t, imu: Optional[ImuSample], baro: Optional[BaroSample] = None,
                      mag: Optional[MagSample] = None, hold: SensorHold = SensorHold(),
                      sensor_id=0, time_offset_usec=0):
    """
    HIL_SENSOR (#107) at time ``t`` [s] from the samples taken in this message.

    ``fields_updated`` holds the bits of exactly the samples passed (and finite): accel bits
    0-2 and gyro bits 3-5 from ``imu``, mag bits 6-8 from ``mag``, baro bits 9
    (abs_pressure), 11 (pressure_alt), 12 (temperature) from ``baro``; bit 10 (diff_pressure)
    is never set (no pitot). Fields without a fresh sample carry the values in ``hold`` (or 0)
    with their bits clear. Units: FRD m/s^2, rad/s, gauss (field [T] * 1e4), hPa (Pa / 100),
    pressure altitude [m], degC: the one ``temperature`` field carries the IMU's die
    temperature (PX4 takes it for the IMU, the barometer and the magnetometer alike: a board
    temperature, not the outside air), the barometer's only in a message without an IMU
    sample.
    """
    bits = 0
    acc = gyro = (0.0, 0.0, 0.0)
    temperature = 0.0
    if imu is not None:
        temperature = imu.temperature
        if _all_finite(imu.accel):
            acc = imu.accel
            bits |= ACCEL_BITS
        if _all_finite(imu.gyro):
            gyro = imu.gyro
            bits |= GYRO_BITS
    field = (0.0, 0.0, 0.0)
    m = mag if mag is not None else hold.mag
    if m is not None and _all_finite(m.field):
        field = m.field
        if mag is not None:
            bits |= MAG_BITS
    pressure = pressure_alt = 0.0
    b = baro if baro is not None else hold.baro
    if b is not None and _all_finite((b.pressure, b.pressure_altitude, b.temperature)):
        pressure = b.pressure
        pressure_alt = b.pressure_altitude
        if imu is None or not _all_finite((temperature,)):
            temperature = b.temperature
        if baro is not None:
            bits |= BARO_BITS
    return {
        'time_usec': time_usec_of(t, time_offset_usec),
        'xacc': finite_float(acc[0]), 'yacc': finite_float(acc[1]),
        'zacc': finite_float(acc[2]),
        'xgyro': finite_float(gyro[0]), 'ygyro': finite_float(gyro[1]),
        'zgyro': finite_float(gyro[2]),
        'xmag': finite_float(field[0] * TESLA_TO_GAUSS),
        'ymag': finite_float(field[1] * TESLA_TO_GAUSS),
        'zmag': finite_float(field[2] * TESLA_TO_GAUSS),
        'abs_pressure': finite_float(pressure * PA_TO_HPA),
        'diff_pressure': 0.0,
        'pressure_alt': finite_float(pressure_alt),
        'temperature': finite_float(temperature),
        'fields_updated': bits,
        'id': sensor_id,
    }


def course_over_ground_cdeg(vn, ve):
    """
    Return the course over ground [cdeg, 0..35999] of a NED velocity (vn, ve) [m/s].

    65535 (unknown) when the ground speed is below ``COG_MIN_SPEED`` or not finite.
    """
    if not _all_finite((vn, ve)) or math.hypot(vn, ve) < COG_MIN_SPEED:
        return UINT16_UNKNOWN
    deg = math.degrees(math.atan2(ve, vn)) % 360.0
    return int(round(deg * 100.0)) % 36000


def hil_gps_fields(sample: GnssSample, t=None, geoid_separation=0.0, gps_id=0,
                   time_offset_usec=0):
    """
    HIL_GPS (#113) from a GNSS sample; returns ``(fields, clipped)``.

    ``time_usec`` = the measurement time ``t`` [s, clock time; default ``sample.t``] plus
    ``time_offset_usec`` (PX4 reads this field as UTC).
    lat/lon degE7; ``alt`` mm above MSL = (ellipsoidal height - ``geoid_separation`` [m]) *
    1000; ``vn/ve/vd`` cm/s NED (int16, saturating); ``vel`` ground speed cm/s; ``cog`` cdeg
    (65535 unknown); ``eph``/``epv`` the 1-sigma horizontal / vertical accuracy in cm (as PX4
    reads them; 65535 unknown); ``fix_type`` 3 with a fix, 1 without (then position, velocity
    are 0 and accuracies unknown); ``satellites_visible`` (255 unknown).

    Velocity beyond the int16 cm/s of ``vn/ve/vd`` (327.67 m/s): the receiver measures it
    (u-blox reports int32 mm/s up to its 515 m/s CoCom limit), but the message cannot carry
    it, and PX4 takes every HIL_GPS velocity as valid. A saturated velocity would be a wrong
    value presented as a measurement, so the epoch goes out as ``fix_type`` 1 (no fix, as
    without a fix above) and ``clipped`` holds ``VELOCITY_OUT_OF_RANGE``.
    """
    clipped = []

    def put(name, x, rng, invalid):
        v, c = clamp_int(x, rng[0], rng[1], invalid)
        if c:
            clipped.append(name)
        return v

    fix = bool(sample.fix) and _all_finite((sample.lat, sample.lon, sample.height))
    sats = sample.satellites if isinstance(sample.satellites, int) else UINT8_UNKNOWN
    sats = sats if 0 <= sats <= 254 else UINT8_UNKNOWN
    f = {'time_usec': time_usec_of(sample.t if t is None else t, time_offset_usec),
         'fix_type': FIX_3D if fix else NO_FIX, 'satellites_visible': sats, 'id': gps_id,
         'yaw': 0}
    if not fix:
        f.update(lat=0, lon=0, alt=0, eph=UINT16_UNKNOWN, epv=UINT16_UNKNOWN,
                 vel=UINT16_UNKNOWN, vn=0, ve=0, vd=0, cog=UINT16_UNKNOWN)
        return f, tuple(clipped)
    vn, ve, vd = sample.vel_ned
    if not all(abs(v * 100.0) <= INT16[1] for v in (vn, ve, vd)):
        f.update(fix_type=NO_FIX, lat=0, lon=0, alt=0, eph=UINT16_UNKNOWN, epv=UINT16_UNKNOWN,
                 vel=UINT16_UNKNOWN, vn=0, ve=0, vd=0, cog=UINT16_UNKNOWN)
        return f, (VELOCITY_OUT_OF_RANGE,)
    f['lat'] = put('lat', sample.lat * 1.0e7, INT32, 0)
    f['lon'] = put('lon', sample.lon * 1.0e7, INT32, 0)
    f['alt'] = put('alt', (sample.height - geoid_separation) * 1000.0, INT32, 0)
    f['eph'] = put('eph', sample.h_acc * 100.0, (0, 65534), UINT16_UNKNOWN)
    f['epv'] = put('epv', sample.v_acc * 100.0, (0, 65534), UINT16_UNKNOWN)
    f['vel'] = put('vel', math.hypot(vn, ve) * 100.0, (0, 65534), UINT16_UNKNOWN)
    f['vn'] = put('vn', vn * 100.0, INT16, 0)
    f['ve'] = put('ve', ve * 100.0, INT16, 0)
    f['vd'] = put('vd', vd * 100.0, INT16, 0)
    f['cog'] = course_over_ground_cdeg(vn, ve)
    return f, tuple(clipped)


def quaternion_wxyz_ned_to_frd(dcm_bn):
    """
    Return the MAVLink attitude quaternion (w, x, y, z) of C^BN (NED -> FRD, row-major).

    MAVLink / PX4 use the Hamilton quaternion of the body attitude (1, 0, 0, 0 = body axes on
    NED; rotating a body vector by it gives NED). The model's quaternion (model.md eq. 40,
    scalar last) of the same C^BN has identical vector and scalar parts, so this reorders
    ``frames.dcm_to_quat`` and fixes the sign so that w >= 0.
    """
    x, y, z, w = dcm_to_quat(dcm_bn)
    if w < 0.0:
        x, y, z, w = -x, -y, -z, -w
    return (float(w), float(x), float(y), float(z))


def hil_state_quaternion_fields(truth: Truth, t=None, geoid_separation=0.0, time_offset_usec=0):
    """
    HIL_STATE_QUATERNION (#115), the true state; returns ``(fields, clipped)``.

    ``time_usec`` from ``t`` [s, clock time; default ``truth.t``] plus ``time_offset_usec``.

    Attitude NED -> FRD (w, x, y, z); body rates FRD [rad/s] (relative to inertial space);
    lat/lon degE7; ``alt`` mm above MSL (ellipsoidal height - ``geoid_separation``); ``vx, vy,
    vz`` the Earth-relative velocity N, E, D [cm/s] (int16, saturating at 327.67 m/s);
    ``ind_airspeed`` (equivalent airspeed sqrt(2 q / rho0), rho0 = 1.225 kg/m^3) and
    ``true_airspeed`` cm/s (uint16); ``xacc, yacc, zacc`` the specific force FRD in mG
    (1 mG = G0 / 1000 m/s^2; +1000 on x at rest nose up), int16.
    """
    clipped = []

    def put(name, x, rng, invalid=0):
        v, c = clamp_int(x, rng[0], rng[1], invalid)
        if c:
            clipped.append(name)
        return v

    q = quaternion_wxyz_ned_to_frd(truth.dcm_bn)
    if not _all_finite(q):
        q = (1.0, 0.0, 0.0, 0.0)
    p, qr, r = truth.omega_b
    vn, ve, vd = truth.v_ned
    fx, fy, fz = truth.specific_force_b
    eas = math.sqrt(2.0 * truth.dynamic_pressure / RHO0) if truth.dynamic_pressure > 0 else 0.0
    mg = 1000.0 / G0
    f = {
        'time_usec': time_usec_of(truth.t if t is None else t, time_offset_usec),
        'attitude_quaternion': q,
        'rollspeed': finite_float(p), 'pitchspeed': finite_float(qr),
        'yawspeed': finite_float(r),
        'lat': put('lat', math.degrees(truth.lat) * 1.0e7, INT32),
        'lon': put('lon', math.degrees(truth.lon) * 1.0e7, INT32),
        'alt': put('alt', (truth.height - geoid_separation) * 1000.0, INT32),
        'vx': put('vx', vn * 100.0, INT16), 'vy': put('vy', ve * 100.0, INT16),
        'vz': put('vz', vd * 100.0, INT16),
        'ind_airspeed': put('ind_airspeed', eas * 100.0, UINT16),
        'true_airspeed': put('true_airspeed', truth.airspeed * 100.0, UINT16),
        'xacc': put('xacc', fx * mg, INT16), 'yacc': put('yacc', fy * mg, INT16),
        'zacc': put('zacc', fz * mg, INT16),
    }
    return f, tuple(clipped)


RHO0 = 1.225  # [kg/m^3] sea-level standard density, for indicated (equivalent) airspeed


def command_ack_fields(command, result, target_system=0, target_component=0):
    """COMMAND_ACK (#77) answering ``command`` (MAV_CMD id) with ``result`` (MAV_RESULT)."""
    return {'command': int(command), 'result': int(result), 'progress': 0,
            'result_param2': 0, 'target_system': int(target_system),
            'target_component': int(target_component)}


@dataclass(frozen=True, slots=True)
class Command:
    """A decoded COMMAND_LONG / COMMAND_INT: who sent it, what, with which parameters."""

    command: int                   # MAV_CMD id
    params: Tuple[float, ...]      # param1..param7 (COMMAND_INT: x, y as float, z)
    confirmation: int              # 0 first transmission, >0 retransmission
    target_system: int
    target_component: int
    source_system: int
    source_component: int
    kind: str = 'long'             # 'long' or 'int'

    def key(self):
        """
        Identity of the command for duplicate detection: (command, params).

        NaN parameters (MAVLink's "unused" / "no change") are keyed as None: two decoded NaN
        floats are neither equal nor hash alike, so a retransmission with a NaN parameter
        would otherwise never match the command it repeats.
        """
        return (self.command, tuple(None if p != p else p for p in self.params))


def decode_command_long(msg) -> Command:
    """
    Decode a pymavlink COMMAND_LONG message object into a ``Command``.

    NaN parameters are kept (they are refused by the handler, not here).
    """
    return Command(
        command=int(msg.command),
        params=(float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4),
                float(msg.param5), float(msg.param6), float(msg.param7)),
        confirmation=int(msg.confirmation),
        target_system=int(msg.target_system), target_component=int(msg.target_component),
        source_system=int(msg.get_srcSystem()), source_component=int(msg.get_srcComponent()))


def decode_command_int(msg) -> Command:
    """Decode a pymavlink COMMAND_INT into a ``Command`` (``kind`` 'int', no confirmation)."""
    return Command(
        command=int(msg.command),
        params=(float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4),
                float(msg.x), float(msg.y), float(msg.z)),
        confirmation=0,
        target_system=int(msg.target_system), target_component=int(msg.target_component),
        source_system=int(msg.get_srcSystem()), source_component=int(msg.get_srcComponent()),
        kind='int')


INT32_MAX = 2 ** 31 - 1
SET_ACTUATOR_INT_SCALE = 1.0e7   # COMMAND_INT DO_SET_ACTUATOR: x, y = value * 1e7


def set_actuator_values(cmd: Command):
    """
    MAV_CMD_DO_SET_ACTUATOR (187): return ``(values, index)`` of ``cmd`` (a ``Command``).

    ``values``: actuators 1..6 of the set, each scaled -1..1 or NaN (no change), as the
    common dialect defines them: in COMMAND_LONG param1..param6 as they are; in COMMAND_INT
    param1..param4 as they are and actuators 5, 6 from ``x``, ``y`` scaled by 1e7 (INT32_MAX
    = no change). ``index``: param7, the actuator set (1 makes actuator 1 the 7th; a float,
    unchecked here).
    """
    p = cmd.params
    values = list(p[:6])
    if cmd.kind == 'int':
        values[4:6] = [math.nan if v == INT32_MAX else v / SET_ACTUATOR_INT_SCALE
                       for v in p[4:6]]
    return tuple(values), p[6]


PARACHUTE_ACTIONS = {mavlink.PARACHUTE_DISABLE: 'disable', mavlink.PARACHUTE_ENABLE: 'enable',
                     mavlink.PARACHUTE_RELEASE: 'release'}


def parachute_action(param1):
    """
    MAV_CMD_DO_PARACHUTE param1 -> 'disable' (0) / 'enable' (1) / 'release' (2), else None.

    Only exact integral values count (a float 2.0 is 'release'; 2.5 or NaN is None).
    """
    if param1 != param1 or param1 != int(param1):
        return None
    return PARACHUTE_ACTIONS.get(int(param1))


@dataclass(frozen=True, slots=True)
class Actuators:
    """A decoded HIL_ACTUATOR_CONTROLS: controls in -1..1, the autopilot's arming, lockstep."""

    time_usec: int
    controls: Tuple[float, ...]    # 16 values, NaN replaced by 0.0
    armed: bool                    # mode has MAV_MODE_FLAG_SAFETY_ARMED
    lockstep: bool                 # flags has HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP


def decode_actuator_controls(msg) -> Actuators:
    """Decode a pymavlink HIL_ACTUATOR_CONTROLS message object into ``Actuators``."""
    controls = tuple(c if c == c else 0.0 for c in msg.controls)
    return Actuators(time_usec=int(msg.time_usec), controls=controls,
                     armed=bool(int(msg.mode) & mavlink.MAV_MODE_FLAG_SAFETY_ARMED),
                     lockstep=bool(int(msg.flags) & mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP))


def throttle_from_control(value, mapping):
    """
    Map an actuator control value to a throttle fraction in [0, 1].

    ``mapping`` 'unipolar': clamp(value, 0, 1) (PX4 motor outputs are 0..1);
    'bipolar': (value + 1) / 2, clamped (a -1..1 servo-style channel).
    """
    if value != value:
        return 0.0
    if mapping == 'bipolar':
        value = (value + 1.0) * 0.5
    return min(1.0, max(0.0, float(value)))


def channel_value(actuators: Actuators, channel) -> Optional[float]:
    """Control value of ``channel`` (0-based), or None when the channel is off (-1)."""
    if channel is None or channel < 0 or channel >= len(actuators.controls):
        return None
    return actuators.controls[channel]
