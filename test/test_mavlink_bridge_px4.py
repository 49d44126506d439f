"""
The bridge's PX4-facing defaults against the test peer (separate process, real sockets).

- ``sensor_rate``: HIL_SENSOR at 250 Hz from a 1 kHz IMU, each the mean of its interval's
  samples (checked against the samples ``advance_to`` returned: to float32 precision).
- ``on_timeout`` 'adapt': a peer answering every 3rd HIL_SENSOR (PX4 integrating 3 samples
  per answer) is learned after two stalls, then lockstep runs without stalls; the warning
  names IMU_INTEG_RATE and sensor_rate.
- MAV_CMD_SET_MESSAGE_INTERVAL for HIL_STATE_QUATERNION (PX4 asks for 200 Hz on connect).
- HIL_GPS beyond the int16 cm/s velocity range goes out as no fix (counted).
- The touchdown: the IMU feels the landing's velocity change.
"""
import logging
import math
import socket
import time

from forrocket_ros.config.yaml_reader import config_from_mapping
from forrocket_ros.mavlink.bridge import BridgeParams, MavlinkBridge
from forrocket_ros.sensors.samples import ImuSample
from forrocket_ros.simulation.loop import Simulation
from pymavlink.dialects.v20 import common as mavlink
import pytest
from test_mavlink_bridge import deadline, PeerProcess, rocket, simulation
from test_mavlink_link import free_port


def test_hil_sensor_at_sensor_rate_is_the_mean_of_its_imu_samples(tmp_path):
    port = free_port(socket.SOCK_DGRAM)
    peer = PeerProcess(tmp_path, '--url', f'udpin:127.0.0.1:{port}', '--mode', 'listen',
                       '--sensors', '200', '--seconds', '15')
    peer.ready()
    mapping = rocket(ignition=0.2)
    mapping['sensors']['imu']['rate'] = 1000.0
    sim = Simulation(config_from_mapping(mapping, '<test rocket>'), seed=4, truth_rate=0.0,
                     iip_rate=0.0)
    bridge = MavlinkBridge(f'udpout:127.0.0.1:{port}', sim, BridgeParams())
    imu = []
    try:
        end = time.monotonic() + 20.0
        while peer.proc.poll() is None and time.monotonic() < end and sim.t < 3.0:
            for stamp, item in bridge.advance_to(sim.t + 0.01):
                if isinstance(item, ImuSample):
                    imu.append((round(stamp * 1e6), item))
            time.sleep(0.002)
        obs = peer.result()
    finally:
        bridge.close()
    rows = obs['sensor']
    assert len(rows) >= 150
    times = [r[0] for r in rows]
    assert all(b - a == 4000 for a, b in zip(times, times[1:])), 'not 250 Hz'
    by_time = dict(imu)
    # every sample went into a HIL_SENSOR but those of the interval still open at the end
    assert len(imu) - 3 <= bridge.counters['imu_samples_averaged'] <= len(imu)
    for r in rows[1:]:
        window = [by_time[r[0] - k * 1000] for k in range(4)]     # (t - 4 ms, t]
        for axis in range(3):
            acc = sum(s.accel[axis] for s in window) / 4.0
            gyro = sum(s.gyro[axis] for s in window) / 4.0
            assert r[2 + axis] == pytest.approx(acc, rel=1e-6, abs=1e-6)
            assert r[5 + axis] == pytest.approx(gyro, rel=1e-6, abs=1e-7)
    # the boost is in there: the mean follows the force, not one sample of it
    assert max(r[2] for r in rows) > 20.0


class Log:
    def __init__(self):
        self.warnings = []

    def info(self, text):
        pass

    def warning(self, text):
        self.warnings.append(text)


def test_adapt_learns_a_peer_answering_every_third_hil_sensor(tmp_path):
    port = free_port()
    sim = simulation()                       # 250 Hz IMU: one HIL_SENSOR per sample
    log = Log()
    bridge = MavlinkBridge(f'tcpin:127.0.0.1:{port}', sim,
                           BridgeParams(lockstep_timeout=0.2), log)
    assert bridge.params.on_timeout == 'adapt'
    # (the bridge sends 1250 HIL_SENSORs in its 5 s: the peer ends 2 s after the last one,
    # not at --sensors 1500 nor at its 40 s cap, as it did)
    peer = PeerProcess(tmp_path, '--url', f'tcp:127.0.0.1:{port}', '--mode', 'lockstep',
                       '--answer-every', '3', '--sensors', '1500', '--prime',
                       '--max-wall', '40', '--idle-exit', '2')
    try:
        assert bridge.wait_for_peer(timeout=20.0)
        reason = bridge.run(duration=5.0, stop=deadline(40.0))
        peer.result()
    finally:
        bridge.close()
    c = bridge.counters_snapshot()
    assert reason == 'duration' and not bridge.aborted
    assert c['lockstep_adaptations'] == 2 and c['lockstep_stalls'] == 2, c
    assert c['lockstep_steps'] >= 5.0 * 250 / 3 - 5, c           # one answer per 3 sensors
    assert bridge.lockstep_engaged
    assert len(log.warnings) == 2
    assert all('IMU_INTEG_RATE' in w and 'sensor_rate' in w for w in log.warnings)
    assert 'awaiting every 3-th HIL_SENSOR' in log.warnings[-1]


def test_silent_peer_is_named_as_such_and_adapt_steps_at_most_16_samples(tmp_path):
    """A peer that never answers: the warning says so; 'adapt' steps one sample per stall."""
    port = free_port()
    sim = simulation()
    log = Log()
    bridge = MavlinkBridge(f'tcpin:127.0.0.1:{port}', sim, BridgeParams(lockstep_timeout=0.2),
                           log)
    peer = PeerProcess(tmp_path, '--url', f'tcp:127.0.0.1:{port}', '--mode', 'mute',
                       '--sensors', '0', '--seconds', '1.5', '--prime')
    try:
        assert bridge.wait_for_peer(timeout=20.0)
        end = time.monotonic() + 10.0
        while not bridge.lockstep_engaged and time.monotonic() < end:
            bridge.poll(0.05)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            bridge.advance_to(sim.t + 0.1, wall_budget=0.1)
        assert bridge.waiting
        peer.result()
    finally:
        bridge.close()
    n = bridge.counters['lockstep_adaptations']
    assert 3 <= n <= 15 and bridge.counters['lockstep_stalls'] == n
    assert sim.t == pytest.approx(n / 250.0)          # one more sample per adaptation
    assert 'never answered' in log.warnings[0], log.warnings
    assert 'IMU_INTEG_RATE' in log.warnings[0]


def test_set_message_interval_for_hil_state_quaternion():
    sim = simulation(ignition=None)
    bridge = MavlinkBridge(f'udpout:127.0.0.1:{free_port(socket.SOCK_DGRAM)}', sim,
                           BridgeParams(state_rate=50.0), logging.getLogger('t'))
    try:
        def interval(msg_id, usec):
            return bridge.commands.handle(command(511, msg_id, usec))

        def sent_in(seconds):
            n = bridge.counters['hil_state_sent']
            bridge.advance_to(sim.t + seconds)
            return bridge.counters['hil_state_sent'] - n

        assert sent_in(1.0) == pytest.approx(50, abs=1)
        assert interval(115, 5000.0) == mavlink.MAV_RESULT_ACCEPTED      # PX4: 200 Hz
        # at most one per HIL_SENSOR (250 Hz here): 200 Hz fits
        assert sent_in(1.0) == pytest.approx(200, abs=1)
        assert interval(115, -1.0) == mavlink.MAV_RESULT_ACCEPTED        # off
        assert sent_in(1.0) == 0
        assert interval(115, 0.0) == mavlink.MAV_RESULT_ACCEPTED         # default again
        assert sent_in(1.0) == pytest.approx(50, abs=1)
        assert interval(107, 4000.0) == mavlink.MAV_RESULT_UNSUPPORTED   # HIL_SENSOR
        assert interval(115, 10.0) == mavlink.MAV_RESULT_DENIED          # 100 kHz
        assert interval(115, math.nan) == mavlink.MAV_RESULT_DENIED
        assert bridge.counters['message_interval_set'] == 3
    finally:
        bridge.close()


def command(cmd, p1=0.0, p2=0.0):
    from forrocket_ros.mavlink.encode import Command
    return Command(command=cmd, params=(float(p1), float(p2), 0.0, 0.0, 0.0, 0.0, 0.0),
                   confirmation=0, target_system=1, target_component=1, source_system=255,
                   source_component=190)


def test_fast_rocket_gps_goes_out_as_no_fix_while_beyond_int16(tmp_path):
    """A 600 m/s boost: HIL_GPS epochs faster than 327.67 m/s carry no fix, none clipped."""
    port = free_port(socket.SOCK_DGRAM)
    peer = PeerProcess(tmp_path, '--url', f'udpin:127.0.0.1:{port}', '--mode', 'listen',
                       '--seconds', '30', '--sensors', '2500')
    peer.ready()
    mapping = rocket(ignition=0.1)
    mapping['engine']['thrust_curve'] = {'time': [0.0, 0.05, 3.0, 3.05],
                                         'thrust': [2000.0, 2000.0, 2000.0, 0.0]}
    mapping['sensors']['gnss'] = {'speed_limit': math.inf}
    sim = Simulation(config_from_mapping(mapping, '<fast rocket>'), seed=2, truth_rate=0.0,
                     iip_rate=0.0)
    bridge = MavlinkBridge(f'udpout:127.0.0.1:{port}', sim, BridgeParams())
    speeds = []
    try:
        end = time.monotonic() + 40.0
        while peer.proc.poll() is None and time.monotonic() < end and sim.t < 10.0:
            bridge.advance_to(sim.t + 0.01)
            v = sim.truth().v_ned
            speeds.append(max(abs(x) for x in v))
            time.sleep(0.001)
        obs = peer.result()
    finally:
        bridge.close()
    assert max(speeds) > 400.0, max(speeds)
    gps = obs['gps']
    fixed = [r for r in gps if r[1] == 3]
    no_fix = [r for r in gps if r[1] == 1]
    assert no_fix and fixed
    assert bridge.counters['gps_velocity_out_of_range'] == len(no_fix)
    # nothing saturated is presented as a measurement
    assert all(max(abs(r[8]), abs(r[9]), abs(r[10])) < 32767 for r in fixed)
    assert all(r[8:11] == [0, 0, 0] and r[5] == 65535 for r in no_fix)


def test_touchdown_is_felt_by_the_accelerometer():
    """The landing's velocity change shows in the IMU as a pulse with the same integral."""
    mapping = rocket(ignition=0.1)
    mapping['sensors']['imu']['accel']['full_scale'] = math.inf    # 25 m/s: a 40 g pulse
    sim = Simulation(config_from_mapping(mapping, '<test rocket>'), seed=3, truth_rate=0.0,
                     iip_rate=0.0)
    imu = []
    before = None
    landing = None
    end = time.monotonic() + 60.0
    while time.monotonic() < end and (landing is None or sim.t < landing.t + 0.5):
        if not sim.landed:
            before = sim.truth()        # the state 10 ms or less before the touchdown
        for _, item in sim.advance_to(sim.t + 0.01):
            if isinstance(item, ImuSample):
                imu.append(item)
            elif getattr(item, 'name', '') == 'landing':
                landing = item
    assert landing is not None and landing.value > 2.0
    c = before.dcm_bn
    v = before.v_ned
    dv_b = [-sum(c[i][j] * v[j] for j in range(3)) for i in range(3)]   # NED -> FRD
    t_end = landing.t + sim.config.sensors.imu.impact_duration
    rest = [s for s in imu if s.t > t_end + 0.05]
    static = [sum(s.accel[i] for s in rest) / len(rest) for i in range(3)]
    dt = 1.0 / sim.config.sensors.imu.rate
    pulse = [s for s in imu if landing.t - 1e-9 <= s.t < t_end + dt]
    felt = [sum((s.accel[i] - static[i]) * dt for s in pulse) for i in range(3)]
    # the velocity 10 ms before (under a canopy, nearly terminal) vs the sampled integral of
    # a half-sine over 25 samples: within 3 % of |dv| (the samples' own noise is ~0.4 %)
    speed = math.sqrt(sum(x * x for x in dv_b))
    assert speed == pytest.approx(landing.value, rel=0.03)
    assert felt == pytest.approx(dv_b, abs=0.03 * speed)
    peak = max(math.sqrt(sum(x * x for x in s.accel)) for s in pulse)
    assert peak > 0.9 * speed * math.pi / (2.0 * 0.1)           # a pulse, not a trickle
