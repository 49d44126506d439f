"""
MAV_CMD_INJECT_FAILURE over a real UDP socket on loopback.

The autopilot side is pymavlink's own ``mavutil`` connection (its encoder and parser, not
the bridge's ``link`` module): it sends COMMAND_LONG 420 with the FAILURE_UNIT /
FAILURE_TYPE values of pymavlink's common.xml, reads the COMMAND_ACKs and the HIL_SENSOR
messages the bridge sends, and the test checks what the autopilot would see: a stuck
barometer repeats the same abs_pressure, an 'off' barometer clears the baro bits of
``fields_updated``, OK restores it, and the motor OFF ends the burn.
"""
import os
import socket
import time

from forrocket_ros.config.yaml_reader import config_from_mapping
from forrocket_ros.mavlink.bridge import BridgeParams, MavlinkBridge
from forrocket_ros.simulation.loop import Simulation
import pytest
from test_mavlink_bridge import rocket
from test_mavlink_link import free_port

os.environ['MAVLINK20'] = '1'
from pymavlink import mavutil  # noqa: E402, I100

mavutil.set_dialect('common')
mav = mavutil.mavlink
BARO_BITS = (1 << 9) | (1 << 11) | (1 << 12)


class Autopilot:
    """pymavlink on the other end of the bridge's udpin port."""

    def __init__(self, bridge, port):
        self.bridge = bridge
        self.conn = mavutil.mavlink_connection(f'udpout:127.0.0.1:{port}', source_system=1,
                                               source_component=1)
        self.sensors = []
        self.acks = []
        self.conn.mav.heartbeat_send(mav.MAV_TYPE_ROCKET, mav.MAV_AUTOPILOT_PX4, 0, 0, 0)
        self.pump(0.2)

    def pump(self, seconds):
        """Let the bridge receive, and collect what it sent, for ``seconds`` [s of wall]."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.bridge.poll(0.01)
            self.drain()

    def drain(self):
        while True:
            m = self.conn.recv_match(blocking=False)
            if m is None:
                return
            if m.get_type() == 'HIL_SENSOR':
                self.sensors.append((m.time_usec, m.fields_updated, m.abs_pressure))
            elif m.get_type() == 'COMMAND_ACK':
                self.acks.append((m.command, m.result))

    def inject(self, unit, ftype, instance=0, p1=None):
        n = len(self.acks)
        self.conn.mav.command_long_send(1, 1, mav.MAV_CMD_INJECT_FAILURE, 0,
                                        float(unit) if p1 is None else p1, float(ftype),
                                        float(instance), 0, 0, 0, 0)
        end = time.monotonic() + 5.0
        while len(self.acks) == n and time.monotonic() < end:
            self.pump(0.02)
        assert len(self.acks) == n + 1, 'no COMMAND_ACK'
        command, result = self.acks[-1]
        assert command == mav.MAV_CMD_INJECT_FAILURE
        return result

    def advance(self, bridge, t):
        bridge.advance_to(t)
        self.pump(0.05)


@pytest.fixture
def link():
    sim = Simulation(config_from_mapping(rocket(ignition=0.5), '<test rocket>'), seed=3,
                     truth_rate=0.0, iip_rate=0.0)
    port = free_port(socket.SOCK_DGRAM)
    bridge = MavlinkBridge(f'udpin:127.0.0.1:{port}', sim, BridgeParams(lockstep='off'))
    ap = Autopilot(bridge, port)
    try:
        yield sim, bridge, ap
    finally:
        ap.conn.close()
        bridge.close()


def test_inject_failure_stuck_off_ok_and_motor_off(link):
    sim, bridge, ap = link
    ap.advance(bridge, 0.3)
    assert ap.inject(mav.FAILURE_UNIT_SENSOR_BARO, mav.FAILURE_TYPE_STUCK) == \
        mav.MAV_RESULT_ACCEPTED
    t_stuck = sim.t
    ap.advance(bridge, 0.8)         # ignition at 0.5 s: the vehicle climbs meanwhile
    with_baro = [s for s in ap.sensors if s[1] & BARO_BITS == BARO_BITS]
    after = [p for t, _, p in with_baro if t > t_stuck * 1e6 + 1]
    assert len(after) >= 20 and len(set(after)) == 1      # the same float, every message
    assert ap.inject(mav.FAILURE_UNIT_SENSOR_BARO, mav.FAILURE_TYPE_OFF) == \
        mav.MAV_RESULT_ACCEPTED
    t_off = sim.t
    ap.sensors.clear()
    ap.advance(bridge, 1.0)
    assert ap.sensors and not [s for s in ap.sensors if s[0] > t_off * 1e6 + 1 and
                               s[1] & BARO_BITS]
    assert ap.inject(mav.FAILURE_UNIT_SENSOR_BARO, mav.FAILURE_TYPE_OK) == \
        mav.MAV_RESULT_ACCEPTED
    ap.sensors.clear()
    ap.advance(bridge, 1.2)
    fresh = [p for _, bits, p in ap.sensors if bits & BARO_BITS == BARO_BITS]
    assert len(set(fresh)) > 5              # live readings again, falling with the climb
    t_cmd = sim.t                           # the table's burnout would be at 0.5 + 1.05 s
    assert ap.inject(mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_OFF, 1) == \
        mav.MAV_RESULT_ACCEPTED
    ap.advance(bridge, 1.3)
    burnout = [e for e in sim.flight.events if e.name == 'burnout']
    assert len(burnout) == 1 and burnout[0].detail == 'fault' and burnout[0].t == t_cmd
    names = [e.name for e in sim.flight.events if e.name.startswith('fault')]
    assert names == ['fault', 'fault', 'fault_cleared', 'fault_cleared', 'fault']
    # the motor is out now: a second motor OFF is impossible
    assert ap.inject(mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_OFF) == \
        mav.MAV_RESULT_FAILED


def test_inject_failure_refusals(link):
    sim, bridge, ap = link
    for unit, ftype, instance, expected in [
            (mav.FAILURE_UNIT_SENSOR_AIRSPEED, mav.FAILURE_TYPE_OFF, 0,
             mav.MAV_RESULT_UNSUPPORTED),
            (mav.FAILURE_UNIT_SENSOR_GPS, mav.FAILURE_TYPE_GARBAGE, 0,
             mav.MAV_RESULT_UNSUPPORTED),
            (mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_STUCK, 0,
             mav.MAV_RESULT_UNSUPPORTED),
            (mav.FAILURE_UNIT_SENSOR_GYRO, mav.FAILURE_TYPE_OFF, 2, mav.MAV_RESULT_DENIED),
            (mav.FAILURE_UNIT_SYSTEM_MOTOR, mav.FAILURE_TYPE_OFF, 0, mav.MAV_RESULT_FAILED)]:
        assert ap.inject(unit, ftype, instance) == expected, (unit, ftype, instance)
    assert ap.inject(0, 1, p1=float('nan')) == mav.MAV_RESULT_DENIED
    assert ap.inject(mav.FAILURE_UNIT_SENSOR_GPS, mav.FAILURE_TYPE_OFF, 1) == \
        mav.MAV_RESULT_ACCEPTED
    assert [f.target for f in sim.faults.active.values()] == ['gnss']
