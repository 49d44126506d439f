"""
The demo (``make demo``): a real-time flight of the bundled rocket, recovered by the avionics.

    .venv/bin/python -m forrocket_ros.ros.demo [--rtf 1.0] [--launch-delay 3] [--config FILE]

Starts two separate processes, exactly as a user would (no colcon needed: ``python -m``):

* ``forrocket_ros.ros.node`` (the ``sim`` node) in real time, launching after ``--launch-delay``;
* ``forrocket_ros.ros.avionics``, which listens only to ``baro/pressure`` and commands the drogue
  at apogee and the main 300 m above the pad on ``cmd/deploy``.

For the bundled rocket the demo hands the sim a copy whose parachutes are on command only,
so the recovery is really the avionics' doing (with ``--config`` the file is used as it is).
This process listens over DDS and prints a status line (simulation time, phase, height above
the pad, speed, Mach) and every event as it happens; it stops both processes after the
landing and exits 0 (1 if a process died or the flight did not end within ``--timeout``).
"""
import argparse
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import threading
import time

STATUS = 'sim: flight'


def _bundled_command_only(directory):
    """Write the bundled rocket with command-only parachutes into ``directory``; return it."""
    from forrocket_ros.config.loader import default_config_path
    import yaml
    source = default_config_path()
    data = yaml.safe_load(Path(source).read_text(encoding='utf-8'))
    for canopy in data.get('recovery', {}).get('canopies', []):
        canopy['trigger'] = 'command'
        canopy.pop('altitude', None)
        canopy.pop('time', None)
    data['name'] = f"{data.get('name', 'rocket')} (recovery by the avionics node)"
    path = Path(directory) / 'demo_rocket.yaml'
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding='utf-8')
    return path


def _avionics_params():
    """Return the avionics parameter file (repository or installed share), or None."""
    repo = Path(__file__).resolve().parent.parent.parent    # forrocket_ros/ros/demo.py
    candidates = [repo / 'config' / 'avionics.yaml']
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory('forrocket_ros')) / 'config'
                          / 'avionics.yaml')
    except Exception:   # noqa: BLE001: not installed with ament
        pass
    return next((c for c in candidates if c.is_file()), None)


class Child:
    """A child process whose output is kept and whose notable lines are echoed."""

    def __init__(self, name, cmd, env, echo):
        self.name = name
        self.proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, bufsize=1)
        self.lines = []
        self._echo = echo
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self):
        for line in self.proc.stdout:
            line = line.rstrip('\n')
            self.lines.append(line)
            if self._echo(line):
                print(f'   [{self.name}] {_strip_log_prefix(line)}', flush=True)

    def stop(self, timeout=10.0):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._thread.join(timeout=2.0)
        return self.proc.returncode


def _strip_log_prefix(line):
    # '[INFO] [1797174198.35] [sim]: text' -> 'text'
    if line.startswith('[') and ']: ' in line:
        return line.split(']: ', 1)[1]
    return line


def _format_event(e):
    name = e.get('event', '?')
    detail = f" {e['detail']}" if e.get('detail') else ''
    agl = e.get('height_agl')
    where = f'{agl + 0.0:8.1f} m' if isinstance(agl, (int, float)) else ''   # no -0.0
    value = e.get('value')
    extra = ''
    if isinstance(value, (int, float)):
        unit = {'rail_clear': 'm/s', 'burnout': 'm/s', 'landing': 'm/s', 'max_q': 'Pa',
                'apogee': 'm above ground', 'throttle': ''}.get(name, '')
        extra = f'  ({value:.1f} {unit})'.rstrip()
    return f'>> {_met_text(e):>11}  {name}{detail}  {where}{extra}'


def _met_text(e, digits=3):
    """T+ of an event record (its ``met``, s since ignition), or its flight time before."""
    from forrocket_ros.core.mission_time import t_plus
    met = e.get('met')
    if isinstance(met, (int, float)):
        return t_plus(met, digits)
    t = e.get('t')
    return f't {t:.{digits}f} s' if isinstance(t, (int, float)) else ''


def run(args):
    """Run the demo; return the exit code."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env.setdefault('PYTHONUNBUFFERED', '1')
    repo = str(Path(__file__).resolve().parent.parent.parent)
    env['PYTHONPATH'] = os.pathsep.join(p for p in (repo, env.get('PYTHONPATH', '')) if p)
    tmp = tempfile.TemporaryDirectory(prefix='forrocket_demo_')
    rocket = Path(args.config) if args.config else _bundled_command_only(tmp.name)

    sim_cmd = [sys.executable, '-m', 'forrocket_ros.ros.node', '--ros-args',
               '-p', f'config:={rocket}', '-p', 'mode:=realtime',
               '-p', f'real_time_factor:={args.rtf}', '-p', f'launch_delay:={args.launch_delay}',
               '-p', f'seed:={args.seed}', '-p', 'diagnostics_rate:=2.0']
    avionics_cmd = [sys.executable, '-m', 'forrocket_ros.ros.avionics', '--ros-args']
    params = _avionics_params()
    if params is not None:
        avionics_cmd += ['--params-file', str(params)]

    def notable(line):
        return '[WARN]' in line or '[ERROR]' in line or 'commanding' in line \
            or 'Traceback' in line or 'error' in line.lower()

    rclpy.init()
    node = rclpy.create_node('forrocket_demo')
    latest = {}
    seen = []
    landed = threading.Event()

    def on_event(msg):
        try:
            e = json.loads(msg.data)
        except ValueError:
            return
        seen.append(e)
        print('\n' + _format_event(e) if tty else _format_event(e), flush=True)
        if e.get('event') == 'landing':
            landed.set()

    def on_diag(msg):
        for st in msg.status:
            if st.name == STATUS:
                latest.update({kv.key: kv.value for kv in st.values})

    tty = sys.stdout.isatty()
    events_qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(String, 'events', on_event, events_qos)
    node.create_subscription(DiagnosticArray, 'diagnostics', on_diag, 10)
    print(f'forrocket_ros demo: {rocket.name}, real time x{args.rtf:g}, launch in '
          f'{args.launch_delay:g} s; the avionics node deploys the parachutes from the '
          'barometer. Ctrl-C to stop.', flush=True)
    children = [Child('sim', sim_cmd, env, notable), Child('avionics', avionics_cmd, env,
                                                           notable)]
    code = 1
    deadline = time.monotonic() + args.timeout
    next_status = time.monotonic()
    try:
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
            dead = [c for c in children if c.proc.poll() is not None]
            if dead:
                c = dead[0]
                print(f'\n{c.name} exited early ({c.proc.returncode}):\n' +
                      '\n'.join(c.lines[-20:]), file=sys.stderr)
                break
            if time.monotonic() >= next_status and latest:
                next_status = time.monotonic() + args.status_period
                line = _status_line(latest)
                print('\r' + line if tty else line, end='' if tty else '\n', flush=True)
            if landed.is_set():
                t_end = time.monotonic() + 0.5
                while time.monotonic() < t_end:
                    rclpy.spin_once(node, timeout_sec=0.05)
                code = 0
                break
        else:
            print(f'\nno landing within {args.timeout:g} s', file=sys.stderr)
    except KeyboardInterrupt:
        code = 130
    finally:
        for c in reversed(children):
            rc = c.stop()
            if code == 0 and rc != 0:
                print(f'{c.name} exited with {rc}', file=sys.stderr)
                code = 1
        node.destroy_node()
        rclpy.try_shutdown()
        tmp.cleanup()
    if code == 0:
        _summary(seen)
    return code


def _status_line(v):
    def num(key, fmt):
        try:
            return fmt % float(v[key])
        except (KeyError, ValueError):
            return '?'
    from forrocket_ros.core.mission_time import t_plus
    try:
        met = t_plus(float(v['met']), 1)
    except (KeyError, ValueError):
        met = 'T+?'
    return (f"{met:>10}  {v.get('phase', '?'):8s} "
            f"height {num('height_agl', '%7.1f')} m  speed {num('speed', '%6.1f')} m/s  "
            f"Mach {num('mach', '%4.2f')}")


def _summary(seen):
    by_name = {}
    for e in seen:
        by_name.setdefault(e.get('event'), e)
    apogee = by_name.get('apogee', {})
    landing = by_name.get('landing', {})
    deploys = [e for e in seen if e.get('event') == 'deploy']
    print('\nflight summary:')
    if apogee:
        print(f"  apogee {apogee.get('value', float('nan')):.1f} m above ground "
              f'at {_met_text(apogee, 2)}')
    for d in deploys:
        print(f"  {d.get('detail')} deployed at {_met_text(d, 2)}, "
              f"{d.get('height_agl', float('nan')):.1f} m above ground")
    if landing:
        print(f'  landed at {_met_text(landing, 2)}, '
              f"{landing.get('value', float('nan')):.1f} m/s")


def main(argv=None):
    """Parse the command line and run the demo; return the exit code."""
    parser = argparse.ArgumentParser(prog='python -m forrocket_ros.ros.demo', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--rtf', type=float, default=1.0,
                        help='real-time factor (simulation s per wall s), default 1')
    parser.add_argument('--launch-delay', type=float, default=3.0,
                        help='ignition this long after the start [s], default 3')
    parser.add_argument('--config', default='',
                        help='rocket file (default: the bundled rocket, chutes on command)')
    parser.add_argument('--seed', type=int, default=0, help='sensor noise seed')
    parser.add_argument('--timeout', type=float, default=1200.0,
                        help='give up after this many wall seconds, default 1200')
    parser.add_argument('--status-period', type=float, default=0.5,
                        help='status line period [wall s], default 0.5')
    args = parser.parse_args(argv)
    if not 0.01 <= args.rtf <= 100.0:
        parser.error(f'--rtf {args.rtf!r}: expected 0.01 .. 100')
    if not args.launch_delay >= 0.0:
        parser.error(f'--launch-delay {args.launch_delay!r}: expected >= 0')
    return run(args)


if __name__ == '__main__':
    sys.exit(main())
