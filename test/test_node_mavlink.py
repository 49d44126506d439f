"""
End to end: the INSTALLED sim node with its MAVLink HIL bridge (``mavlink_url``).

The colcon-built ``sim`` runs as a separate process (as ``ros2 run`` would) in real time with
``mavlink_url:=udpout:127.0.0.1:PORT``; ``test/mavlink_peer.py`` (mode ``hil``), a third
process decoding with pymavlink's mavutil, binds that port. It receives the pad (HEARTBEAT,
HIL_SENSOR, HIL_GPS), launches the rocket over MAVLink (arm, MISSION_START), and after the
rail sends DO_PARACHUTE: release while disabled (DENIED), enable, release. This process
hears the node over DDS: the IMU (compared with HIL_SENSOR sample by sample), the
``events`` (launch and deploy caused by the MAVLink commands) and ``diagnostics`` ('sim:
mavlink'). The rocket is the bundled one with the IMU errors other than white noise and the
hard iron switched off, and its canopies on command only.

Oracles and tolerances (the reasons are those of ``test_mavlink_bridge.py``, same sensors):

- pad specific force: WGS84 normal gravity rotated by the launcher's azimuth / elevation
  (pymavlink's Quaternion), 0.06 m/s^2 (central gravity + centrifugal vs normal gravity:
  up to ~0.03 m/s^2; white noise 0.2 m/s^2 per sample averages to ~0.005 over 1500);
- gyro: Earth rate only, |mean| < 2e-3 rad/s (0.03 rad/s noise per sample, averaged);
- magnetometer: the configured NED field rotated to the body, 0.002 gauss;
- barometer: ``ambiance``'s 1976 atmosphere at the pad height, 0.05 hPa / 0.05 degC, and
  ``pressure_alt`` within 0.5 m of the height;
- GNSS: the configured pad, 5 m (1.5 m / 3 m sigma per fix, averaged);
- ROS vs MAVLink: the same IMU samples, FLU = (x, -y, -z) of FRD, to float32 rounding.
"""
import socket
import time

from ambiance import Atmosphere
from diagnostic_msgs.msg import DiagnosticArray
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from std_msgs.msg import String
from test_mavlink_bridge import (dcm_bn_oracle, free_port, mean, normal_gravity, PeerProcess,
                                 rotate)
from test_node_common import (assert_stops_cleanly, diagnostics_values, events, Listener, REPO,
                              SimProcess, stamp_seconds)
import yaml

pytestmark = pytest.mark.e2e

EVENTS_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
# best effort (the publisher's), deep so that this Python listener keeps every sample
SENSOR_QOS = QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT)
LAT, LON, H = 40.242865, 140.01045, 21.5      # bundled rocket: pad [deg, deg, m]
AZ, EL = 270.0, 85.0                          # launcher azimuth, elevation [deg]
FIELD_NED = (30.0e-6, -4.0e-6, 35.0e-6)       # [T]
QUIET = {'turn_on_bias_sigma': 0.0, 'bias_sigma': 0.0, 'scale_factor_sigma': 0.0,
         'random_walk': 0.0}
PAD_SENSORS = 1500                            # HIL_SENSORs the peer takes on the pad (1 kHz)
ACCEPTED, DENIED = 0, 2                       # MAV_RESULT


def hil_rocket(tmp_path):
    """Write the bundled rocket, quiet IMU and magnetometer, command-only canopies."""
    data = yaml.safe_load((REPO / 'config' / 'default_rocket.yaml').read_text())
    for canopy in data['recovery']['canopies']:
        canopy['trigger'] = 'command'
        canopy.pop('altitude', None)
    imu = data.setdefault('sensors', {}).setdefault('imu', {})
    imu['accel'] = dict(QUIET)
    imu['gyro'] = dict(QUIET)
    data['sensors']['mag'] = {'field_ned': list(FIELD_NED), 'hard_iron_sigma': 0.0}
    path = tmp_path / 'hil_rocket.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def kill_all(sim, peer, listener):
    """Kill what a test left running (the node, the peer) and close the DDS listener."""
    if sim.alive():
        sim.proc.kill()
    if peer is not None and not peer.exited():
        peer.proc.kill()
    listener.close()


def test_hil_link_pad_stream_launch_and_parachute_via_mavlink(sim_install, ros_env, tmp_path):
    port = free_port(socket.SOCK_DGRAM)
    listener = Listener('mavlink_node_test_listener')
    listener.subscribe(String, 'events', EVENTS_QOS)
    listener.subscribe(Imu, 'imu/data_raw', SENSOR_QOS)
    listener.subscribe(DiagnosticArray, 'diagnostics', 100)
    sim = SimProcess(sim_install, ros_env, params={
        'config': hil_rocket(tmp_path), 'mode': 'realtime', 'seed': 5,
        'mavlink_url': f'udpout:127.0.0.1:{port}',
        'mavlink_sensor_rate': 0.0})       # one HIL_SENSOR per IMU sample (1 kHz)
    peer = None
    try:
        # the peer (the "autopilot") starts once DDS delivers, so that both hear the same
        # samples; until then the bridge's datagrams go nowhere (as before an autopilot boots)
        assert listener.wait_for('imu/data_raw', timeout=30.0) is not None, sim.output
        peer = PeerProcess(tmp_path, '--url', f'udpin:127.0.0.1:{port}', '--mode', 'hil',
                           '--sensors', str(PAD_SENSORS), '--seconds', '10', '--linger',
                           '1.2', '--max-wall', '40')
        peer.ready()
        obs = peer.result(timeout=60.0)
        assert sim.alive(), sim.output
        assert f'MAVLink HIL on udpout:127.0.0.1:{port}' in sim.output

        # HEARTBEAT from system 1: a rocket without autopilot, on the pad (custom_mode 0),
        # MAVLink 2; a later one in flight (custom_mode 2 powered .. 4 descent)
        beats = obs['heartbeat']
        assert beats and beats[0] == [9, 8, 0, 1, 3], beats[:3]
        assert 2 <= beats[-1][2] <= 4, beats

        # HIL_SENSOR on the pad: 1 kHz on the simulation clock, nothing lost on loopback
        pad = [r for r in obs['sensor'] if r[0] <= obs['pad_until_usec']]
        assert len(pad) >= PAD_SENSORS
        steps = [b[0] - a[0] for a, b in zip(pad, pad[1:])]
        assert min(steps) == 1000 and all(s % 1000 == 0 for s in steps)
        assert (pad[-1][0] - pad[0][0]) / 1000 + 1 == len(pad)      # no gaps
        g = normal_gravity(LAT, H)
        dcm, _ = dcm_bn_oracle(AZ, EL)
        want_acc = rotate(dcm, [0.0, 0.0, -g])
        for axis in range(3):
            assert mean(pad, 2 + axis) == pytest.approx(want_acc[axis], abs=0.06), axis
            assert abs(mean(pad, 5 + axis)) < 2e-3, axis
        field = rotate(dcm, FIELD_NED)
        mags = [r for r in pad if r[1] & 0x1C0]
        assert abs(len(mags) / len(pad) - 0.1) < 0.01              # 100 Hz of 1 kHz
        for axis in range(3):
            assert mean(mags, 8 + axis) == pytest.approx(field[axis] * 1e4, abs=2e-3), axis
        baros = [r for r in pad if r[1] & 0x200]
        assert abs(len(baros) / len(pad) - 0.05) < 0.01            # 50 Hz of 1 kHz
        atm = Atmosphere(H)
        assert mean(baros, 11) == pytest.approx(atm.pressure[0] / 100.0, abs=0.05)
        assert mean(baros, 12) == pytest.approx(H, abs=0.5)
        assert all(r[13] == 25.0 for r in pad)           # the IMU die temperature

        # HIL_GPS on the pad: 3D fix at the configured site, 10 Hz (mm above MSL, geoid 0)
        gps = [r for r in obs['gps'] if r[0] <= obs['pad_until_usec']]
        assert len(gps) >= 10 and all(r[1] == 3 for r in gps)
        assert mean(gps, 2) == pytest.approx(LAT * 1e7, abs=5 / 111e3 * 1e7)
        assert mean(gps, 3) == pytest.approx(LON * 1e7, abs=5 / 85e3 * 1e7)
        assert mean(gps, 4) == pytest.approx(H * 1000.0, abs=5000)

        # the same IMU samples on ROS (FLU) and on MAVLink (FRD), matched by time
        by_usec = {r[0]: r for r in obs['sensor']}
        matched = 0
        for _, m in listener.messages('imu/data_raw'):
            r = by_usec.get(round(stamp_seconds(m) * 1e6))
            if r is None:
                continue
            matched += 1
            a, w = m.linear_acceleration, m.angular_velocity
            assert [r[2], r[3], r[4]] == pytest.approx([a.x, -a.y, -a.z], rel=1e-6, abs=1e-6)
            assert [r[5], r[6], r[7]] == pytest.approx([w.x, -w.y, -w.z], rel=1e-6, abs=1e-6)
        assert matched >= 1000, matched

        # MAVLink commands: ACKs back, and their effects on the node's events topic
        hil = obs['hil']
        assert hil['arm'] == ACCEPTED and hil['launch'] == ACCEPTED, hil
        assert hil['rail_clear'], obs['statustext']
        assert hil['release_disabled'] == DENIED and hil['enable'] == ACCEPTED, hil
        assert hil['release'] == ACCEPTED and hil['deploy_text'], hil
        got = listener.wait_for('events', lambda m: '"deploy"' in m.data, timeout=10.0)
        assert got is not None, sim.output
        record = {e['event']: e for e in events(listener)}
        assert record['launch']['detail'] == 'command'
        assert 'ignition' in record and 'rail_clear' in record
        assert record['deploy']['detail'] == 'drogue'              # the next canopy
        assert record['deploy']['t'] >= record['rail_clear']['t']
        assert [e['event'] for e in events(listener)].count('deploy') == 1
        assert sim.wait_for_line("MAVLink: DO_PARACHUTE: parachute 'drogue' released")

        # diagnostics: the bridge's status and counters
        since = time.monotonic()
        diag = listener.wait_for('diagnostics', since=since, timeout=5.0)
        assert diag is not None
        status = [s for s in diag.status if s.name == 'sim: mavlink']
        assert status and status[0].level == bytes([0]) and status[0].message == 'connected'
        values = diagnostics_values(diag, 'sim: mavlink')
        assert values['launches'] == '1' and values['deploys'] == '1', values
        assert int(values['commands']) == 5 and int(values['acks_sent']) == 5, values
        assert int(values['hil_sensor_sent']) > PAD_SENSORS and values['aborted'] == '0'

        assert_stops_cleanly(sim)
    finally:
        kill_all(sim, peer, listener)


@pytest.fixture
def busy_tcp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.bind(('127.0.0.1', 0))
    s.listen(1)
    yield s.getsockname()[1]
    s.close()


@pytest.mark.parametrize('params,names', [
    ({'mavlink_url': 'bogus:1'}, ["mavlink_url = 'bogus:1'"]),
    ({'mavlink_url': 'udpout:127.0.0.1:70000'}, ['mavlink_url', 'outside 1..65535']),
    ({'mavlink_url': 'tcpin:127.0.0.1:PORT'}, ['mavlink_url', 'cannot bind']),
    ({'mavlink_url': 'udpout:127.0.0.1:14550', 'mavlink_on_timeout': 'never'},
     ["mavlink_on_timeout = 'never'", 'wait, freerun, abort']),
    ({'mavlink_url': 'udpout:127.0.0.1:14550', 'mavlink_system_id': 0},
     ['mavlink_system_id = 0', '1..255']),
    ({'mavlink_lockstep_timeout': 2}, ['mavlink_lockstep_timeout = 2', 'floating-point']),
    ({'mavlink_parachute_enabled': 3}, ['mavlink_parachute_enabled = 3', 'true or false']),
    ({'real_time_factor': 1000.0}, ['real_time_factor = 1000.0', 'outside 0.01..100']),
])
def test_bad_mavlink_parameters_exit_2_naming_them(sim_install, ros_env, busy_tcp_port,
                                                   params, names):
    params = {k: str(v).replace('PORT', str(busy_tcp_port)) for k, v in params.items()}
    sim = SimProcess(sim_install, ros_env, params=params)
    try:
        rc = sim.proc.wait(timeout=30.0)
        sim._reader.join(timeout=2.0)
    finally:
        if sim.alive():
            sim.proc.kill()
    assert rc == 2, sim.output
    line = sim.wait_for_line('sim: configuration error: <')
    assert line is not None, sim.output
    for text in names:
        assert text in line, line
    assert 'Traceback' not in sim.output, sim.output


# ------------------------------------------------------------ lockstep over TCP, fast mode
LOCKSTEP_ANSWERS = 300      # HIL_SENSORs the peer answers before its first silence
RESUMED_ANSWERS = 200       # and after it
SILENCE = 1.5               # wall seconds of each silence [s]
IMU_PERIOD_USEC = 1000      # bundled rocket: 1 kHz IMU, one HIL_SENSOR per IMU sample


def clock_seconds(msg):
    return msg.clock.sec + msg.clock.nanosec * 1e-9


def test_installed_node_runs_px4_lockstep_over_tcp_in_fast_mode(sim_install, ros_env, tmp_path):
    """
    The node as PX4's simulator: tcpin server, fast mode, lockstep 'auto'; the peer sets the pace.

    The peer (``mavlink_peer.py --mode mute --resume``) connects as PX4 does (HEARTBEAT, then a
    HIL_ACTUATOR_CONTROLS with the lockstep flag), answers LOCKSTEP_ANSWERS HIL_SENSORs, is
    silent SILENCE s, answers the pending one and RESUMED_ANSWERS more, is silent again. While
    it is silent exactly one HIL_SENSOR (the unanswered one) may arrive and ``/clock`` heard
    over DDS must stand at that sample's time (to the microsecond: the simulation waits at the
    unanswered sample); between the two silences it moves by (RESUMED_ANSWERS + 1) IMU
    periods exactly. The stalls (timeout 0.5 s, policy 'wait') are counted, not fatal.
    """
    port = free_port()
    listener = Listener('mavlink_lockstep_test_listener')
    listener.subscribe(Clock, '/clock', QoSProfile(
        depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT))
    listener.subscribe(DiagnosticArray, 'diagnostics', 100)
    sim = SimProcess(sim_install, ros_env, params={
        'mode': 'fast', 'seed': 5, 'mavlink_url': f'tcpin:127.0.0.1:{port}',
        'mavlink_lockstep': 'auto', 'mavlink_lockstep_timeout': 0.5,
        'mavlink_on_timeout': 'wait', 'mavlink_sensor_rate': 0.0})   # (PX4: test_px4_sitl)
    peer = None
    try:
        # fast mode free-runs until a peer engages lockstep: /clock runs ahead of the wall
        assert listener.wait_for('/clock', timeout=30.0) is not None, sim.output
        peer = PeerProcess(tmp_path, '--url', f'tcp:127.0.0.1:{port}', '--mode', 'mute',
                           '--hello', '--prime', '--sensors', str(LOCKSTEP_ANSWERS),
                           '--resume', str(RESUMED_ANSWERS), '--seconds', str(SILENCE),
                           '--max-wall', '20')
        peer.ready()
        obs = peer.result(timeout=40.0)
        assert sim.alive(), sim.output
        assert obs['sensors_answered'] == LOCKSTEP_ANSWERS, obs['sensors_answered']
        assert obs['sensors_resumed'] == RESUMED_ANSWERS, obs['sensors_resumed']
        times = [r[0] for r in obs['sensor']]
        assert all(b - a == IMU_PERIOD_USEC for a, b in zip(times, times[1:])), 'gap'

        frozen = []
        for t0, t1, pending in obs['silences']:
            # lockstep: the one sample awaiting its answer, nothing after it
            assert len(pending) == 1, pending
            heard = [clock_seconds(m) for arrived, m in listener.messages('/clock', since=t0)
                     if arrived <= t1]
            assert heard, 'no /clock during the silence'
            late = [clock_seconds(m) for arrived, m in listener.messages('/clock', since=t0)
                    if t0 + 0.3 <= arrived <= t1]
            # the simulation stands at the pending sample: never past it, and there at the end
            assert max(heard) == pytest.approx(pending[0] * 1e-6, abs=1e-6), (heard, pending)
            assert all(c == pytest.approx(pending[0] * 1e-6, abs=1e-6) for c in late), late
            frozen.append(pending[0])
        # N answers after the first sensor: the clock stops N IMU periods after it
        assert frozen[0] - times[0] == LOCKSTEP_ANSWERS * IMU_PERIOD_USEC, (frozen, times[0])
        assert frozen[1] - frozen[0] == (RESUMED_ANSWERS + 1) * IMU_PERIOD_USEC, frozen

        # the stalls were counted, lockstep engaged by the flag, the node still serves DDS
        diag = listener.wait_for('diagnostics', since=time.monotonic(), timeout=5.0)
        assert diag is not None, sim.output
        values = diagnostics_values(diag, 'sim: mavlink')
        assert int(values['lockstep_stalls']) >= 2, values
        assert int(values['lockstep_engagements']) >= 1, values
        assert int(values['lockstep_steps']) >= LOCKSTEP_ANSWERS + RESUMED_ANSWERS, values
        assert int(values['peer_heartbeats']) >= 1 and values['aborted'] == '0', values
        # the peer is gone: the node free-runs again, /clock moves on past the last pending
        after = listener.wait_for('/clock', lambda m: clock_seconds(m) > frozen[1] * 1e-6 + 0.5,
                                  timeout=10.0)
        assert after is not None, sim.output
        assert sim.alive(), sim.output
        assert_stops_cleanly(sim)
    finally:
        kill_all(sim, peer, listener)


@pytest.mark.parametrize('word', ['on', 'off'])
def test_lockstep_on_off_from_the_command_line(sim_install, ros_env, word):
    """``-p mavlink_lockstep:=on`` / ``:=off`` (YAML booleans to rcl) start the node."""
    sim = SimProcess(sim_install, ros_env, params={
        'mode': 'fast', 'mavlink_url': f'udpout:127.0.0.1:{free_port(socket.SOCK_DGRAM)}',
        'mavlink_lockstep': word})
    try:
        assert sim.wait_for_line('MAVLink HIL on udpout') is not None, sim.output
        assert sim.alive(), sim.output
        assert_stops_cleanly(sim)
    finally:
        if sim.alive():
            sim.proc.kill()
