"""
ROS translation: FRD -> FLU, NED -> ENU, REP 145 IMU fields, NavSatFix fix/no-fix, stamps, NaN.

Orientation is checked against an independent oracle: scipy's Rotation (Hamilton, scalar-last,
active) applied to the published quaternion must carry the body FLU axes onto the directions
computed here from azimuth/elevation/roll by hand. Tolerance 1e-12 (double rounding only).
"""
import json
import math

from forrocket_ros.constants import OMEGA_E
from forrocket_ros.core.frames import enu_to_ned, euler321_to_dcm, mat_mul, mat_vec
from forrocket_ros.core.state import Event, Truth
from forrocket_ros.ros import ros_msgs
from forrocket_ros.sensors.samples import BaroSample, GnssSample, ImuSample, MagSample
import pytest
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import NavSatFix, NavSatStatus

C_NED_ENU = ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0))   # takes ENU to NED
DEG = math.pi / 180.0


def make_truth(psi=0.0, theta=math.pi / 2, phi=0.0, pos_enu=(1.0, 2.0, 3.0),
               vel_enu=(0.0, 0.0, 0.0), lat=40.0 * DEG, omega_rel_b=(0.0, 0.0, 0.0)):
    """Truth with attitude from 3-2-1 angles [rad], body rate relative to Earth (FRD) given."""
    c_bn = euler321_to_dcm(psi, theta, phi)
    w_ie_b = mat_vec(c_bn, (OMEGA_E * math.cos(lat), 0.0, -OMEGA_E * math.sin(lat)))
    omega_b = tuple(a + b for a, b in zip(omega_rel_b, w_ie_b))
    return Truth(
        t=1.0, phase='coast', lat=lat, lon=140.0 * DEG, height=50.0,
        r_ecef=(0.0, 0.0, 0.0), v_ned=enu_to_ned(vel_enu), pos_enu=pos_enu, vel_enu=vel_enu,
        dcm_bn=c_bn, dcm_b_enu=mat_mul(c_bn, C_NED_ENU), omega_b=omega_b,
        omega_dot_b=(0.0, 0.0, 0.0), specific_force_b=(9.8, 0.0, 0.0),
        gravity_ned=(0.0, 0.0, 9.8), wind_ned=(0.0, 0.0, 0.0), airspeed=0.0, mach=0.0,
        dynamic_pressure=0.0, alpha=0.0, beta=0.0, pressure=101325.0, temperature=288.15,
        density=1.225, sound_speed=340.3, mass=10.0, thrust=0.0, x_cg=1.0)


def body_axes_enu(psi, theta, phi):
    """FLU body axes in ENU from azimuth psi (from north, clockwise), elevation, roll [rad]."""
    c_bn = euler321_to_dcm(psi, theta, phi)
    # rows of C^BN are the FRD axes in NED; FLU = (x, -y, -z); NED -> ENU = (y, x, -z)
    x, y, z = c_bn
    to_enu = lambda v: (v[1], v[0], -v[2])   # noqa: E731
    return (to_enu(x), to_enu(tuple(-c for c in y)), to_enu(tuple(-c for c in z)))


ATTITUDES = [   # (psi, theta, phi) [deg]: pad vertical, tilted launchers, rolled, level flight
    (0.0, 90.0, 0.0), (30.0, 85.0, 0.0), (270.0, 80.0, 45.0), (120.0, 10.0, -30.0),
    (0.0, 0.0, 0.0), (179.0, -60.0, 170.0),
]


@pytest.mark.parametrize('psi, theta, phi', ATTITUDES)
def test_pose_orientation_is_base_link_flu_in_map_enu(psi, theta, phi):
    truth = make_truth(psi * DEG, theta * DEG, phi * DEG)
    msg = ros_msgs.pose_msg(truth, 2.5, 'map')
    q = msg.pose.orientation
    rot = Rotation.from_quat([q.x, q.y, q.z, q.w])          # body -> map (active)
    expected = body_axes_enu(psi * DEG, theta * DEG, phi * DEG)
    for axis, want in zip(((1, 0, 0), (0, 1, 0), (0, 0, 1)), expected):
        assert rot.apply(axis) == pytest.approx(want, abs=1e-12)
    assert msg.header.frame_id == 'map'
    assert (msg.pose.position.x, msg.pose.position.y, msg.pose.position.z) == (1.0, 2.0, 3.0)
    assert ros_msgs.time_seconds(msg.header.stamp) == pytest.approx(2.5, abs=1e-9)


def test_pad_vertical_nose_points_up_and_left_is_west():
    truth = make_truth(psi=0.0, theta=math.pi / 2)
    q = ros_msgs.pose_msg(truth, 0.0, 'map').pose.orientation
    rot = Rotation.from_quat([q.x, q.y, q.z, q.w])
    assert rot.apply((1, 0, 0)) == pytest.approx((0, 0, 1), abs=1e-12)   # nose up
    # facing north before pitching up, FLU y (left) is west
    assert rot.apply((0, 1, 0)) == pytest.approx((-1, 0, 0), abs=1e-12)


@pytest.mark.parametrize('psi, theta, phi', ATTITUDES)
def test_odometry_twist_in_child_frame_relative_to_earth(psi, theta, phi):
    # flying along the nose at 100 m/s, pitching at 0.2 rad/s (FRD y) relative to the Earth
    axes = body_axes_enu(psi * DEG, theta * DEG, phi * DEG)
    vel = tuple(100.0 * c for c in axes[0])
    truth = make_truth(psi * DEG, theta * DEG, phi * DEG, vel_enu=vel,
                       omega_rel_b=(0.0, 0.2, 0.0))
    msg = ros_msgs.odometry_msg(truth, 1.0, 'map', 'base_link')
    assert msg.header.frame_id == 'map' and msg.child_frame_id == 'base_link'
    lin = msg.twist.twist.linear
    assert (lin.x, lin.y, lin.z) == pytest.approx((100.0, 0.0, 0.0), abs=1e-9)
    ang = msg.twist.twist.angular
    # Earth rate removed (the gyro's inertial rate differs by 7.3e-5 rad/s); FRD y -> FLU -y
    assert (ang.x, ang.y, ang.z) == pytest.approx((0.0, -0.2, 0.0), abs=1e-15)


def test_imu_frd_to_flu_and_rep145_fields():
    s = ImuSample(t=0.5, accel=(9.81, 0.5, -0.25), gyro=(0.1, 0.2, 0.3),
                  accel_saturated=False, gyro_saturated=False, temperature=25.0)
    msg = ros_msgs.imu_msg(s, 10.5, 'imu_link', gyro_variance=1e-4, accel_variance=4e-2)
    assert msg.header.frame_id == 'imu_link'
    assert ros_msgs.time_seconds(msg.header.stamp) == pytest.approx(10.5, abs=1e-9)
    a, g = msg.linear_acceleration, msg.angular_velocity
    assert (a.x, a.y, a.z) == (9.81, -0.5, 0.25)
    assert (g.x, g.y, g.z) == (0.1, -0.2, -0.3)
    assert msg.orientation_covariance[0] == -1.0
    assert list(msg.angular_velocity_covariance) == [1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-4]
    assert list(msg.linear_acceleration_covariance) == [4e-2, 0, 0, 0, 4e-2, 0, 0, 0, 4e-2]


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_non_finite_samples_are_not_published(bad):
    imu = ImuSample(0.0, (bad, 0.0, 0.0), (0.0, 0.0, 0.0), False, False, 25.0)
    assert ros_msgs.imu_msg(imu, 0.0, 'imu', 0.0, 0.0) is None
    assert ros_msgs.mag_msg(MagSample(0.0, (0.0, bad, 0.0)), 0.0, 'mag', 0.0) is None
    baro = BaroSample(0.0, bad, 20.0, 0.0, 1.0)
    assert ros_msgs.pressure_msg(baro, 0.0, 'baro') is None
    assert ros_msgs.pose_msg(make_truth(pos_enu=(bad, 0.0, 0.0)), 0.0, 'map') is None
    assert ros_msgs.odometry_msg(make_truth(vel_enu=(0.0, bad, 0.0)), 0.0, 'map', 'b') is None


def test_mag_baro_temperature_units():
    m = ros_msgs.mag_msg(MagSample(0.0, (30e-6, -4e-6, 35e-6)), 0.0, 'imu_link', 9e-14)
    assert (m.magnetic_field.x, m.magnetic_field.y, m.magnetic_field.z) == (30e-6, 4e-6, -35e-6)
    assert m.magnetic_field_covariance[4] == 9e-14
    baro = BaroSample(0.0, 90000.5, 12.5, 988.0, 1.44)
    p = ros_msgs.pressure_msg(baro, 0.0, 'baro_link')
    assert p.fluid_pressure == 90000.5 and p.variance == 1.44      # Pa, Pa^2
    temp = ros_msgs.temperature_msg(baro, 0.0, 'baro_link', 1e-4)
    assert temp.temperature == 12.5 and temp.variance == 1e-4      # degC


def gnss(fix=True, **kw):
    fields = {'t': 3.0, 't_available': 3.1, 'fix': fix, 'lat': 40.1, 'lon': 140.0,
              'height': 55.0, 'vel_ned': (1.0, 2.0, -30.0), 'h_acc': 1.5, 'v_acc': 3.0,
              'speed_acc': 0.1, 'satellites': 12,
              'position_covariance_enu': (2.25, 0, 0, 0, 2.25, 0, 0, 0, 9.0)}
    if not fix:
        fields.update(lat=math.nan, lon=math.nan, height=math.nan)
    fields.update(kw)
    return GnssSample(**fields)


def test_navsatfix_with_fix():
    msg = ros_msgs.navsatfix_msg(gnss(), 3.0, 'gnss_link')
    assert msg.status.status == NavSatStatus.STATUS_FIX
    assert msg.status.service == NavSatStatus.SERVICE_GPS
    assert (msg.latitude, msg.longitude, msg.altitude) == (40.1, 140.0, 55.0)
    assert msg.position_covariance_type == NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
    assert list(msg.position_covariance) == [2.25, 0, 0, 0, 2.25, 0, 0, 0, 9.0]


def test_navsatfix_without_fix_is_no_fix_with_nan_position():
    msg = ros_msgs.navsatfix_msg(gnss(fix=False), 3.0, 'gnss_link')
    assert msg.status.status == NavSatStatus.STATUS_NO_FIX
    assert all(math.isnan(v) for v in (msg.latitude, msg.longitude, msg.altitude))
    assert msg.position_covariance_type == NavSatFix.COVARIANCE_TYPE_UNKNOWN
    assert ros_msgs.gnss_velocity_msg(gnss(fix=False), 3.0, 'map') is None


def test_gnss_velocity_ned_to_enu():
    msg = ros_msgs.gnss_velocity_msg(gnss(), 3.0, 'map')
    v = msg.twist.twist.linear
    assert (v.x, v.y, v.z) == (2.0, 1.0, 30.0)       # east, north, up
    cov = list(msg.twist.covariance)
    assert cov[0] == cov[7] == cov[14] == pytest.approx(0.01)
    assert all(math.isfinite(c) for c in cov)


def test_iip_point_and_none():
    class Point:
        lat = 40.2 * DEG
        lon = 140.1 * DEG
        time_of_flight = 30.0
    msg = ros_msgs.iip_msg(Point(), 1.0, 'earth', 12.0)
    assert msg.status.status == NavSatStatus.STATUS_FIX
    assert (msg.latitude, msg.longitude, msg.altitude) == pytest.approx((40.2, 140.1, 12.0))
    none = ros_msgs.iip_msg(None, 1.0, 'earth', 12.0)
    assert none.status.status == NavSatStatus.STATUS_NO_FIX and math.isnan(none.latitude)


@pytest.mark.parametrize('t, sec, nanosec', [
    (0.0, 0, 0), (1.5, 1, 500_000_000), (0.001, 0, 1_000_000), (2.9999999999, 3, 0),
    (-1.0, 0, 0), (math.nan, 0, 0), (123456.000001, 123456, 1000)])
def test_time_msg(t, sec, nanosec):
    stamp = ros_msgs.time_msg(t)
    assert (stamp.sec, stamp.nanosec) == (sec, nanosec)
    assert ros_msgs.clock_msg(t).clock == stamp


def test_event_json_is_valid_json_without_nan():
    text = ros_msgs.event_json(Event('apogee', 12.3, 1500.0), 112.3, height_agl=1450.0)
    record = json.loads(text)
    assert record == {'event': 'apogee', 'stamp': 112.3, 't': 12.3, 'height': 1500.0,
                      'detail': '', 'value': None, 'height_agl': 1450.0}
    assert ros_msgs.event_msg(Event('deploy', 13.0, 1490.0, 'drogue'), 113.0).data.startswith('{')


def test_diagnostics_values_are_text():
    values = [('p99_ms', 0.25), ('phase', 'pad')]
    st = ros_msgs.diagnostic_status('sim', ros_msgs.DIAG_WARN, 'late', values)
    arr = ros_msgs.diagnostic_array(4.0, [st])
    assert arr.status[0].level == bytes([1])
    assert [(kv.key, kv.value) for kv in arr.status[0].values] == [('p99_ms', '0.25'),
                                                                   ('phase', 'pad')]


def test_reused_messages_equal_fresh_ones():
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu
    out = Imu()
    for k, var in enumerate((1e-4, 1e-4, 2e-4)):
        s = ImuSample(k * 1e-3, (9.8, 0.1 * k, -0.2), (0.01, 0.02 * k, 0.03), False, False, 25.0)
        fresh = ros_msgs.imu_msg(s, k * 1e-3, 'imu_link', var, 4e-2)
        assert ros_msgs.imu_msg(s, k * 1e-3, 'imu_link', var, 4e-2, out=out) is out
        assert out == fresh
    clock = Clock()
    assert ros_msgs.clock_msg(2.5, out=clock) == ros_msgs.clock_msg(2.5)


# ------------------------------------------------------------------ Translator (outputs -> topics)
PARAMS = {'world_frame': 'map', 'body_frame': 'base_link', 'imu_frame': 'imu_link',
          'baro_frame': 'baro_link', 'gnss_frame': 'gnss_link', 'earth_frame': 'earth',
          'gnss_service': 1}
VARIANCES = {'gyro': 1e-4, 'accel': 4e-2, 'mag': 9e-14, 'temperature': 1e-4}


def translator(**kw):
    return ros_msgs.Translator(VARIANCES, 20.0, dict(PARAMS, extra_ignored=1), **kw)


def outputs_table():
    """(item, the topics it gives, in order): one row per output type of the Simulation."""
    from forrocket_ros.core.iip import ImpactPoint
    from forrocket_ros.simulation.loop import ImpactSample
    imu = ImuSample(1.0, (9.8, 0.1, -0.2), (0.01, 0.02, 0.03), False, False, 25.0)
    return [
        (imu, ['imu/data_raw']),
        (MagSample(1.0, (30e-6, -4e-6, 35e-6)), ['imu/mag']),
        (BaroSample(1.0, 101000.0, 15.0, 100.0, 1.44), ['baro/pressure', 'baro/temperature']),
        (gnss(fix=True), ['gnss/fix', 'gnss/vel']),
        (gnss(fix=False), ['gnss/fix']),                 # no velocity without a fix
        (make_truth(), ['truth/pose', 'truth/odom']),
        (ImpactSample(1.0, ImpactPoint(0.7, 2.4, 30.0), 20.0), ['truth/iip']),
        (Event('apogee', 1.0, 1020.0, '', 1000.0), ['events']),
        ('something else', []),
    ]


def test_translator_maps_every_output_type_with_the_builders():
    tr = translator()
    for item, topics in outputs_table():
        got = tr.translate(1.0, item)
        assert [t for t, _ in got] == topics, item
        names = dict(ros_msgs.TOPIC_TYPES)
        for topic, msg in got:
            assert isinstance(msg, names[topic]), topic
    # the same builders, frames and variances as called directly
    imu = outputs_table()[0][0]
    assert tr.translate(2.0, imu)[0][1] == ros_msgs.imu_msg(imu, 2.0, 'imu_link', 1e-4, 4e-2)
    truth = make_truth()
    assert tr.translate(2.0, truth)[1][1] == ros_msgs.odometry_msg(truth, 2.0, 'map',
                                                                   'base_link')
    event = json.loads(tr.translate(3.0, Event('apogee', 1.0, 1020.0, '', 1000.0))[0][1].data)
    assert event['height_agl'] == 1000.0 and event['stamp'] == 3.0
    assert tr.dropped == 0


def test_translator_drops_and_counts_non_finite_and_keeps_the_last_impact_point():
    from forrocket_ros.core.iip import ImpactPoint
    from forrocket_ros.simulation.loop import ImpactSample
    tr = translator()
    assert tr.translate(0.0, ImuSample(0.0, (math.nan, 0, 0), (0, 0, 0), False, False, 25)) == []
    got = tr.translate(0.0, make_truth(vel_enu=(0.0, math.inf, 0.0)))
    assert [t for t, _ in got] == ['truth/pose'] and tr.dropped == 2
    values = dict(tr.flight_values(make_truth()))
    assert 'iip_latitude_deg' not in values and values['height_agl'] == 30.0
    tr.translate(1.0, ImpactSample(1.0, ImpactPoint(0.7, 2.4, 30.0), 20.0))
    status = tr.flight_status(make_truth())
    assert status.name == 'sim: flight' and status.message == 'coast'
    values = {kv.key: kv.value for kv in status.values}
    assert float(values['iip_latitude_deg']) == pytest.approx(math.degrees(0.7), rel=1e-5)
    assert float(values['iip_time_of_flight']) == 30.0


def test_translator_reuse_gives_the_same_bytes():
    from rclpy.serialization import serialize_message
    fresh, reused = translator(), translator(reuse=True)
    for k in range(3):
        s = ImuSample(k * 1e-3, (9.8, 0.1 * k, -0.2), (0.01, 0.02 * k, 0.03), False, False, 25)
        (_, a), = fresh.translate(k * 1e-3, s)
        (_, b), = reused.translate(k * 1e-3, s)
        assert serialize_message(a) == serialize_message(b)


def test_node_and_bag_declare_the_translator_topics():
    from forrocket_ros.ros import flight_bag, interface
    assert [(n, t) for n, t, _ in interface.TOPICS] == list(ros_msgs.TOPIC_TYPES)
    assert [t.name for t in flight_bag.node_topics()] == [n for n, _ in ros_msgs.TOPIC_TYPES]
    assert set(ros_msgs.TRANSLATOR_PARAMETERS) <= set(interface.PARAMETERS)
