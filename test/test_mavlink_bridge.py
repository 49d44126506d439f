"""
The MAVLink HIL bridge against a peer in a separate process, over real loopback sockets.

The peer (``test/mavlink_peer.py``) decodes with pymavlink's mavutil, independently of the
bridge's own parser. The bridge runs here on a real ``Simulation`` of a small rocket (apogee
~180 m, drogue at apogee, main by command, landing ~25 s) with the IMU at PX4's 250 Hz.

Oracles and tolerances:

- pad specific force: WGS84 normal gravity (Somigliana, free-air corrected), rotated by the
  launcher's azimuth / elevation with pymavlink's Quaternion; 0.06 m/s^2: the model uses
  central gravity plus the centrifugal term, which differs from normal gravity by up to
  ~0.03 m/s^2 in size and ~0.1 deg in direction (J2 is not modelled); the IMU errors other
  than white noise are switched off in this config, so noise averages out (< 0.01 m/s^2);
- pad pressure / temperature: the ``ambiance`` package's US 1976 atmosphere at the pad
  height; 0.05 hPa / 0.05 degC (1.2 Pa noise, 1 Pa steps, averaged);
- magnetic field: the configured NED field rotated to the body (pymavlink Quaternion),
  0.002 gauss (0.3 uT noise per sample, 0.15 uT steps, averaged; hard iron off);
- GNSS: the configured pad position; 5 m (1.5 m / 3 m sigma per sample, averaged);
- in flight: MAVLink fields against each other (GPS vd vs truth vz, pressure vs altitude)
  and against the Flight's own events (apogee height, one 'main' deployment).
"""
import json
import math
from pathlib import Path
import socket
import subprocess
import sys
import time

from ambiance import Atmosphere
from forrocket_ros.config.yaml_reader import config_from_mapping
from forrocket_ros.constants import G0
from forrocket_ros.mavlink import encode
from forrocket_ros.mavlink.bridge import BridgeParams, MavlinkBridge
from forrocket_ros.mavlink.link import Link
from forrocket_ros.simulation.loop import Simulation
from pymavlink.quaternion import QuaternionBase
import pytest
from test_mavlink_link import free_port
import yaml

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
PEER = HERE / 'mavlink_peer.py'
MARK = 'PEER_RESULT '

LAT, LON, H = 40.138, 139.987, 20.0
AZ, EL = 120.0, 80.0
FIELD_NED = (30.0e-6, -4.0e-6, 35.0e-6)
GEOID = 36.7
EPOCH = 1_700_000_000.0
QUIET = {'turn_on_bias_sigma': 0.0, 'bias_sigma': 0.0, 'scale_factor_sigma': 0.0,
         'random_walk': 0.0}


def rocket(ignition=0.5, throttleable=False):
    """Return the test rocket as a config mapping (project YAML schema)."""
    engine = {'thrust_curve': {'time': [0.0, 0.05, 1.0, 1.05],
                               'thrust': [300.0, 300.0, 300.0, 0.0]}}
    if throttleable:
        engine.update(throttleable=True, min_throttle=0.2)
    return {
        'name': 'mavlink-test-rocket',
        'launch': {'latitude_deg': LAT, 'longitude_deg': LON, 'height': H,
                   'azimuth_deg': AZ, 'elevation_deg': EL, 'rail_length': 2.0,
                   'ignition_time': ignition},
        'vehicle': {'diameter': 0.1, 'length': 1.5, 'mass': {'inert': 4.0, 'propellant': 1.0},
                    'x_cg': {'full': 0.8, 'empty': 0.85},
                    'inertia': {'roll': 0.01, 'pitch': 1.0, 'yaw': 1.0},
                    'aero': {'ca': 0.5, 'cn_alpha': 10.0, 'x_cp': 0.5, 'cl_delta': 0.0,
                             'clp': -0.5, 'cmq': -2.0}},
        'engine': engine,
        'recovery': {'canopies': [{'name': 'drogue', 'cd_s': 0.1, 'trigger': 'apogee'},
                                  {'name': 'main', 'cd_s': 0.5, 'trigger': 'command'}]},
        'sensors': {'imu': {'rate': 250.0, 'accel': dict(QUIET), 'gyro': dict(QUIET)},
                    'mag': {'field_ned': list(FIELD_NED), 'hard_iron_sigma': 0.0}},
    }


def simulation(**kw):
    return Simulation(config_from_mapping(rocket(**kw), '<test rocket>'), seed=3,
                      truth_rate=0.0, iip_rate=0.0)


class PeerProcess:
    """``test/mavlink_peer.py`` in its own process; stdout to a file (it can be large)."""

    def __init__(self, tmp_path, *args):
        self.out_path = tmp_path / f'peer-{time.monotonic_ns()}.out'
        self.out = open(self.out_path, 'w')
        self.proc = subprocess.Popen([sys.executable, str(PEER), *args], stdout=self.out,
                                     stderr=subprocess.PIPE, text=True, cwd=REPO)

    def ready(self, timeout=20.0):
        """Wait for the peer's READY line on stderr (it has connected / bound)."""
        end = time.monotonic() + timeout
        line = self.proc.stderr.readline()
        assert line.strip() == 'READY' and time.monotonic() < end, line

    def result(self, timeout=60.0):
        try:
            self.proc.wait(timeout=timeout)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
            self.out.close()
        err = self.proc.stderr.read()
        self.proc.stderr.close()
        assert self.proc.returncode == 0, err[-3000:]
        lines = [ln for ln in self.out_path.read_text().splitlines() if ln.startswith(MARK)]
        assert lines, 'peer printed no result'
        return json.loads(lines[-1][len(MARK):])

    def exited(self):
        return self.proc.poll() is not None


def deadline(seconds):
    end = time.monotonic() + seconds
    return lambda: time.monotonic() > end


def mean(rows, i):
    return sum(r[i] for r in rows) / len(rows)


def normal_gravity(lat_deg, h):
    """WGS84 normal gravity [m/s^2] (Somigliana) with the free-air gradient."""
    s2 = math.sin(math.radians(lat_deg)) ** 2
    g = 9.7803253359 * (1 + 0.00193185265241 * s2) / math.sqrt(1 - 0.00669437999013 * s2)
    return g - 3.086e-6 * h


def dcm_bn_oracle(az_deg, el_deg, roll_deg=0.0):
    """C^BN from pymavlink's QuaternionBase (its dcm is body -> NED; transpose it)."""
    q = QuaternionBase([math.radians(roll_deg), math.radians(el_deg), math.radians(az_deg)])
    r = q.dcm
    return [[float(r[j][i]) for j in range(3)] for i in range(3)], list(q.q)


def by_time_state(states):
    return {s[0]: s for s in states}


def rotate(m, v):
    return [sum(m[i][k] * v[k] for k in range(3)) for i in range(3)]


# ---------------------------------------------------------------------------------- pad, UDP
def test_pad_stream_over_udp_matches_the_pad(tmp_path):
    """Bridge udpout -> peer udpin: every sensor field on the pad, and a command back."""
    port = free_port(socket.SOCK_DGRAM)
    peer = PeerProcess(tmp_path, '--url', f'udpin:127.0.0.1:{port}', '--mode', 'listen',
                       '--sensors', '600', '--seconds', '15', '--command-after')
    peer.ready()
    sim = simulation(ignition=None)                  # stays on the pad
    params = BridgeParams(geoid_separation=GEOID, epoch_offset=EPOCH)
    bridge = MavlinkBridge(f'udpout:127.0.0.1:{port}', sim, params)
    try:
        reason = bridge.run(real_time_factor=4.0, stop=peer.exited, duration=12.0)
        obs = peer.result()
    finally:
        bridge.close()
    assert reason in ('stopped', 'duration')
    sensors = obs['sensor']
    assert len(sensors) >= 500

    # HEARTBEAT: a rocket with no autopilot, on the pad
    assert obs['heartbeat'] and obs['heartbeat'][0][:3] == [9, 8, 0]
    # time_usec: simulation time, IMU period 4000 us, strictly increasing
    steps = {b[0] - a[0] for a, b in zip(sensors, sensors[1:])}
    assert min(steps) > 0 and all(s % 4000 == 0 for s in steps)
    # fields_updated: accel+gyro always; baro (9, 11, 12) every 5th, mag (6-8) every 5th/2
    bits = [r[1] for r in sensors]
    assert all(b & 0x3F == 0x3F for b in bits) and not any(b & (1 << 10) for b in bits)
    n_baro = sum(1 for b in bits if b & 0x1A00 == 0x1A00)
    n_mag = sum(1 for b in bits if b & 0x1C0 == 0x1C0)
    assert abs(n_baro / len(bits) - 50.0 / 250.0) < 0.02
    assert abs(n_mag / len(bits) - 100.0 / 250.0) < 0.02
    assert all(b & ~0x1BFF == 0 for b in bits)

    # accelerometer: reaction to gravity in FRD, computed from the launcher angles
    g = normal_gravity(LAT, H)
    dcm, q_oracle = dcm_bn_oracle(AZ, EL)
    expected = rotate(dcm, [0.0, 0.0, -g])
    assert expected[0] == pytest.approx(g * math.sin(math.radians(EL)))
    for axis in range(3):
        assert mean(sensors, 2 + axis) == pytest.approx(expected[axis], abs=0.06), axis
        assert abs(mean(sensors, 5 + axis)) < 2e-3            # gyro: Earth rate only
    # magnetometer [gauss], barometer [hPa, m, degC]
    field = rotate(dcm, FIELD_NED)
    mags = [r for r in sensors if r[1] & 0x1C0]
    for axis in range(3):
        assert mean(mags, 8 + axis) == pytest.approx(field[axis] * 1e4, abs=2e-3), axis
    baros = [r for r in sensors if r[1] & 0x200]
    atm = Atmosphere(H)
    assert mean(baros, 11) == pytest.approx(atm.pressure[0] / 100.0, abs=0.05)
    assert mean(baros, 12) == pytest.approx(H, abs=0.5)
    # the one temperature field carries the IMU die temperature (PX4 applies it to every
    # sensor of the message); the air temperature goes to ROS only
    assert all(r[13] == sim.config.sensors.imu.temperature for r in sensors)
    assert atm.temperature_in_celsius[0] < 20.0

    # HIL_GPS: degE7, mm above MSL (ellipsoid - geoid), UTC = epoch + sim time
    gps = obs['gps']
    assert len(gps) >= 10 and all(r[1] == 3 for r in gps)
    assert mean(gps, 2) == pytest.approx(LAT * 1e7, abs=5 / 111e3 * 1e7)
    assert mean(gps, 3) == pytest.approx(LON * 1e7, abs=5 / 85e3 * 1e7)
    assert mean(gps, 4) == pytest.approx((H - GEOID) * 1000.0, abs=5000)
    assert all(r[5] == 150 and r[6] == 300 and r[12] == 12 for r in gps)   # cm, sats
    assert all(abs(r[8]) < 100 and abs(r[10]) < 100 for r in gps)        # ~0 cm/s
    assert all(r[0] >= EPOCH * 1e6 for r in gps)
    assert all(abs(r[0] - EPOCH * 1e6 - k * 1e5) < 5e5 for k, r in enumerate(gps[:1]))
    assert all(st[0] >= EPOCH * 1e6 for st in obs['system_time'])
    assert all(r[0] < 1e9 for r in sensors)                   # sensor clock: sim time

    # HIL_STATE_QUATERNION: attitude, position, specific force [mG]
    states = obs['state']
    assert len(states) >= 50
    s = states[-1]
    sign = 1.0 if q_oracle[0] * s[1] >= 0 else -1.0
    assert [sign * x for x in s[1:5]] == pytest.approx(q_oracle, abs=1e-4)
    assert s[8] == round(LAT * 1e7) and s[9] == round(LON * 1e7)
    assert s[10] == round((H - GEOID) * 1000.0)
    assert s[11:14] == [0, 0, 0]
    for axis in range(3):
        assert s[16 + axis] == pytest.approx(expected[axis] / G0 * 1000.0, abs=7)

    # a command back over the same UDP socket
    assert obs['enable'] == 0                                  # ACCEPTED
    assert bridge.commands.parachute_enabled


# --------------------------------------------------------------------- lockstep flight, TCP
def test_lockstep_flight_to_landing_with_parachute_command(tmp_path):
    port = free_port()
    sim = simulation()
    bridge = MavlinkBridge(f'tcpin:127.0.0.1:{port}', sim, BridgeParams())
    peer = PeerProcess(tmp_path, '--url', f'tcp:127.0.0.1:{port}', '--mode', 'lockstep',
                       '--parachute', '--probe-every', '400', '--probe-delay', '0.03',
                       '--after-landing', '25')
    try:
        assert bridge.wait_for_peer(timeout=20.0)
        reason = bridge.run(linger=0.5, stop=deadline(60.0))
        obs = peer.result()
    finally:
        bridge.close()
    c = bridge.counters_snapshot()
    assert reason == 'landed' and sim.landed

    # lockstep: never a second HIL_SENSOR before the answer; every step answered
    assert obs['violations'] == 0
    sensors = obs['sensor']
    assert c['lockstep_engagements'] == 1 and c['lockstep_stalls'] == 0
    # every answer arrived; all but those to the free-running start (sent before the first
    # answer came back) were lockstep steps
    assert c['actuator_controls'] == obs['answers'] == len(sensors)
    assert c['lockstep_steps'] + c['stale_controls'] + c['unawaited_controls'] == obs['answers']
    assert c['lockstep_steps'] >= 0.97 * len(sensors)
    t = [r[0] for r in sensors]
    assert all(b - a == 4000 for a, b in zip(t, t[1:])), 'a gap or repeat in time_usec'

    # DO_PARACHUTE: DENIED while disabled, enable, release, retransmission, unsupported
    assert obs['parachute'] == {'release_disabled': 2, 'enable': 0, 'release': 0,
                                'release_retransmitted': 0, 'unsupported': 3}
    deploys = [e for e in sim.flight.events if e.name == 'deploy']
    assert [e.detail for e in deploys] == ['drogue', 'main']    # main once, by command
    assert c['deploys'] == 1 and c['retransmissions'] == 1
    assert c['acks_sent'] == 5 and c['handler_errors'] == 0

    # flight signs and units: FRD accel, NED velocities, pressure vs altitude
    states = obs['state']
    apogee = next(e for e in sim.flight.events if e.name == 'apogee')
    alt_max = max(s[10] for s in states)
    # 50 Hz truth samples around apogee: alt error <= g dt^2 / 8 = 0.5 mm, 1 mm rounding
    assert alt_max == pytest.approx(apogee.height * 1000.0, abs=5)
    t_apogee = apogee.t * 1e6
    climbing = [s for s in states if 1.2e6 < s[0] < t_apogee - 1e6]
    falling = [s for s in states if t_apogee + 1e6 < s[0] < t_apogee + 8e6]
    assert climbing and all(s[13] < 0 for s in climbing)        # vz cm/s, NED: up < 0
    assert falling and all(s[13] > 0 for s in falling)
    alts = [s[10] for s in climbing]
    assert all(b > a for a, b in zip(alts, alts[1:]))
    boost = [r for r in sensors if 0.8e6 < r[0] < 1.5e6]
    # thrust 300 N on ~5 kg: specific force along the nose ~ 55-62 m/s^2, body x
    assert min(r[2] for r in boost) > 40.0 and max(abs(r[3]) for r in boost) < 5.0
    # coasting at 20-40 m/s: drag alone, the accelerometer reads a small negative x, equal
    # to the truth's specific force (HIL_STATE_QUATERNION mG); 0.03 m/s^2 = 4x the noise of
    # the mean of ~250 samples (0.1 m/s^2 each) plus the 0.5 mG rounding
    window = [r for r in sensors if 2.0e6 <= r[0] < 3.0e6 and r[0] in by_time_state(states)]
    sensed = mean(window, 2)
    truth_x = sum(by_time_state(states)[r[0]][16] for r in window) / len(window) * G0 / 1000
    assert sensed < -0.1 and sensed == pytest.approx(truth_x, abs=0.03)
    # barometer: pressure falls as the altitude rises, and matches the 1976 atmosphere
    by_time = {s[0]: s for s in states}
    pairs = [(r[11], by_time[r[0]][10]) for r in sensors if r[1] & 0x200 and r[0] in by_time]
    assert len(pairs) > 100
    top = max(pairs, key=lambda p: p[1])
    assert top[0] == pytest.approx(Atmosphere(top[1] / 1000.0).pressure[0] / 100.0, abs=0.3)
    low = min(pairs, key=lambda p: p[1])
    assert low[0] > top[0] + 15.0                               # ~20 hPa over 180 m
    # GNSS velocity down vs truth vz at the measurement time (within 1 m/s noise + lag)
    gps = [r for r in obs['gps'] if r[1] == 3]
    matched = [(r[10], by_time[r[0]][13]) for r in gps if r[0] in by_time]
    assert len(matched) > 50
    assert all(abs(vd - vz) < 100 for vd, vz in matched)        # cm/s
    assert any(vd < -3000 for vd, _ in matched) and any(vd > 500 for vd, _ in matched)
    assert 'landing' in ' '.join(obs['statustext'])


# -------------------------------------------------------------- garbage, vanish, reconnect
def test_garbage_and_reconnect_are_survived_and_counted(tmp_path):
    port = free_port()
    sim = simulation()
    params = BridgeParams(parachute_enabled=True)       # a bad-CRC release must not deploy
    bridge = MavlinkBridge(f'tcpin:127.0.0.1:{port}', sim, params)
    peer = PeerProcess(tmp_path, '--url', f'tcp:127.0.0.1:{port}', '--mode', 'abuse',
                       '--sensors', '1500', '--max-wall', '30')
    timeout = deadline(40.0)
    try:
        assert bridge.wait_for_peer(timeout=20.0)
        # free-running while the peer is away may reach the landing: keep the clock going
        # (the vehicle sits on the ground) until the peer is done
        reason = bridge.run(until_landed=False, stop=lambda: peer.exited() or timeout())
        obs = peer.result()
    finally:
        bridge.close()
    c = bridge.counters_snapshot()
    assert reason == 'stopped' and not timeout()
    assert c['garbage_bytes'] >= obs['sent_bad']['garbage'] // 2
    assert c['crc_errors'] >= 1 and c['unknown_messages'] >= obs['sent_bad']['unknown']
    assert c['truncated_frames'] + c['crc_errors'] >= obs['sent_bad']['truncated']
    assert c['connects'] >= 2 and c['disconnects'] >= 2
    assert c['lockstep_engagements'] >= 2 and c['lockstep_disengagements'] >= 2
    assert c['handler_errors'] == 0 and c['deploys'] == 0 and c['commands'] == 0
    # only the automatic drogue (if apogee was reached): the bad-CRC release did nothing
    assert [e.detail for e in sim.flight.events if e.name == 'deploy'] in ([], ['drogue'])
    # after the reconnection the stream went on from where it was, in lockstep
    assert obs['time_after_reconnect'] > obs['time_before_drop']
    assert obs['violations'] == 0 and obs['connects'] == 2


# ---------------------------------------------------------------------------- stall policy
@pytest.mark.parametrize('policy', ['freerun', 'abort', 'wait'])
def test_lockstep_stall_policy(tmp_path, policy):
    port = free_port()
    sim = simulation()
    params = BridgeParams(lockstep_timeout=0.25, on_timeout=policy)
    bridge = MavlinkBridge(f'tcpin:127.0.0.1:{port}', sim, params)
    peer = PeerProcess(tmp_path, '--url', f'tcp:127.0.0.1:{port}', '--mode', 'mute',
                       '--sensors', '100', '--seconds', '1.2', '--prime')
    try:
        assert bridge.wait_for_peer(timeout=20.0)
        end = time.monotonic() + 10.0
        while not bridge.lockstep_engaged and time.monotonic() < end:
            bridge.poll(0.05)                 # primed: lockstep from the first HIL_SENSOR
        if policy == 'wait':
            end = time.monotonic() + 0.9
            while time.monotonic() < end:
                bridge.advance_to(sim.t + 0.1, wall_budget=0.1)
            stuck = sim.t
            assert bridge.waiting and bridge.counters['lockstep_stalls'] >= 2
            reason = bridge.run(duration=1.0, stop=deadline(30.0))
        else:
            reason = bridge.run(duration=2.0, stop=deadline(30.0))
        obs = peer.result()
    finally:
        bridge.close()
    c = bridge.counters_snapshot()
    assert c['lockstep_stalls'] >= 1
    if policy == 'freerun':
        assert reason == 'duration' and c['lockstep_disengagements'] >= 1
        assert obs['sensors_while_silent'] > 50               # it went on without answers
    elif policy == 'abort':
        assert reason == 'aborted' and bridge.aborted
        assert obs['sensors_while_silent'] == 1               # stopped at the unanswered one
        assert sim.t == pytest.approx(100 / 250.0)            # the 101st sample, t = 0.4 s
    else:
        assert stuck == pytest.approx(100 / 250.0) and obs['sensors_while_silent'] == 1
        assert reason == 'duration'          # the peer left: disconnect -> free-running


# ------------------------------------------------------ commands and channels, in-process
def test_commands_arm_launch_and_parachute_rules():
    """COMMAND_LONG handling on a real simulation waiting on the pad (no transport)."""
    sim = simulation(ignition=None)
    bridge = MavlinkBridge(f'udpin:127.0.0.1:{free_port(socket.SOCK_DGRAM)}', sim)
    try:
        h = bridge.commands

        def cmd(command, p1=0.0, p2=0.0, confirmation=0):
            return encode.Command(command, (p1, p2, 0.0, 0.0, 0.0, 0.0, 0.0), confirmation,
                                  1, 1, 255, 190)

        assert h.handle(cmd(300)) == 2                          # MISSION_START, not armed
        assert h.handle(cmd(400, 7.0)) == 2                     # ARM with a bad value
        assert h.handle(cmd(400, 1.0)) == 0                     # arm the ignition
        assert h.handle(cmd(208, 1.0)) == 0                     # parachute enable
        assert h.handle(cmd(208, 2.0, 1.0)) == 4                # before launch: FAILED
        assert h.handle(cmd(300)) == 0 and sim.phase != 'pad'   # launch accepted ...
        assert h.handle(cmd(300, confirmation=1)) == 0          # ... retransmission
        assert h.handle(cmd(300)) == 4                          # new launch: refused
        bridge.advance_to(3.0)
        assert sim.phase != 'pad'
        assert h.handle(cmd(208, 2.0, 3.0)) == 2                # no third canopy
        assert h.handle(cmd(208, 2.0, 2.5)) == 2                # not an index
        assert h.handle(cmd(208, 2.0, 2.0)) == 0                # main, explicitly
        assert h.handle(cmd(208, 2.0, 2.0)) == 0                # already out: no 2nd deploy
        assert h.handle(cmd(208, 2.0, 0.0)) == 0                # next = drogue
        assert h.handle(cmd(208, 2.0, 0.0)) == 2                # nothing left
        assert h.handle(cmd(208, 0.0)) == 0 and not h.parachute_enabled
        assert h.handle(cmd(208, 9.0)) == 2
        assert h.handle(cmd(511)) == 3                          # anything else: UNSUPPORTED
        bridge.advance_to(3.5)
        deploys = [e.detail for e in sim.flight.events if e.name == 'deploy']
        assert deploys == ['main', 'drogue'] and bridge.counters['deploys'] == 2
    finally:
        bridge.close()


def test_actuator_channels_launch_and_throttle_over_udp():
    port = free_port(socket.SOCK_DGRAM)
    sim = simulation(ignition=None, throttleable=True)
    params = BridgeParams(launch_channel=3, throttle_channel=0, parachute_channel=5,
                          lockstep='off')
    bridge = MavlinkBridge(f'udpin:127.0.0.1:{port}', sim, params)
    ap = Link(f'udpout:127.0.0.1:{port}')
    from pymavlink.dialects.v20 import common as mavlink

    def controls(values, armed):
        c = [0.0] * 16
        for k, v in values.items():
            c[k] = v
        mode = mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0
        ap.send(mavlink.MAVLink_hil_actuator_controls_message(0, c, mode, 0))
        end = time.monotonic() + 2.0
        n = bridge.counters['actuator_controls']
        while bridge.counters['actuator_controls'] == n and time.monotonic() < end:
            bridge.poll(0.02)

    try:
        controls({3: 1.0, 0: 1.0}, armed=False)                 # not armed: nothing
        assert sim.phase == 'pad' and bridge.counters['launches'] == 0
        controls({3: 0.0, 0: 1.0}, armed=True)
        controls({3: 1.0, 0: 1.0}, armed=True)                  # rising edge, armed
        assert bridge.counters['launches'] == 1
        bridge.advance_to(0.5)
        assert sim.phase == 'powered'
        controls({3: 1.0, 0: 0.5}, armed=True)
        assert bridge.counters['throttle_set'] == 1
        bridge.advance_to(0.6)
        throttle = [e for e in sim.flight.events if e.name == 'throttle']
        assert throttle and throttle[-1].value == pytest.approx(0.5)
        controls({3: 1.0, 0: 0.5, 5: 0.9}, armed=True)          # parachute channel
        assert bridge.counters['deploys'] == 1
    finally:
        ap.close()
        bridge.close()


def test_bridge_params_validation_names_the_key():
    p = BridgeParams.from_mapping({'mavlink_lockstep': 'on', 'mavlink_state_rate': 10},
                                  '<ros parameter>', prefix='mavlink_')
    assert p.lockstep == 'on' and p.state_rate == 10.0
    for mapping, words in [({'lockstep': 'sometimes'}, 'lockstep'),
                           ({'on_timeout': 'panic'}, 'on_timeout'),
                           ({'throttle_channel': 16}, 'throttle_channel'),
                           ({'state_rate': math.nan}, 'state_rate'),
                           ({'lockstep_timeout': 0.0}, 'lockstep_timeout'),
                           ({'parachute_enabled': 'yes'}, 'parachute_enabled'),
                           ({'sysid': 1}, 'unknown')]:
        with pytest.raises(Exception) as err:
            BridgeParams.from_mapping(mapping, '<test>')
        assert words in str(err.value) and '<test>' in str(err.value)


# ------------------------------------------------------------------------------------- CLI
def test_cli_streams_without_ros(tmp_path):
    cfg = tmp_path / 'rocket.yaml'
    cfg.write_text(yaml.safe_dump(rocket()))
    port = free_port(socket.SOCK_DGRAM)
    peer = PeerProcess(tmp_path, '--url', f'udpin:127.0.0.1:{port}', '--mode', 'listen',
                       '--seconds', '6', '--sensors', '400')
    peer.ready()
    run = subprocess.run(
        [sys.executable, '-m', 'forrocket_ros.cli.mavlink_bridge', '--url',
         f'udpout:127.0.0.1:{port}', '--config', str(cfg), '--speed', '2', '--duration',
         '2.0', '--json', '--quiet', '--set', 'state_rate=10'],
        cwd=REPO, capture_output=True, text=True, timeout=60)
    obs = peer.result()
    assert run.returncode == 0, run.stderr[-2000:]
    summary = json.loads(run.stdout.strip().splitlines()[-1])
    assert summary['reason'] == 'duration'
    assert summary['counters']['hil_sensor_sent'] == 501        # 0 .. 2 s at 250 Hz
    assert summary['counters']['hil_state_sent'] == 21          # 10 Hz
    assert len(obs['sensor']) >= 400
    assert obs['heartbeat'][0][:2] == [9, 8]


@pytest.mark.parametrize('args, words', [
    (['--url', 'tcpin:127.0.0.1:99999'], "'tcpin:127.0.0.1:99999'"),
    (['--set', 'on_timeout=later'], 'on_timeout'),
    (['--ignition', 'soon'], '--ignition'),
])
def test_cli_bad_arguments_exit_2_with_the_value(args, words):
    run = subprocess.run([sys.executable, '-m', 'forrocket_ros.cli.mavlink_bridge', *args],
                         cwd=REPO, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert words in run.stderr and 'Traceback' not in run.stderr


# ------------------------------------------------------------------------ node-style driving
def test_bridge_advance_to_is_a_drop_in_for_the_simulation():
    """The node steps output by output: through the bridge it must see the same outputs."""
    kw = {'seed': 5, 'truth_rate': 50.0, 'iip_rate': 2.0}
    config = config_from_mapping(rocket(), '<test rocket>')
    plain = Simulation(config, **kw)
    bridged = Simulation(config, **kw)
    bridge = MavlinkBridge(f'udpout:127.0.0.1:{free_port(socket.SOCK_DGRAM)}', bridged,
                           BridgeParams(state_rate=10.0))
    try:
        a, b = [], []
        while plain.t < 3.0:
            a += plain.advance_to(plain.next_time())
            b += bridge.advance_to(bridged.next_time(), wall_budget=0.05)
        assert len(a) == len(b) > 1000
        assert [(o.stamp, type(o.item).__name__) for o in a] == \
            [(o.stamp, type(o.item).__name__) for o in b]
        assert a[-1].item == b[-1].item and bridged.t == plain.t
        c = bridge.counters_snapshot()
        assert c['hil_sensor_sent'] == sum(1 for o in b if type(o.item).__name__ ==
                                           'ImuSample')
        assert c['hil_state_sent'] == 31                          # 0 .. 3 s at 10 Hz
    finally:
        bridge.close()
