"""
PX4 in the loop: the real PX4 SITL flies the rocket through the node and ``mavlink_bridge``.

The installed node (``mavlink_url``) and the standalone ``mavlink_bridge``, at the bridge's
defaults, with ``config/px4_rocket.params``.

PX4 (``test/px4_sitl.py``: a system install, else the kit beside the repository; skipped with
the reason when neither exists) connects to the simulator on TCP 4560 + its instance number as
it does to Gazebo (a free instance, so that other PX4 runs on the host do not meet this one).
A ground station on PX4's GCS link (pymavlink, UDP on loopback) asks for ALTITUDE,
arms PX4 on the pad (arming needs PX4's preflight checks to pass), launches the rocket with
MAV_CMD_DO_SET_ACTUATOR (Offboard Actuator Set 1 -> HIL_ACTUATOR_CONTROLS controls[4], the
bridge's ``launch_channel``) and, when PX4's own altitude estimate has dropped 10 m below
its maximum, releases the drogue the same way (set 2 -> controls[5], ``parachute_channel``;
the test rocket's drogue deploys on command only). So the avionics path runs from PX4's side
to the rocket, and the deployment follows PX4's estimate.

Checked, against the truth PX4 logs as ground truth from our HIL_STATE_QUATERNION (ULog via
pyulog) and against ALTITUDE over the GCS link:

- lockstep: no stall and no adaptation at the defaults (250 Hz HIL_SENSOR = PX4's 250 Hz
  integration); PX4's clock (ALTITUDE ``time_usec``, ULog) never jumps: consecutive
  ``vehicle_local_position`` samples at most 50 ms apart, ALTITUDE strictly increasing;
- PX4's height (``vehicle_local_position`` z, and ALTITUDE ``altitude_local``) minus the
  truth, with the offset on the pad removed: pad 1 m; boost, coast and the apogee (+-2 s)
  5 m; descent 10 m. Why: PX4's EKF takes GNSS height as its reference (EKF2_HGT_REF), and
  the simulated receiver's vertical error is Gauss-Markov with sigma 3 m (300 s); measured
  here 0.2 m on the pad, 0.5-1.2 m in the boost, 0.4-2.4 m in coast and at apogee, 2.9-4 m
  in the descent. The pad offset itself is within 3 m;
- where PX4 thinks the nose points (body x axis) within 5 deg of the truth from the pad
  through apogee (measured 2-3 deg). The roll about the nose is reported, not bounded: it
  integrates the gyro's roll-axis errors over the spin (measured 1.4-20 deg by seed);
- the touchdown: PX4's EKF never flags a bad vertical accelerometer (it did when the
  velocity vanished at the ground with no force in the accelerometer);
- the launch and the drogue came from PX4's outputs (the bridge's counters / the node's
  log and ``events`` topic), the drogue within 4 s after the true apogee.

Wall time: one flight is 15 s on the pad and a 40 s flight of PX4's clock: 40-110 s of wall
time on a loaded 2-core machine (timeout 420 s each). (A lower test rocket, 296 m instead of
605 m, saved some 10 s a flight but doubled the nose-direction error near apogee, 3.3-3.9 deg
against the 5 deg bound: the slow rocket pitches over faster there.) Each test takes a free
PX4 instance (its own ports and lock) and always stops PX4.
"""
import json
import math
import re
import subprocess
import time

from conftest import executable
import numpy as np
import px4_sitl
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from test_node_common import assert_stops_cleanly, events, Listener, REPO, SimProcess
import yaml

pytestmark = pytest.mark.skipif(px4_sitl.skip_reason() is not None,
                                reason=px4_sitl.skip_reason() or '')

ROCKET = REPO / 'test' / 'data' / 'px4_rocket.yaml'
LAUNCH_CHANNEL = 4          # PWM_MAIN_FUNC5 301 in config/px4_rocket.params
PARACHUTE_CHANNEL = 5       # PWM_MAIN_FUNC6 302
APOGEE_DROP = 10.0          # [m] below PX4's maximum altitude: release the drogue
BOUNDS = {'pad': 1.0, 'boost': 5.0, 'coast': 5.0, 'apogee': 5.0, 'descent': 10.0}   # [m]
ATTITUDE_BOUND = 5.0        # [deg] nose direction, pad to apogee
MAX_WALL = 360.0            # [s] for one flight
# [s of PX4's clock] on the pad before the launch (PX4 is ready after about 3 s; its heading
# needs some 10 s more to settle)
LAUNCH_AFTER = 15.0
# [s of PX4's clock] PX4 arms at about 4 s; not armed by this time, it will not be (a failed
# preflight check), and the flight ends there instead of at MAX_WALL
ARM_WITHIN = 60.0
# sensor noise seed of both flights: its accelerometer turn-on biases (-0.06, 0.04, -0.02 m/s^2)
# are well inside PX4's arming check (High Accelerometer Bias: an EKF bias estimate beyond 0.75
# EKF2_ABL_LIM = 0.3 m/s^2 plus 3 sigma); seed 3's -0.33 m/s^2 made arming a race against the
# EKF's bias variance (denied for good once it had shrunk: the flight never started)
SEED = 6
EVENTS_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)


def px4_time(gcs):
    """Return PX4's clock [s] (the lockstep simulation clock) from the last ALTITUDE."""
    with gcs.lock:
        return gcs.altitudes[-1][1] * 1e-6 if gcs.altitudes else 0.0


def fly(gcs, px4, landed, max_wall=MAX_WALL, after=0.0):
    """
    Ground-station side of one flight; return what it saw (wall times, PX4 altitudes).

    Arms PX4 as soon as it accepts (retrying every 2 s), launches once it is armed and
    PX4's clock is past LAUNCH_AFTER (its heading has settled by then, as on a real pad),
    releases the drogue 10 m below PX4's maximum height, until ``landed()`` (or max_wall, or
    PX4 not armed by ARM_WITHIN of its clock: ``seen['preflight']`` then says why) and then
    ``after`` more seconds of PX4's clock (at most 30 s of wall time).
    """
    t0 = time.monotonic()
    seen = {'armed_at': None, 'launch_sent': None, 'deploy_sent': None, 'arm_attempts': 0}
    next_request = next_arm = next_report = 0.0
    top = -math.inf
    while time.monotonic() - t0 < max_wall and px4.alive() and not landed():
        now = time.monotonic()
        if seen['armed_at'] is None and px4_time(gcs) > ARM_WITHIN:
            seen['preflight'] = sorted(set(re.findall(r'Preflight Fail: [^\n]*', px4.output())))
            break
        if seen['launch_sent'] is None and now >= next_request:
            gcs.request_altitude(20.0)            # repeated until the flight starts
            next_request = now + 2.0
        if seen['armed_at'] is None:
            if gcs.armed:
                seen['armed_at'] = now
            elif now >= next_arm:
                gcs.arm()
                seen['arm_attempts'] += 1
                next_arm = now + 2.0
        elif seen['launch_sent'] is None and now >= seen['armed_at'] + 1.0 and \
                px4_time(gcs) >= LAUNCH_AFTER:
            gcs.set_actuators(1.0, -1.0)          # set 1: ignition; set 2: parachute off
            seen['launch_sent'] = now
        elif seen['launch_sent'] is not None and seen['deploy_sent'] is None:
            with gcs.lock:
                alts = [a for w, _, a in gcs.altitudes if w > seen['launch_sent']]
            if alts:
                top = max(top, max(alts))
                if top > 100.0 and alts[-1] < top - APOGEE_DROP:
                    gcs.set_actuators(1.0, 1.0)   # release the drogue
                    seen['deploy_sent'] = now
                    seen['px4_top'] = top
        if now >= next_report:
            next_report = now + 10.0
            print(f'[px4 e2e] wall {now - t0:5.1f} s, PX4 clock {px4_time(gcs):6.1f} s, '
                  f'armed {gcs.armed}, launch {seen["launch_sent"] is not None}, deploy '
                  f'{seen["deploy_sent"] is not None}', flush=True)
        time.sleep(0.02)
    t_landed = px4_time(gcs)
    end = time.monotonic() + 30.0
    while after > 0.0 and px4_time(gcs) < t_landed + after and time.monotonic() < end:
        time.sleep(0.05)
    seen['wall'] = time.monotonic() - t0
    return seen


def ulog_series(path):
    """Return {topic: data dict} of the ULog topics the checks need (pyulog)."""
    from pyulog import ULog
    names = ['vehicle_local_position', 'vehicle_local_position_groundtruth',
             'vehicle_attitude', 'vehicle_attitude_groundtruth', 'estimator_status_flags']
    log = ULog(str(path), names)
    return {d.name: d.data for d in log.data_list if d.multi_id == 0}


def phases(ev):
    """Return {phase: (t0, t1)} [s of clock time] from the flight's events."""
    t = {e['name']: e['t'] for e in ev}
    return {'pad': (t['ignition'] - 8.0, t['ignition'] - 0.5),
            'boost': (t['ignition'], t['burnout'] + 0.5),
            'coast': (t['burnout'] + 0.5, t['apogee'] - 2.0),
            'apogee': (t['apogee'] - 2.0, t['apogee'] + 2.0),
            'descent': (t['apogee'] + 2.0, t['landing'])}


def check_px4_estimate(ulog, gcs, ev):
    """Assert PX4's height and attitude against the truth per phase; return the errors."""
    pos = ulog['vehicle_local_position']
    gt = ulog['vehicle_local_position_groundtruth']
    te = pos['timestamp'] / 1e6
    tg = gt['timestamp'] / 1e6
    h_ekf = -pos['z']
    h_true = np.interp(te, tg, -gt['z'])
    span = phases(ev)
    pad = (te >= span['pad'][0]) & (te < span['pad'][1])
    assert pad.sum() > 100, 'PX4 logged too little on the pad'
    offset = float(np.median(h_ekf[pad] - h_true[pad]))
    assert abs(offset) < 3.0, offset
    errors = {}
    for name, (a, b) in span.items():
        m = (te >= a) & (te < b)
        assert m.sum() > 10, name
        errors[name] = float(np.abs(h_ekf[m] - h_true[m] - offset).max())
    over = {k: v for k, v in errors.items() if v > BOUNDS[k]}
    assert not over, f'PX4 height error beyond the bounds {BOUNDS}: {errors}'
    # no time jump in PX4's clock, and it covered the whole flight
    flying = te[(te >= span['pad'][0]) & (te <= span['descent'][1])]
    assert np.diff(flying).max() < 0.05, np.diff(flying).max()
    assert flying[-1] > span['descent'][1] - 0.5
    # the same estimate over the GCS link: ALTITUDE altitude_local at PX4's time_usec
    with gcs.lock:
        alt = np.array([(t * 1e-6, a) for _, t, a in gcs.altitudes])
    ta = alt[:, 0]
    assert np.all(np.diff(ta) > 0), 'ALTITUDE time_usec not increasing'
    m = (ta >= span['boost'][0]) & (ta < span['descent'][1])
    assert m.sum() > 100
    gcs_err = np.abs(alt[m, 1] - np.interp(ta[m], tg, -gt['z']) - offset)
    assert gcs_err.max() < BOUNDS['descent'], gcs_err.max()
    errors['gcs_max'] = float(gcs_err.max())
    # attitude from the pad to apogee
    att = ulog['vehicle_attitude']
    agt = ulog['vehicle_attitude_groundtruth']
    ta = att['timestamp'] / 1e6
    q = np.array([att[f'q[{i}]'] for i in range(4)]).T
    # the nearest truth sample (200 Hz; q and -q are one attitude, so no interpolation)
    tq = agt['timestamp'] / 1e6
    k = np.clip(np.searchsorted(tq, ta), 1, len(tq) - 1)
    k -= (ta - tq[k - 1]) < (tq[k] - ta)
    qt = np.array([agt[f'q[{i}]'][k] for i in range(4)]).T
    q /= np.linalg.norm(q, axis=1)[:, None]
    qt /= np.linalg.norm(qt, axis=1)[:, None]
    m = (ta >= span['pad'][0]) & (ta < span['apogee'][0] + 2.0)
    # where the nose points (the body x axis in NED): what a rocket's avionics steer and
    # judge by; and the whole attitude (including the roll about the nose, reported only)
    nose = np.degrees(np.arccos(np.clip(np.sum(nose_axis(q) * nose_axis(qt), axis=1),
                                        -1.0, 1.0)))
    whole = np.degrees(2.0 * np.arccos(np.clip(np.abs(np.sum(q * qt, axis=1)), 0.0, 1.0)))
    errors['nose_deg'] = float(nose[m].max())
    errors['attitude_deg'] = float(whole[m].max())
    assert errors['nose_deg'] < ATTITUDE_BOUND, errors
    # the touchdown is felt (the IMU's impact pulse): PX4's EKF never flagged a bad vertical
    # accelerometer, through the landing and after it (it did when the velocity just vanished)
    flags = ulog['estimator_status_flags']
    tf = flags['timestamp'] / 1e6
    assert tf[-1] > span['descent'][1] + 0.5, 'the ULog ends before the touchdown'
    assert not flags['fs_bad_acc_vertical'].any(), tf[flags['fs_bad_acc_vertical'] > 0][:5]
    return errors


def nose_axis(q):
    """Return the body x axis in NED of Hamilton quaternions (w, x, y, z) [N x 4]."""
    w, x, y, z = q.T
    return np.array([1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z),
                     2.0 * (x * z - w * y)]).T


def check_commands(seen, ev):
    """Assert the GCS armed PX4 before the launch and PX4's outputs launched and deployed."""
    assert seen['launch_sent'] is not None and seen['deploy_sent'] is not None, seen
    # PX4 armed (its preflight checks passed) before the launch was sent
    assert seen['armed_at'] is not None and seen['armed_at'] < seen['launch_sent'], seen
    names = [e['name'] for e in ev]
    assert names.count('launch') == 1 and 'landing' in names, names
    t = {e['name']: e['t'] for e in ev}
    deploys = [e for e in ev if e['name'] == 'deploy']
    assert [d['detail'] for d in deploys] == ['drogue', 'main'], deploys
    # the drogue (command only) followed PX4's estimate: shortly after the true apogee
    assert t['apogee'] < deploys[0]['t'] < t['apogee'] + 4.0, (t, deploys)


@pytest.fixture
def instance():
    """Return a PX4 instance number nothing else on this host uses (ports 4560 + N, ...)."""
    return px4_sitl.free_instance()


@pytest.fixture
def px4(tmp_path, instance):
    """PX4 SITL with config/px4_rocket.params in a fresh work folder; always stopped."""
    p = px4_sitl.Px4(tmp_path / 'px4', px4_sitl.read_params(), instance=instance)
    yield p
    p.stop()


@pytest.fixture
def gcs(instance):
    g = px4_sitl.Gcs(instance=instance)
    yield g
    g.close()


def wait_connected(px4, timeout=30.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if 'Simulator connected' in px4.output():
            return True
        time.sleep(0.1)
    return False


@pytest.mark.timeout(420)
def test_px4_flies_the_rocket_through_the_standalone_bridge(sim_install, ros_env, tmp_path,
                                                            instance, gcs):
    out = tmp_path / 'bridge.json'
    err = tmp_path / 'bridge.err'
    bridge = subprocess.Popen(
        [str(executable(sim_install, 'mavlink_bridge')), '--url',
         f'tcpin:127.0.0.1:{px4_sitl.SIM_PORT + instance}',
         '--speed', '0', '--config', str(ROCKET), '--ignition', 'pad', '--seed', str(SEED),
         '--linger', '3', '--json', '--set', f'launch_channel={LAUNCH_CHANNEL}',
         '--set', f'parachute_channel={PARACHUTE_CHANNEL}'],
        env=ros_env, stdout=open(out, 'w'), stderr=open(err, 'w'))
    px4 = None
    try:
        # the simulator listens before PX4 connects
        end = time.monotonic() + 30.0
        while 'waiting for a peer' not in err.read_text() and bridge.poll() is None and \
                time.monotonic() < end:
            time.sleep(0.05)
        px4 = px4_sitl.Px4(tmp_path / 'px4', px4_sitl.read_params(), instance=instance)
        assert wait_connected(px4), px4.output()
        seen = fly(gcs, px4, landed=lambda: bridge.poll() is not None)
        assert seen['armed_at'] is not None, f'PX4 did not arm: {seen}'
        rc = bridge.wait(timeout=30.0)
    finally:
        if bridge.poll() is None:
            bridge.kill()
            bridge.wait()
        if px4 is not None:
            px4.stop()
    log = err.read_text()
    assert rc == 0, log[-3000:]
    result = json.loads(out.read_text())
    assert result['reason'] == 'landed', result
    c = result['counters']
    # lockstep at the defaults: no stall, nothing to adapt, every HIL_SENSOR answered
    assert c['lockstep_stalls'] == 0 and c['lockstep_adaptations'] == 0, c
    assert c['lockstep_steps'] >= c['hil_sensor_sent'] - 600, c    # the free-running start
    assert c['message_interval_set'] >= 1, c     # PX4's HIL_STATE_QUATERNION request
    assert c['launches'] == 1 and c['deploys'] == 1, c             # both from PX4's outputs
    assert 'actuator channel: launch' in log and "parachute 'drogue' released" in log
    check_commands(seen, result['events'])
    errors = check_px4_estimate(ulog_series(px4.ulogs()[-1]), gcs, result['events'])
    print('PX4 height errors [m] (standalone bridge):', errors, 'wall', seen['wall'])


@pytest.mark.timeout(420)
def test_px4_flies_the_rocket_through_the_installed_node(sim_install, ros_env, tmp_path, px4,
                                                         gcs):
    # the node publishes every IMU sample on ROS: a 250 Hz IMU (one per HIL_SENSOR) keeps
    # the lockstep flight quick on a loaded machine (the standalone test flies the 1 kHz one)
    rocket = yaml.safe_load(ROCKET.read_text())
    rocket['sensors']['imu']['rate'] = 250.0
    path = tmp_path / 'px4_rocket_250.yaml'
    path.write_text(yaml.safe_dump(rocket))
    listener = Listener('px4_sitl_test_listener')
    listener.subscribe(String, 'events', EVENTS_QOS)
    sim = SimProcess(sim_install, ros_env, params={
        'config': str(path), 'mode': 'fast', 'seed': SEED,
        # keep stepping after the landing (fast mode would idle): PX4's clock is the sim's,
        # and its log must run past the touchdown
        'after_landing': 'continue',
        'mavlink_url': f'tcpin:127.0.0.1:{px4.sim_port}',
        'mavlink_launch_channel': LAUNCH_CHANNEL,
        'mavlink_parachute_channel': PARACHUTE_CHANNEL})
    try:
        assert wait_connected(px4, timeout=60.0), px4.output() + sim.output
        seen = fly(gcs, px4, landed=lambda: any(e.get('event') == 'landing'
                                                for e in events(listener)), after=2.0)
        assert seen['armed_at'] is not None, f'PX4 did not arm: {seen}'
        ev = events(listener)
        assert sim.alive(), sim.output
        assert_stops_cleanly(sim)
    finally:
        if sim.alive():
            sim.proc.kill()
        listener.close()
        px4.stop()
    out = sim.output
    assert 'lockstep stall' not in out, out[-3000:]
    assert 'MAVLink lockstep engaged' in out
    assert 'actuator channel: launch' in out and "parachute 'drogue' released" in out, out
    # the node's events: 'stamp' is the simulation clock (PX4's time, ULog timestamps)
    ev = [{'name': e['event'], 't': e['stamp'], 'detail': e.get('detail')} for e in ev
          if 'event' in e and 'stamp' in e]
    check_commands(seen, ev)
    errors = check_px4_estimate(ulog_series(px4.ulogs()[-1]), gcs, ev)
    print('PX4 height errors [m] (node):', errors, 'wall', seen['wall'])


def test_px4_params_file_is_complete_and_accepted(px4):
    """Every setting of config/px4_rocket.params exists in PX4 and takes the file's value."""
    params = px4_sitl.read_params()
    for name in ('IMU_INTEG_RATE', 'EKF2_GPS_DELAY', 'FD_FAIL_P', 'FD_FAIL_R', 'EKF2_VEL_LIM',
                 'COM_DISARM_PRFLT', 'COM_DISARM_LAND', 'PWM_MAIN_FUNC5', 'PWM_MAIN_FUNC6'):
        assert name in params, name
    end = time.monotonic() + 30.0
    while 'Waiting for simulator' not in px4.output() and time.monotonic() < end:
        time.sleep(0.1)
    for name, value in params.items():
        text = px4.shell('param', 'show', name)
        line = [x for x in text.splitlines() if f' {name} ' in f' {x} ' and ':' in x]
        assert line, (name, text)
        got = float(line[0].rsplit(':', 1)[1])
        assert got == pytest.approx(float(value)), (name, got, value)
