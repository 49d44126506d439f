"""
Stage commands over MAVLink: DO_SET_ACTUATOR, the stage channels, a multi-stage HIL stream.

The vehicle is config/two_stage_rocket.yaml (booster + sustainer, avionics in the sustainer)
with lower sensor rates (``test_simulation_stages.two_stage``) so a flight takes seconds; for
the command tests the separation and the sustainer's ignition wait for a command and the
sustainer carries a 1.5 kg fairing to jettison. Everything goes over real loopback sockets
to a real ``MavlinkBridge`` around a real ``Simulation``: a ground station in this process
built on pymavlink's own encoder and parser (not the bridge's ``link`` code), and
``test/mavlink_peer.py`` in its own process (mavutil) as a lockstep autopilot.

Oracles: the documented mapping (docs/MAVLINK.md, "Stages") for the COMMAND_ACK results;
the Simulation's own refusal reasons and events (checked against the core in
test_simulation_stages.py / test_staging.py) for what was carried out; for HIL_SENSOR after
the separation, the sustainer body's truth pressure (US 1976, test_atmosphere.py) within 4
barometer noise sigmas plus its resolution plus 1.5 times the port's first-order lag at the
climb rate (tau rho g v_up), as in test_simulation_stages.py, where the two bodies'
pressures differ by more than 4 times that bound (the reading is then over 3 bounds from the
booster's).
"""
import json
import logging
import math
import socket
import subprocess
import sys
import time

from forrocket_ros.config.yaml_reader import config_from_mapping
from forrocket_ros.core.state import Event, Truth
from forrocket_ros.errors import ConfigError
from forrocket_ros.mavlink.bridge import BridgeParams, MavlinkBridge, ros_parameters
from forrocket_ros.simulation.loop import BodyTruth, Simulation
from pymavlink.dialects.v20 import common as mavlink
import pytest
from test_mavlink_bridge import deadline, PeerProcess, REPO, rocket
from test_mavlink_link import free_port
from test_simulation_stages import two_stage

N = math.nan
INT32_MAX = 2 ** 31 - 1
DO_SET_ACTUATOR = 187
DENIED, FAILED, ACCEPTED = 2, 4, 0
LOG = 'test.mavlink_stages'


def by_command(data, ignition_time=None):
    """Separation and sustainer ignition by command, a fairing on the sustainer."""
    data['stages'][0]['separation'] = {'trigger': 'command'}
    data['stages'][1]['ignition'] = {'trigger': 'command'}
    data['stages'][1]['jettison'] = [{'name': 'fairing', 'mass': 1.5}]
    del data['stages'][1]['despin_time']
    data['launch']['ignition_time'] = ignition_time


def actuators(*values, index=0.0):
    """Return param1..param7 of DO_SET_ACTUATOR: actuator values (NaN after them), set."""
    values = list(values) + [N] * (6 - len(values))
    return tuple(values) + (index,)


class Gcs:
    """A ground station in this process: pymavlink's own encoder and parser, over UDP."""

    def __init__(self, bridge, port, sim):
        self.bridge = bridge
        self.sim = sim
        self.addr = ('127.0.0.1', port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(('127.0.0.1', 0))
        self.sock.setblocking(False)
        self.mav = mavlink.MAVLink(None, srcSystem=245, srcComponent=190)
        self.acks = []
        self.texts = []            # (severity, text) of every STATUSTEXT
        self.sent = 0
        self.events = []           # every Event out of the bridge
        self.outputs = []
        self.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
        end = time.monotonic() + 5.0
        while not bridge.link.connected and time.monotonic() < end:
            bridge.poll(0.01)
        assert bridge.link.connected

    def send(self, msg):
        self.sock.sendto(msg.pack(self.mav), self.addr)

    def read(self):
        while True:
            try:
                data = self.sock.recv(65536)
            except BlockingIOError:
                return
            for msg in self.mav.parse_buffer(data) or []:
                if msg.get_type() == 'COMMAND_ACK':
                    self.acks.append((msg.command, msg.result))
                elif msg.get_type() == 'STATUSTEXT':
                    self.texts.append((msg.severity, msg.text))

    def command(self, params, confirmation=0, kind='long', command=DO_SET_ACTUATOR):
        """Send one command; return the result of the COMMAND_ACK that answers it."""
        p = params
        if kind == 'long':
            msg = mavlink.MAVLink_command_long_message(1, 1, command, confirmation, *p)
        else:
            msg = mavlink.MAVLink_command_int_message(1, 1, 0, command, 0, 0, p[0], p[1],
                                                      p[2], p[3], int(p[4]), int(p[5]), p[6])
        n = len(self.acks)
        self.send(msg)
        self.sent += 1
        end = time.monotonic() + 5.0
        while len(self.acks) == n and time.monotonic() < end:
            self.bridge.poll(0.01)
            self.read()
        assert len(self.acks) == n + 1, f'no COMMAND_ACK for {command} {params}'
        assert self.acks[-1][0] == command
        return self.acks[-1][1]

    def fly_to(self, t):
        """Advance the bridge to clock time t [s] in small steps, reading what it sends."""
        while self.sim.t < t - 1e-9:
            out = self.bridge.advance_to(min(t, self.sim.t + 0.2))
            self.outputs += out
            self.events += [o.item for o in out if type(o.item) is Event]
            self.read()

    def finish(self):
        """Read the rest; every command sent must have had exactly one COMMAND_ACK."""
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            self.bridge.poll(0.02)
            self.read()
        assert len(self.acks) == self.sent == self.bridge.counters['acks_sent']
        self.sock.close()


def bridge_for(sim, **params):
    port = free_port(socket.SOCK_DGRAM)
    bridge = MavlinkBridge(f'udpin:127.0.0.1:{port}', sim,
                           BridgeParams(lockstep='off', sensor_rate=0.0, state_rate=0.0,
                                        **params), logging.getLogger(LOG))
    return bridge, Gcs(bridge, port, sim)


def named(events, body, name):
    return [e for e in events if e.body == body and e.name == name]


def warnings(caplog):
    return [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]


# --------------------------------------------------------------- DO_SET_ACTUATOR: DENIED
DENIED_CASES = [
    (actuators(1.0, index=1.0), 'long', 'param7 (actuator set) = 1.0: only set 0'),
    (actuators(1.0, index=N), 'long', 'param7 (actuator set) = nan'),
    (actuators(1.5), 'long', 'param1 (actuator 1) = 1.5: expected -1..1'),
    (actuators(N, -1.25), 'long', 'param2 (actuator 2) = -1.25: expected -1..1'),
    (actuators(N, N, math.inf), 'long', 'param3 (actuator 3) = inf'),
    (actuators(N, N, N, -math.inf), 'long', 'param4 (actuator 4) = -inf'),
    (actuators(N, N, N, N, 1.0), 'long', 'param5 (actuator 5) = 1.0: reserved'),
    (actuators(1.0, N, N, N, N, 0.75), 'long', 'param6 (actuator 6) = 0.75: reserved'),
    (actuators(), 'long', '= nan, nan, nan, nan: nothing requested'),
    (actuators(0.5, -1.0, 0.0, 0.25), 'long', '= 0.5, -1.0, 0.0, 0.25: nothing requested'),
    # COMMAND_INT: actuators 5, 6 in x, y scaled by 1e7, INT32_MAX = no change
    (actuators(N, N, N, N, 1.0e7, INT32_MAX), 'int', 'param5 (actuator 5) = 1.0: reserved'),
    (actuators(1.0, N, N, N, INT32_MAX, 2.0e7), 'int', 'param6 (actuator 6) = 2.0: expected'),
]


def test_do_set_actuator_bad_parameters_are_denied_with_the_value(tmp_path, caplog):
    caplog.set_level(logging.INFO, logger=LOG)
    sim = Simulation(two_stage(tmp_path, by_command), seed=1, truth_rate=0.0, iip_rate=0.0,
                     ignition_time=None)
    bridge, gcs = bridge_for(sim)
    try:
        for params, kind, words in DENIED_CASES:
            caplog.clear()
            assert gcs.command(params, kind=kind) == DENIED, words
            assert any(words in w and 'COMMAND_LONG 187 DENIED' in w
                       for w in warnings(caplog)), (words, warnings(caplog))
        gcs.fly_to(0.5)
        gcs.finish()
    finally:
        bridge.close()
    c = bridge.counters_snapshot()
    assert c['denied_params'] == len(DENIED_CASES) and c['commands'] == len(DENIED_CASES)
    assert c['stage_actions'] == c['stage_refused'] == c['handler_errors'] == 0
    # nothing was attempted: no refusal event, still the stack on the pad
    assert gcs.events == [] and sim.phase == 'pad'
    assert [name for name, _ in sim.bodies] == ['booster']


# ------------------------------------------------------ DO_SET_ACTUATOR: FAILED, ACCEPTED
def test_do_set_actuator_carries_out_the_stage_commands_with_acks(tmp_path, caplog):
    caplog.set_level(logging.INFO, logger=LOG)
    sim = Simulation(two_stage(tmp_path, by_command), seed=1, truth_rate=0.0, iip_rate=0.0,
                     ignition_time=None)
    bridge, gcs = bridge_for(sim)
    results = []

    def command(params, want, reason=None, **kw):
        caplog.clear()
        result = gcs.command(params, **kw)
        results.append(result)
        assert result == want, (params, result, want, warnings(caplog))
        if reason is not None:
            assert any(reason in w for w in warnings(caplog)), (reason, warnings(caplog))

    try:
        gcs.fly_to(0.5)
        separate, ignite = actuators(1.0), actuators(N, 1.0)
        command(separate, FAILED, 'DO_SET_ACTUATOR separate refused: on the pad')
        assert gcs.command((1.0,) + (0.0,) * 6, command=400) == ACCEPTED   # arm
        assert gcs.command((0.0,) * 7, command=300) == ACCEPTED            # launch now
        gcs.fly_to(2.0)
        command(separate, FAILED, 'before burnout')           # burnout at T+5.3 s = 5.8 s
        command(ignite, FAILED, 'no stage has separated yet')
        assert sim.carrier_name == 'booster'
        gcs.fly_to(7.0)
        command(separate, ACCEPTED)
        assert sim.carrier_name == 'sustainer' and len(sim.bodies) == 2
        actions = bridge.counters['stage_actions']
        command(separate, ACCEPTED, confirmation=1)           # retransmission: not again
        assert bridge.counters['stage_actions'] == actions
        assert bridge.counters['retransmissions'] == 1
        command(separate, FAILED, 'every stage has separated already')     # a new one
        gcs.fly_to(7.5)
        command(ignite, ACCEPTED)
        command(ignite, ACCEPTED, confirmation=1)             # (its NaN params match)
        assert bridge.counters['retransmissions'] == 2
        gcs.fly_to(8.0)
        # 1 and 4 requested: the refused separation stops it before the despin
        roll = sim.truth().omega_b[0]
        command(actuators(1.0, N, N, 1.0), FAILED, 'every stage has separated already')
        assert sim.truth().omega_b[0] == roll != 0.0
        mass = sim.truth().mass
        command(actuators(N, N, 1.0, 1.0), ACCEPTED)          # jettison, then despin
        assert mass - sim.truth().mass == pytest.approx(1.5, abs=1e-9)
        assert sim.truth().omega_b[0] == 0.0
        command(actuators(N, N, 1.0, N, INT32_MAX, INT32_MAX), FAILED,
                'every mass of sustainer is jettisoned already (fairing)', kind='int')
        command(actuators(N, N, N, 0.9), FAILED, 'already despun')
        gcs.fly_to(8.5)
        gcs.finish()
    finally:
        bridge.close()
    assert results == [FAILED, FAILED, FAILED, ACCEPTED, ACCEPTED, FAILED, ACCEPTED,
                       ACCEPTED, FAILED, ACCEPTED, FAILED, FAILED]
    events = gcs.events
    sep, = named(events, 'booster', 'separation')        # (flight times = clock times)
    assert sep.t == pytest.approx(7.0, abs=1e-9) and sep.detail == 'command'
    ign, = named(events, 'sustainer', 'ignition')
    assert ign.t == pytest.approx(7.5, abs=1e-9) and ign.detail == 'command'
    jet, = named(events, 'sustainer', 'jettison')
    assert (jet.t, jet.detail, jet.value) == (pytest.approx(8.0, abs=1e-9), 'fairing', 1.5)
    despin, = named(events, 'sustainer', 'despin')
    assert despin.t == jet.t and despin.detail == 'command' and despin.value != 0.0
    # every refusal is an event on the carrying body, with the reason
    rejected = [(e.body, e.detail) for e in events if e.name == 'command_rejected']
    assert rejected == [
        ('booster', 'MAVLink DO_SET_ACTUATOR separate: on the pad, before launch'),
        ('booster', 'MAVLink DO_SET_ACTUATOR separate: before burnout of the stage below '
                    '(the config forbids it: before_burnout false)'),
        ('booster', 'MAVLink DO_SET_ACTUATOR ignite: no stage has separated yet (the stack '
                    'ignites with the launch command)'),
        ('sustainer', 'MAVLink DO_SET_ACTUATOR separate: every stage has separated already'),
        ('sustainer', 'MAVLink DO_SET_ACTUATOR separate: every stage has separated already'),
        ('sustainer', 'MAVLink DO_SET_ACTUATOR jettison: every mass of sustainer is '
                      'jettisoned already (fairing)'),
        ('sustainer', 'MAVLink DO_SET_ACTUATOR despin: already despun'),
    ]
    c = bridge.counters_snapshot()
    assert c['stage_actions'] == 4 and c['stage_refused'] == 7 and c['handler_errors'] == 0
    # STATUSTEXT names the body, within its 50 characters; refusals are warnings
    texts = [t for _, t in gcs.texts]
    assert any(t.startswith('booster separation command t=7.00s h=') for t in texts), texts
    assert any(t.startswith('sustainer ignition command t=7.50s h=') for t in texts), texts
    assert 'sustainer jettison fairing t=8.00s' in ' | '.join(texts)
    warned = [t for s, t in gcs.texts if s == mavlink.MAV_SEVERITY_WARNING]
    assert len(warned) == 7 and warned[0] == \
        'booster command_rejected MAVLink DO_SET_ACTUATOR separate: on the pad'[:50]
    assert all(len(t) <= 50 for t in texts)


def test_a_single_stage_vehicle_fails_separate_with_the_reason(caplog):
    caplog.set_level(logging.INFO, logger=LOG)
    sim = Simulation(config_from_mapping(rocket(), '<test rocket>'), seed=3, truth_rate=0.0,
                     iip_rate=0.0)
    bridge, gcs = bridge_for(sim)
    try:
        gcs.fly_to(2.0)                                       # coasting (burnout 1.55 s)
        assert gcs.command(actuators(1.0)) == FAILED
        assert 'MAVLink: DO_SET_ACTUATOR separate refused: a single-stage vehicle has no ' \
               'stage to separate' in warnings(caplog)
        assert gcs.command(actuators(N, 1.0)) == FAILED       # its motor lit on the pad
        assert gcs.command(actuators(N, N, 1.0)) == FAILED
        assert 'MAVLink: DO_SET_ACTUATOR jettison refused: the vehicle has no mass to ' \
               'jettison' in warnings(caplog)
        assert gcs.command(actuators(N, N, N, 1.0)) == ACCEPTED   # any body can despin
        gcs.fly_to(2.5)
        gcs.finish()
    finally:
        bridge.close()
    rejected = [e for e in gcs.events if e.name == 'command_rejected']
    assert [e.body for e in rejected] == ['', '', '']
    assert rejected[0].detail == 'MAVLink DO_SET_ACTUATOR separate: a single-stage vehicle ' \
                                 'has no stage to separate'
    assert rejected[1].detail == 'MAVLink DO_SET_ACTUATOR ignite: already ignited'
    assert named(gcs.events, '', 'despin')[0].t == pytest.approx(2.0, abs=1e-9)
    # STATUSTEXT of a single-stage vehicle: no body name in front
    assert any(t.startswith('command_rejected MAVLink DO_SET_ACTUATOR sep')
               for _, t in gcs.texts), gcs.texts


# -------------------------------------------------------------- parachutes of two bodies
def test_only_the_carrying_bodys_deployments_count(tmp_path):
    """The booster's 'drogue' out does not make DO_PARACHUTE skip the sustainer's 'drogue'."""
    def same_names(data):
        data['stages'][0]['recovery']['canopies'][0]['name'] = 'drogue'
    sim = Simulation(two_stage(tmp_path, same_names), seed=1, truth_rate=0.0, iip_rate=0.0)
    bridge, gcs = bridge_for(sim, parachute_enabled=True)
    try:
        while not named(gcs.events, 'booster', 'deploy') and sim.t < 60.0:
            gcs.fly_to(sim.t + 0.5)                   # the booster's drogue at its apogee
        assert sim.carrier_name == 'sustainer' and tuple(sim.canopies) == ('drogue', 'main')
        assert not named(gcs.events, 'sustainer', 'deploy')
        release_next, release_drogue = (2.0, 0.0) + (0.0,) * 5, (2.0, 1.0) + (0.0,) * 5
        assert gcs.command(release_next, command=208) == ACCEPTED     # the sustainer's
        t_drogue = sim.t
        assert gcs.command(release_drogue, command=208) == ACCEPTED   # out: not twice
        assert gcs.command(release_next, command=208) == ACCEPTED     # main
        assert gcs.command(release_next, command=208) == DENIED       # nothing left
        gcs.fly_to(sim.t + 0.1)
        gcs.finish()
    finally:
        bridge.close()
    assert [e.detail for e in named(gcs.events, 'booster', 'deploy')] == ['drogue']
    deploys = named(gcs.events, 'sustainer', 'deploy')
    assert [e.detail for e in deploys] == ['drogue', 'main']
    assert deploys[0].t == pytest.approx(t_drogue - sim.epoch, abs=1e-9)
    assert bridge.commands.deployed == ['drogue', 'main'] and bridge.counters['deploys'] == 2


# ------------------------------------------- stage channels in lockstep, the HIL stream
SEP, IGN, JET, DESPIN = 6, 7, 8, 9
SCRIPT = [            # [t [s], {channel: value}, armed] of the autopilot's answers
    [0.0, {}, True],
    [5.6, {SEP: 1.0}, False],         # after burnout, but disarmed: nothing happens
    [6.0, {}, True],
    [7.0, {SEP: 1.0}, True],          # rising edge, armed: separate (once, it stays high)
    [7.5, {SEP: 1.0, IGN: 1.0}, True],
    [7.6, {IGN: 1.0, JET: 0.9}, True],
    [7.7, {SEP: 1.0, IGN: 1.0, JET: 0.9}, True],      # a second separation: refused
    [9.0, {SEP: 1.0, IGN: 1.0, JET: 0.9, DESPIN: 0.6}, True],
]
UNTIL = 14.0


def test_stage_channels_in_lockstep_and_the_sustainers_sensors(tmp_path):
    cfg = two_stage(tmp_path, lambda d: by_command(d, ignition_time=0.0))
    sim = Simulation(cfg, seed=4, truth_rate=100.0, iip_rate=0.0)    # truth = IMU instants
    port = free_port()
    params = BridgeParams(sensor_rate=0.0, state_rate=0.0, separation_channel=SEP,
                          ignite_channel=IGN, jettison_channel=JET, despin_channel=DESPIN)
    bridge = MavlinkBridge(f'tcpin:127.0.0.1:{port}', sim, params, logging.getLogger(LOG))
    peer = PeerProcess(tmp_path, '--url', f'tcp:127.0.0.1:{port}', '--mode', 'script',
                       '--prime', '--script', json.dumps(SCRIPT), '--until', str(UNTIL),
                       '--linger', '0.3', '--max-wall', '60')
    timeout = deadline(60.0)
    out = []
    try:
        assert bridge.wait_for_peer(timeout=20.0)
        while not bridge.lockstep_engaged and not timeout():
            bridge.poll(0.05)                 # primed: lockstep from the first HIL_SENSOR
        while sim.t < UNTIL - 1e-9 and not timeout() and not peer.exited():
            out += bridge.advance_to(sim.next_time(), wall_budget=0.25)
        obs = peer.result()
    finally:
        bridge.close()
    assert sim.t == pytest.approx(UNTIL) and not timeout()
    c = bridge.counters_snapshot()
    assert c['lockstep_stalls'] == 0 and c['handler_errors'] == 0
    events = [o.item for o in out if type(o.item) is Event]
    # each action exactly at the sample whose answer raised its channel, once
    sep, = named(events, 'booster', 'separation')
    assert sep.t == pytest.approx(7.0, abs=1e-9) and sep.detail == 'command'
    ign, = named(events, 'sustainer', 'ignition')
    assert ign.t == pytest.approx(7.5, abs=1e-9) and ign.detail == 'command'
    jet, = named(events, 'sustainer', 'jettison')
    assert jet.t == pytest.approx(7.6, abs=1e-9) and jet.detail == 'fairing'
    despin, = named(events, 'sustainer', 'despin')
    assert despin.t == pytest.approx(9.0, abs=1e-9)
    rejected, = [e for e in events if e.name == 'command_rejected']
    assert rejected.t == pytest.approx(7.7, abs=1e-9) and rejected.body == 'sustainer'
    assert rejected.detail == 'MAVLink separation_channel separate: every stage has ' \
                              'separated already'
    assert c['stage_actions'] == 4 and c['stage_refused'] == 1
    assert any(t.startswith('booster separation command t=7.00s h=')
               for t in obs['statustext']), obs['statustext']

    # HIL_SENSOR after the separation: the sustainer's barometer, not the booster's
    truth = {round(o.stamp * 1e6): o.item for o in out if type(o.item) is Truth}
    booster = {round(o.stamp * 1e6): o.item.truth for o in out
               if type(o.item) is BodyTruth and o.item.body == 'booster'}
    b = cfg.sensors.baro
    checked = 0
    for row in obs['sensor']:
        t_us, bits, pressure_hpa = row[0], row[1], row[11]
        if not bits & 0x200 or t_us < 7.05e6:
            continue
        sus, boo = truth[t_us], booster[t_us]
        lag = b.time_constant * sus.density * 9.81 * abs(sus.vel_enu[2])
        bound = 4.0 * b.noise + b.resolution + 1.5 * lag
        if abs(sus.mach - 1.0) < 3 * b.transonic.half_width or \
                abs(sus.pressure - boo.pressure) < 4.0 * bound:
            continue          # (near Mach 1: the static-port error; too close to tell)
        assert abs(pressure_hpa * 100.0 - sus.pressure) < bound, (t_us, pressure_hpa)
        assert abs(pressure_hpa * 100.0 - boo.pressure) > 3.0 * bound
        checked += 1
    assert checked >= 40
    assert obs['violations'] == 0


# ------------------------------------------------------------------------------ settings
def test_stage_channel_settings_are_validated_and_declared():
    p = BridgeParams.from_mapping({'mavlink_separation_channel': 6,
                                   'mavlink_stage_threshold': 0.2}, '<ros parameter>',
                                  prefix='mavlink_')
    assert p.separation_channel == 6 and p.stage_threshold == 0.2 and p.despin_channel == -1
    for mapping, words in [({'separation_channel': 16}, 'separation_channel = 16'),
                           ({'ignite_channel': -2}, 'ignite_channel = -2'),
                           ({'jettison_channel': 1.0}, 'jettison_channel'),
                           ({'stage_threshold': 1.5}, 'stage_threshold = 1.5'),
                           ({'launch_channel': 4, 'despin_channel': 4},
                            'despin_channel = 4: channel 4 is already the launch_channel')]:
        with pytest.raises(ConfigError) as err:
            BridgeParams.from_mapping(mapping, '<test>')
        assert words in str(err.value) and '<test>' in str(err.value)
    names = {name for name, _, _ in ros_parameters()}
    assert {'mavlink_separation_channel', 'mavlink_ignite_channel', 'mavlink_jettison_channel',
            'mavlink_despin_channel', 'mavlink_stage_threshold'} <= names


# ------------------------------------------------------------------------------------- CLI
def test_cli_flies_a_two_stage_rocket(tmp_path):
    two_stage(tmp_path, name='two.yaml')           # (writes the fast-sensor copy)
    port = free_port(socket.SOCK_DGRAM)
    peer = PeerProcess(tmp_path, '--url', f'udpin:127.0.0.1:{port}', '--mode', 'listen',
                       '--seconds', '15', '--sensors', '801')
    peer.ready()
    run = subprocess.run(
        [sys.executable, '-m', 'forrocket_ros.cli.mavlink_bridge', '--url',
         f'udpout:127.0.0.1:{port}', '--config', str(tmp_path / 'two.yaml'), '--speed', '0',
         '--duration', '8.0', '--json', '--quiet', '--set', 'sensor_rate=0', '--set',
         'separation_channel=6', '--set', 'state_rate=0'],
        cwd=REPO, capture_output=True, text=True, timeout=120)
    obs = peer.result()
    assert run.returncode == 0, run.stderr[-2000:]
    summary = json.loads(run.stdout.strip().splitlines()[-1])
    assert summary['reason'] == 'duration' and summary['carrier'] == 'sustainer'
    events = [(e['body'], e['name'], e['detail']) for e in summary['events']]
    assert ('booster', 'separation', 'burnout') in events       # T+5.3 s + 1 s
    names = [e[:2] for e in events]
    assert names.index(('sustainer', 'ignition')) > names.index(('booster', 'separation'))
    assert summary['counters']['hil_sensor_sent'] == 801        # 0 .. 8 s at 100 Hz
    assert any(t.startswith('booster separation burnout t=6.30s')
               for t in obs['statustext']), obs['statustext']
