"""
``mavlink_bridge``: fly a rocket as a MAVLink HIL simulator, without ROS.

Examples::

    mavlink_bridge                                   # bundled rocket, PX4-style TCP server
                                                     # on 127.0.0.1:4560, real time
    mavlink_bridge --url udpout:127.0.0.1:14560 --speed 0 --config my_rocket.yaml
    mavlink_bridge --url /dev/ttyUSB0,921600 --ignition pad --set parachute_enabled=true

Exit status: 0 after landing / the duration, 1 when the lockstep policy aborted, 2 for a bad
argument or configuration (one line naming the value, no traceback).

A multi-stage rocket file flies as in the ROS node: HIL_SENSOR / HIL_GPS carry the sensors of
the body with the avionics stage, the stage commands come by DO_SET_ACTUATOR or the stage
channels (docs/MAVLINK.md, "Stages"), and the ``--json`` summary lists every body's events
(``body`` = its stage name, '' for a single stage) and ``carrier``, the stage name of the
body carrying the avionics at the end.
"""
import argparse
import json
import logging
import signal
import sys

from forrocket_ros.errors import ConfigError, ForRocketError
from forrocket_ros.mavlink.bridge import BridgeParams, MavlinkBridge
import yaml

DEFAULT_URL = 'tcpin:127.0.0.1:4560'


def build_parser():
    """Return the argument parser of ``mavlink_bridge``."""
    ap = argparse.ArgumentParser(
        prog='mavlink_bridge',
        description='MAVLink 2 HIL bridge (HIL_SENSOR/HIL_GPS/HIL_STATE_QUATERNION, '
                    'DO_PARACHUTE, PX4 lockstep) for the forrocket_ros flight simulator.')
    ap.add_argument('--url', default=DEFAULT_URL,
                    help='pymavlink connection: tcpin:HOST:PORT (PX4 connects here), '
                         'tcp:HOST:PORT, udpout:HOST:PORT, udpin:HOST:PORT, '
                         f'/dev/ttyX,BAUD (default {DEFAULT_URL})')
    ap.add_argument('--config', default=None,
                    help='rocket file (project YAML or ForRocket *_config_solver.json); '
                         'default: the bundled rocket')
    ap.add_argument('--speed', type=float, default=1.0,
                    help='real-time factor (simulated s per wall s); 0 = as fast as '
                         'lockstep / the CPU allows (default 1)')
    ap.add_argument('--seed', type=int, default=0, help='sensor noise seed (default 0)')
    ap.add_argument('--ignition', default=None,
                    help="ignition time [s of flight time], or 'pad' to wait for "
                         'MAV_CMD_MISSION_START (after COMPONENT_ARM_DISARM); default: '
                         'the config')
    ap.add_argument('--duration', type=float, default=None,
                    help='stop after this much simulated time [s] (default: at landing)')
    ap.add_argument('--linger', type=float, default=2.0,
                    help='keep streaming this long after landing [s of sim time] (default 2)')
    ap.add_argument('--wait-for-peer', dest='wait_for_peer', action='store_true',
                    default=None, help='do not start the clock before a peer is connected '
                                       '(default for tcpin/tcp/udpin)')
    ap.add_argument('--no-wait-for-peer', dest='wait_for_peer', action='store_false')
    ap.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                    help='bridge setting (lockstep, lockstep_timeout, on_timeout, sensor_rate, '
                         'state_rate, geoid_separation, epoch_offset, parachute_enabled, '
                         'throttle_channel, ...; see docs/MAVLINK.md); repeatable')
    ap.add_argument('--json', action='store_true',
                    help='print a JSON summary (reason, events, counters) on stdout at the end')
    ap.add_argument('--quiet', action='store_true', help='log warnings only')
    return ap


def parse_settings(items):
    """Turn ``KEY=VALUE`` strings into a BridgeParams (values read as YAML scalars)."""
    mapping = {}
    for item in items:
        key, sep, value = item.partition('=')
        if not sep or not key.strip():
            raise ConfigError('<command line>', '--set', item, 'expected KEY=VALUE')
        try:
            mapping[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError:
            mapping[key.strip()] = value
    return BridgeParams.from_mapping(mapping, source='<command line --set>')


def ignition_argument(text):
    """Return the ``ignition_time`` keyword for Simulation from ``--ignition`` (or {})."""
    if text is None:
        return {}
    if text.strip().lower() == 'pad':
        return {'ignition_time': None}
    try:
        t = float(text)
    except ValueError:
        raise ConfigError('<command line>', '--ignition', text,
                          "expected seconds or 'pad'") from None
    if not 0.0 <= t < 86400.0:
        raise ConfigError('<command line>', '--ignition', text, 'must be in 0..86400 s')
    return {'ignition_time': t}


def main(argv=None):
    """Entry point of ``mavlink_bridge``; returns the exit status."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO,
                        format='%(asctime)s %(levelname)s %(message)s', stream=sys.stderr)
    log = logging.getLogger('mavlink_bridge')
    try:
        if not args.speed >= 0.0 or args.speed > 1000.0:
            raise ConfigError('<command line>', '--speed', args.speed, 'must be in 0..1000')
        params = parse_settings(args.set)
        ignition = ignition_argument(args.ignition)
        from forrocket_ros.config.loader import load_config
        from forrocket_ros.simulation.loop import Simulation
        config = load_config(args.config)
        sim = Simulation(config, seed=args.seed, truth_rate=0.0, iip_rate=0.0, **ignition)
        bridge = MavlinkBridge(args.url, sim, params, log)
    except (ForRocketError, OSError) as err:
        print(f'mavlink_bridge: {err}', file=sys.stderr)
        return 2
    stopping = []

    def on_signal(signum, frame):
        stopping.append(signum)

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    wait = args.wait_for_peer
    if wait is None:
        wait = bridge.link.endpoint.kind in ('tcpin', 'tcp', 'udpin')
    stages = (f', stages {list(sim.stage_names)} (avionics on the {sim.carrier_name})'
              if sim.stage_names else '')
    log.info(f'{config.name}: MAVLink on {args.url}, speed '
             f'{"max" if args.speed == 0 else args.speed}, canopies {list(sim.canopies)}'
             + stages)
    events = []
    reason = 'stopped'
    try:
        if wait:
            log.info('waiting for a peer to connect')
            bridge.wait_for_peer(stop=lambda: bool(stopping))
        if not stopping:
            reason = bridge.run(duration=args.duration, real_time_factor=args.speed,
                                linger=args.linger, stop=lambda: bool(stopping))
        events = sorted(({'body': body, 'name': e.name, 't': e.t, 'height': e.height,
                          'detail': e.detail} for body, f in sim.bodies for e in f.events),
                        key=lambda e: e['t'])
    finally:
        counters = bridge.counters_snapshot()
        bridge.close()
    log.info(f'finished ({reason}) at t = {sim.t:.3f} s; counters: '
             + ', '.join(f'{k}={v}' for k, v in counters.items() if v))
    if args.json:
        print(json.dumps({'reason': reason, 't': sim.t, 'phase': sim.phase, 'events': events,
                          'carrier': sim.carrier_name, 'counters': counters}))
    return 1 if reason == 'aborted' else 0


if __name__ == '__main__':
    sys.exit(main())
