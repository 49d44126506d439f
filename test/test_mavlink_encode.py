"""
MAVLink encoding: samples / Truth -> HIL message fields, and decoded commands.

Oracles: hand-computed unit conversions (1 gauss = 1e-4 T, 1 hPa = 100 Pa, degE7, mm, cm/s,
cdeg, mG), pymavlink's own ``quaternion.Quaternion`` for the attitude (an independent
implementation of the MAVLink convention), and a pack/decode round trip through pymavlink for
every message (the wire keeps float32: relative tolerance 1e-6).
"""
import math

from forrocket_ros.constants import G0
from forrocket_ros.core.frames import euler321_to_dcm
from forrocket_ros.mavlink import encode
from forrocket_ros.sensors.kinematics import kinematic_truth
from forrocket_ros.sensors.samples import BaroSample, GnssSample, ImuSample, MagSample
from pymavlink.dialects.v20 import common as mavlink
from pymavlink.quaternion import Quaternion
import pytest

IMU = ImuSample(t=1.5, accel=(9.7, -0.1, -0.8), gyro=(0.01, -0.02, 0.03),
                accel_saturated=False, gyro_saturated=False, temperature=31.0)
BARO = BaroSample(t=1.5, pressure=95460.0, temperature=12.5, pressure_altitude=498.7,
                  pressure_variance=1.44)
MAG = MagSample(t=1.5, field=(30e-6, -3e-6, 35e-6))
NAN3 = (math.nan, math.nan, math.nan)


def roundtrip(msg):
    """Pack with a MAVLink 2 encoder and decode with a second instance."""
    tx = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    buf = msg.pack(tx)
    assert buf[0] == 0xFD, 'MAVLink 2 frame expected'
    rx = mavlink.MAVLink(None)
    return rx.decode(bytearray(buf))


@pytest.mark.parametrize('imu, baro, mag, bits', [
    (IMU, None, None, 0b0000000111111),
    (IMU, BARO, None, 0b1101000111111),
    (IMU, None, MAG, 0b0000111111111),
    (IMU, BARO, MAG, 0b1101111111111),
    (None, BARO, None, 0b1101000000000),
    (None, None, MAG, 0b0000111000000),
    (ImuSample(1.5, NAN3, (0.0, 0.0, 0.0), False, False, 20.0), None, None, 0b111000),
])
def test_hil_sensor_fields_updated_only_for_samples_taken(imu, baro, mag, bits):
    f = encode.hil_sensor_fields(1.5, imu, baro, mag)
    assert f['fields_updated'] == bits
    assert not f['fields_updated'] & mavlink.HIL_SENSOR_UPDATED_DIFF_PRESSURE


def test_hil_sensor_units_and_roundtrip():
    f = encode.hil_sensor_fields(1.5, IMU, BARO, MAG, sensor_id=0)
    assert f['time_usec'] == 1_500_000
    assert (f['xacc'], f['yacc'], f['zacc']) == IMU.accel          # FRD m/s^2, as sampled
    assert (f['xgyro'], f['ygyro'], f['zgyro']) == IMU.gyro
    assert f['xmag'] == pytest.approx(0.30) and f['zmag'] == pytest.approx(0.35)   # gauss
    assert f['ymag'] == pytest.approx(-0.03)
    assert f['abs_pressure'] == pytest.approx(954.60)               # hPa
    # one temperature field: the IMU die temperature (PX4 uses it for IMU, baro and mag)
    assert f['pressure_alt'] == 498.7 and f['temperature'] == 31.0
    m = roundtrip(mavlink.MAVLink_hil_sensor_message(**f))
    assert m.get_type() == 'HIL_SENSOR'
    for k, v in f.items():
        assert getattr(m, k) == pytest.approx(v, rel=1e-6), k


def test_hil_sensor_holds_slow_sensor_values_with_bits_clear():
    hold = encode.SensorHold(BARO, MAG)
    f = encode.hil_sensor_fields(1.501, IMU, hold=hold)
    assert f['fields_updated'] == encode.ACCEL_BITS | encode.GYRO_BITS
    assert f['abs_pressure'] == pytest.approx(954.60) and f['xmag'] == pytest.approx(0.30)


def gnss(**kw):
    base = {'t': 2.0, 't_available': 2.1, 'fix': True, 'lat': 40.1384239,
            'lon': 139.9866621, 'height': 55.25, 'vel_ned': (3.0, -4.0, -120.0),
            'h_acc': 1.5, 'v_acc': 2.5, 'speed_acc': 0.1, 'satellites': 14,
            'position_covariance_enu': (0.0,) * 9}
    base.update(kw)
    return GnssSample(**base)


def test_hil_gps_units_msl_altitude_and_roundtrip():
    f, clipped = encode.hil_gps_fields(gnss(), geoid_separation=36.5, time_offset_usec=10)
    assert clipped == ()
    assert f['fix_type'] == 3 and f['satellites_visible'] == 14
    assert f['time_usec'] == 2_000_010
    assert f['lat'] == 401384239 and f['lon'] == 1399866621        # degE7
    assert f['alt'] == round((55.25 - 36.5) * 1000)                 # mm above MSL
    assert (f['vn'], f['ve'], f['vd']) == (300, -400, -12000)       # cm/s NED
    assert f['vel'] == 500                                          # ground speed cm/s
    assert f['cog'] == round((360.0 - math.degrees(math.atan2(4.0, 3.0))) * 100)
    assert (f['eph'], f['epv']) == (150, 250)                       # accuracy in cm
    m = roundtrip(mavlink.MAVLink_hil_gps_message(**f))
    for k, v in f.items():
        assert getattr(m, k) == v, k


@pytest.mark.parametrize('vn, ve, cog', [
    (0.0, 5.0, 9000), (5.0, 0.0, 0), (-5.0, 0.0, 18000), (-1.0, -1.0, 22500),
    (0.05, 0.05, 65535), (math.nan, 1.0, 65535)])
def test_course_over_ground(vn, ve, cog):
    assert encode.course_over_ground_cdeg(vn, ve) == cog


def test_hil_gps_no_fix_and_saturation():
    f, _ = encode.hil_gps_fields(gnss(fix=False, lat=math.nan, lon=math.nan, height=math.nan,
                                      vel_ned=NAN3))
    assert f['fix_type'] == 1 and f['eph'] == 65535 and f['epv'] == 65535
    assert f['vel'] == 65535 and f['cog'] == 65535 and (f['lat'], f['lon']) == (0, 0)
    roundtrip(mavlink.MAVLink_hil_gps_message(**f))


@pytest.mark.parametrize('vel_ned', [(0.0, 0.0, -327.68), (0.0, 0.0, -400.0),
                                     (330.0, 0.0, 0.0), (0.0, -1000.0, 5.0)])
def test_hil_gps_velocity_beyond_int16_goes_out_as_no_fix(vel_ned):
    """No saturated velocity presented as valid: PX4 takes every HIL_GPS velocity as valid."""
    f, clipped = encode.hil_gps_fields(gnss(vel_ned=vel_ned))
    assert clipped == (encode.VELOCITY_OUT_OF_RANGE,)
    assert f['fix_type'] == 1 and (f['vn'], f['ve'], f['vd']) == (0, 0, 0)
    assert f['eph'] == f['epv'] == f['vel'] == f['cog'] == 65535 and f['lat'] == 0
    roundtrip(mavlink.MAVLink_hil_gps_message(**f))


def test_hil_gps_velocity_at_the_int16_limit_is_sent():
    f, clipped = encode.hil_gps_fields(gnss(vel_ned=(-327.67, 327.67, -327.67)))
    assert clipped == () and f['fix_type'] == 3
    assert (f['vn'], f['ve'], f['vd']) == (-32767, 32767, -32767)


def test_hil_sensor_temperature_without_an_imu_is_the_barometers():
    f = encode.hil_sensor_fields(1.5, None, BARO)
    assert f['temperature'] == 12.5 and f['fields_updated'] == encode.BARO_BITS


@pytest.mark.parametrize('psi, theta, phi', [
    (0.0, 0.0, 0.0), (90.0, 0.0, 0.0), (30.0, 80.0, 10.0), (-120.0, -45.0, 170.0),
    (270.0, 89.9, 0.0)])
def test_attitude_quaternion_matches_pymavlink_convention(psi, theta, phi):
    r = [math.radians(a) for a in (psi, theta, phi)]
    q = encode.quaternion_wxyz_ned_to_frd(euler321_to_dcm(*r))
    oracle = Quaternion([r[2], r[1], r[0]]).q       # pymavlink: [roll, pitch, yaw] -> w,x,y,z
    sign = 1.0 if oracle[0] >= 0 else -1.0
    assert q == pytest.approx([sign * c for c in oracle], abs=1e-12)


def test_hil_state_quaternion_on_a_tilted_pad():
    """At rest, elevation 80 deg, azimuth 30 deg: specific force ~ +g sin(80) on x."""
    lat, lon, h = math.radians(40.14), math.radians(139.99), 55.0
    elev, az = math.radians(80.0), math.radians(30.0)
    truth = kinematic_truth(3.0, lat, lon, h, dcm_bn=euler321_to_dcm(az, elev, 0.0),
                            v_ned=(1.0, -2.0, -3.0), omega_b=(0.1, 0.2, 0.3))
    f, clipped = encode.hil_state_quaternion_fields(truth, t=4.0, geoid_separation=36.5)
    assert clipped == ()
    assert f['time_usec'] == 4_000_000
    g = math.sqrt(sum(x * x for x in truth.specific_force_b))
    # 2 mG: rounding (0.5 mG) plus the small horizontal centripetal part of the reaction.
    assert f['xacc'] == pytest.approx(1000 * g * math.sin(elev) / G0, abs=2)
    assert f['zacc'] == pytest.approx(-1000 * g * math.cos(elev) / G0, abs=2)
    assert abs(f['yacc']) <= 2
    assert (f['vx'], f['vy'], f['vz']) == (100, -200, -300)
    assert f['alt'] == round((55.0 - 36.5) * 1000)
    assert f['lat'] == round(40.14e7) and f['lon'] == round(139.99e7)
    assert (f['rollspeed'], f['pitchspeed'], f['yawspeed']) == (0.1, 0.2, 0.3)
    assert f['true_airspeed'] == round(truth.airspeed * 100)
    m = roundtrip(mavlink.MAVLink_hil_state_quaternion_message(**f))
    assert list(m.attitude_quaternion) == pytest.approx(list(f['attitude_quaternion']),
                                                        rel=1e-6)


@pytest.mark.parametrize('param1, action', [
    (0.0, 'disable'), (1.0, 'enable'), (2.0, 'release'), (3.0, None), (1.5, None),
    (math.nan, None), (-1.0, None)])
def test_parachute_action(param1, action):
    assert encode.parachute_action(param1) == action


@pytest.mark.parametrize('value, mapping, out', [
    (0.4, 'unipolar', 0.4), (-0.3, 'unipolar', 0.0), (1.7, 'unipolar', 1.0),
    (0.0, 'bipolar', 0.5), (-1.0, 'bipolar', 0.0), (1.0, 'bipolar', 1.0),
    (math.nan, 'unipolar', 0.0)])
def test_throttle_from_control(value, mapping, out):
    assert encode.throttle_from_control(value, mapping) == pytest.approx(out)


def test_decode_command_long_and_actuators():
    tx = mavlink.MAVLink(None, srcSystem=7, srcComponent=191)
    cmd = mavlink.MAVLink_command_long_message(1, 0, 208, 2, 2.0, 1.0, 0, 0, 0, 0, 0)
    m = mavlink.MAVLink(None).decode(bytearray(cmd.pack(tx)))
    c = encode.decode_command_long(m)
    assert (c.command, c.confirmation, c.params[:2]) == (208, 2, (2.0, 1.0))
    assert (c.source_system, c.source_component, c.target_system) == (7, 191, 1)
    act = mavlink.MAVLink_hil_actuator_controls_message(
        123, [0.5, math.nan] + [0.0] * 14, mavlink.MAV_MODE_FLAG_SAFETY_ARMED, 1)
    a = encode.decode_actuator_controls(mavlink.MAVLink(None).decode(bytearray(act.pack(tx))))
    assert a.armed and a.lockstep and a.time_usec == 123
    assert a.controls[0] == 0.5 and a.controls[1] == 0.0
    assert encode.channel_value(a, 0) == 0.5 and encode.channel_value(a, -1) is None


def test_heartbeat_and_system_time():
    hb = encode.heartbeat_fields('powered')
    assert (hb['type'], hb['autopilot']) == (9, 8)                  # ROCKET, INVALID
    assert hb['custom_mode'] == 2 and hb['system_status'] == mavlink.MAV_STATE_ACTIVE
    st = encode.system_time_fields(12.3456, epoch_offset_usec=1_700_000_000_000_000)
    assert st['time_unix_usec'] == 1_700_000_012_345_600 and st['time_boot_ms'] == 12345
    roundtrip(mavlink.MAVLink_heartbeat_message(**hb))
    roundtrip(mavlink.MAVLink_system_time_message(**st))


@pytest.mark.parametrize('x, lo, hi, invalid, out', [
    (1.4, 0, 10, -1, (1, False)), (1.6, 0, 10, -1, (2, False)), (11.0, 0, 10, -1, (10, True)),
    (-3.0, 0, 10, -1, (0, True)), (math.nan, 0, 10, -1, (-1, False)),
    (math.inf, 0, 10, 7, (7, False))])
def test_clamp_int(x, lo, hi, invalid, out):
    assert encode.clamp_int(x, lo, hi, invalid) == out
