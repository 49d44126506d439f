"""
Hardening without ROS: bad or huge input costs little and says what is wrong (issue 13).

- YAML rocket files: an alias bomb, a huge table, duplicate keys, ``1e-6``, a quoted number;
  each through the real ``load_config`` on a real file. Costs are bounded: the refusal comes
  within 5 s wall (it takes ~0.2 s here; the bound leaves room for a loaded machine), and
  the message stays short (< 1000 characters) however large the value;
- the end-time cap: the last sample is at the cap itself and holds the state there, the
  sample before it its own state (the ForRocket sample: cap 100 s, or ``--end-time 50``);
- the batch command's outputs: never overwritten unasked, one ``--overwrite`` for all, a
  bad directory exit 2 on one line before the flight;
- MAVLink: a fuzz of random COMMAND_LONGs (NaN, inf, huge, integral, random ids) sent over a
  real UDP socket by pymavlink's own mavutil (not our link code) must each get a COMMAND_ACK
  for the same command, DENIED for bad parameters of the commands we know;
- the avionics logic refuses a launch it did not see from the pad.
"""
import csv
import json
import math
import random
import socket
import subprocess
import sys
import time

from forrocket_ros.avionics.detector import ApogeeDetector
from forrocket_ros.config.loader import load_config
from forrocket_ros.core.atmosphere import us1976
from forrocket_ros.core.flight import Flight
from forrocket_ros.errors import CommandError, ConfigError
from forrocket_ros.mavlink.bridge import BridgeParams, MavlinkBridge
import pytest
from test_mavlink_bridge import simulation
from test_mavlink_link import free_port
from test_node_common import REPO
import yaml

SAMPLE = REPO / 'test' / 'data' / 'forrocket-sample' / 'sample_config_solver.json'
DEFAULT = REPO / 'config' / 'default_rocket.yaml'


def bundled_text():
    return DEFAULT.read_text(encoding='utf-8')


def load_error(tmp_path, text):
    """Load ``text`` as a rocket file: return (ConfigError message, seconds it took)."""
    path = tmp_path / 'rocket.yaml'
    path.write_text(text, encoding='utf-8')
    t0 = time.monotonic()
    with pytest.raises(ConfigError) as info:
        load_config(str(path))
    return str(info.value), time.monotonic() - t0


# ------------------------------------------------------------------------------- YAML input
def test_alias_bomb_is_refused_at_once_with_a_short_message(tmp_path):
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, 10):
        prev = f'*a{i - 1}'
        lines.append(f'a{i}: &a{i} [{", ".join([prev] * 9)}]')
    text = bundled_text().replace('name:', '\n'.join(lines) + '\nname:', 1)
    message, took = load_error(tmp_path, text)
    line = 1 + [ln.startswith('a1:') for ln in text.splitlines()].index(True)
    assert 'alias' in message and "'*a0'" in message and f'line {line} ' in message, message
    assert took < 5.0 and len(message) < 1000


def test_huge_table_is_refused_quickly(tmp_path):
    data = yaml.safe_load(bundled_text())
    data['engine']['thrust_curve'] = {'time': list(range(60_000)), 'thrust': [1] * 60_000}
    message, took = load_error(tmp_path, yaml.safe_dump(data, default_flow_style=True))
    assert 'more than 50000 items' in message and 'CSV' in message, message
    assert took < 5.0 and len(message) < 1000


def test_too_large_file_is_refused_unread(tmp_path):
    message, _ = load_error(tmp_path, bundled_text() + '#' * (3 * 1024 * 1024) + '\n')
    assert 'too large' in message, message


def test_duplicate_key_is_refused_naming_it(tmp_path):
    text = bundled_text().replace('launch:\n', 'launch:\n  rail_length: 3.0\n', 1)
    assert text.count('rail_length') >= 2
    message, _ = load_error(tmp_path, text)
    assert "duplicate key 'rail_length'" in message and 'first on line' in message, message


def test_exponent_without_a_point_is_a_number(tmp_path):
    data = yaml.safe_load(bundled_text())
    data.setdefault('solver', {})['rtol'] = 'RTOL'
    path = tmp_path / 'rocket.yaml'
    text = yaml.safe_dump(data).replace('rtol: RTOL', 'rtol: 1e-7', 1)
    path.write_text(text)
    assert load_config(str(path)).solver.rtol == 1e-7
    # a quoted number stays text: the message says how to write it
    message, _ = load_error(tmp_path, text.replace('rtol: 1e-7', "rtol: '1e-7'"))
    assert 'expected a number' in message and 'without quotes' in message, message


def test_long_values_are_cut_in_messages(tmp_path):
    text = bundled_text().replace('name:', f"launch_site: '{'x' * 100_000}'\nname:", 1)
    message, _ = load_error(tmp_path, text)
    assert 'launch_site' in message and '100000 characters' in message, message
    assert len(message) < 1000
    with pytest.raises(CommandError) as info:
        Flight(load_config(None)).deploy('y' * 100_000)
    assert len(str(info.value)) < 1000 and '100000 characters' in str(info.value)


def test_csv_table_row_limit(tmp_path):
    from forrocket_ros.config.reading import MAX_CSV_ROWS, read_csv
    path = tmp_path / 'big.csv'
    path.write_text('t,f\n' + '0.5,1\n' * (MAX_CSV_ROWS + 1))
    with pytest.raises(ConfigError, match='more than 100000 data rows'):
        read_csv(path, 'rocket.json', 'Thrust File', 2)


# ------------------------------------------------------------------------ end-time cap
@pytest.mark.parametrize('end_time', [None, 50.0])
def test_end_time_cap_last_sample_is_at_the_cap(tmp_path, end_time):
    out = tmp_path / 'trajectory.csv'
    summary = tmp_path / 'summary.json'
    args = [sys.executable, '-m', 'forrocket_ros.cli.batch', str(SAMPLE), '--quiet',
            '--csv', str(out), '--json', str(summary)]
    if end_time is not None:
        args += ['--end-time', str(end_time)]
    done = subprocess.run(args, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    cap = end_time or 100.0
    rows = list(csv.reader(out.open()))
    header = [h.split(' ')[0] for h in rows[0]]
    t = [float(r[header.index('t')]) for r in rows[1:]]
    height = [float(r[header.index('height')]) for r in rows[1:]]
    assert t[-1] == cap and t[-2] < cap
    s = json.loads(summary.read_text())
    assert {k: s['end'][k] for k in ('time', 'reason')} == {'time': cap, 'reason': 'end_time cap'}
    assert s['events'][-1]['name'] == 'end' and s['events'][-1]['time'] == cap
    # each row holds its own instant: the state at the cap and just before it differ, and
    # match a Flight stepped to those instants on its own
    cfg = load_config(str(SAMPLE), validate_sensors=False)
    if end_time is not None:
        import dataclasses
        cfg = dataclasses.replace(cfg, solver=dataclasses.replace(cfg.solver, end_time=cap))
    for i in (-2, -1):
        f = Flight(cfg)
        f.advance_to(t[i])
        assert f.truth().height == pytest.approx(height[i], abs=1e-3)   # CSV: 1 mm digits
    assert height[-1] != height[-2]


def test_end_time_cap_in_the_flight_api():
    cfg = load_config(str(SAMPLE), validate_sensors=False)
    f = Flight(cfg)
    f.peek_events(99.5)                 # the look-ahead may reach the cap already ...
    f.advance_to(99.5)
    assert not f.ended                  # ... the flight has not ended before it
    f.advance_to(100.0)
    assert f.ended and not f.landed and f.events[-1].name == 'end'
    assert f.events[-1].detail == 'end_time cap' and f.events[-1].t == 100.0


# ---------------------------------------------------------------------- batch outputs
def batch(tmp_path, *args):
    return subprocess.run([sys.executable, '-m', 'forrocket_ros.cli.batch', '--quiet',
                           '--end-time', '5', *args], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize('option', ['--json', '--csv', '--kml'])
def test_outputs_are_never_overwritten_unasked(tmp_path, option):
    target = tmp_path / 'deep' / 'er' / 'out.file'
    first = batch(tmp_path, option, str(target))          # missing directories: created
    assert first.returncode == 0, first.stderr
    size = target.stat().st_size
    target.write_text('precious')
    again = batch(tmp_path, option, str(target))
    assert again.returncode == 2 and target.read_text() == 'precious'
    err = again.stderr.strip()
    assert err.count('\n') == 0 and option in err and 'exists' in err and '--overwrite' in err
    forced = batch(tmp_path, option, str(target), '--overwrite')
    assert forced.returncode == 0 and target.stat().st_size == size


@pytest.mark.parametrize('option', ['--json', '--csv', '--kml', '--bag'])
def test_unusable_output_directory_is_one_line_exit_2(tmp_path, option):
    (tmp_path / 'plain_file').write_text('x')
    t0 = time.monotonic()
    done = batch(tmp_path, option, str(tmp_path / 'plain_file' / 'out'))
    err = done.stderr.strip()
    assert done.returncode == 2 and err.count('\n') == 0 and 'Traceback' not in err, err
    assert option in err and 'not a directory' in err
    assert time.monotonic() - t0 < 60.0


# ------------------------------------------------------------------------------ MAVLink
FUZZ_VALUES = [math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 1e20, -1.0, 0.0, 1.0, 2.0,
               2.5, 3.0, 255.0, 256.0, 1e-45, 7.0]


def test_every_command_long_gets_an_ack_fuzz():
    from pymavlink import mavutil
    port = free_port(socket.SOCK_DGRAM)
    sim = simulation(ignition=None)
    bridge = MavlinkBridge(f'udpin:127.0.0.1:{port}', sim, BridgeParams(lockstep='off'))
    gcs = mavutil.mavlink_connection(f'udpout:127.0.0.1:{port}', source_system=255,
                                     source_component=190)
    rng = random.Random(13)
    denied = 0
    try:
        bridge.advance_to(0.1)
        for i in range(250):
            command = rng.choice([208, 208, 208, 400, 400, 300, rng.randrange(0, 65536)])
            params = [rng.choice(FUZZ_VALUES + [rng.uniform(-1e6, 1e6)]) for _ in range(7)]
            gcs.mav.command_long_send(1, rng.choice([0, 1]), command, rng.randrange(0, 256),
                                      *params)
            end = time.monotonic() + 5.0
            ack = None
            while ack is None and time.monotonic() < end:
                bridge.poll(0.01)
                ack = gcs.recv_match(type='COMMAND_ACK', blocking=False)
            assert ack is not None, f'no COMMAND_ACK for command {command} {params}'
            assert ack.command == command
            bad = (command == 208 and not (params[0] in (0.0, 1.0, 2.0) and (
                params[0] != 2.0 or (math.isfinite(params[1]) and params[1] == int(params[1])
                                     and 0 <= params[1] <= 255)))) or \
                (command == 400 and params[0] not in (0.0, 1.0))
            if bad:
                assert ack.result == 2, (command, params, ack.result)    # DENIED
                denied += 1
            if i % 50 == 0:
                bridge.advance_to(sim.t + 0.1)
        assert bridge.counters['handler_errors'] == 0
        assert bridge.counters['denied_params'] >= denied > 50
    finally:
        gcs.close()
        bridge.close()


# ----------------------------------------------------------------------------- avionics
def pad_pressure(h=40.0):
    return us1976(h).pressure


def test_avionics_refuses_a_launch_it_did_not_see():
    late = ApogeeDetector()
    for k in range(400):                      # first reading 3 s after the launch, at 800 m
        late.update(10.0 + k * 0.02, us1976(800.0 + 50.0 * k * 0.02).pressure)
    reason = late.check_launch(7.0)
    assert late.state == 'disarmed' and 'no pad reading' in reason
    assert all(late.update(20.0 + k * 0.02, us1976(300.0 - k).pressure) == []
               for k in range(300))           # never commands anything
    late.reset()
    assert late.state == 'pad'


def test_avionics_needs_a_complete_reference_before_the_launch():
    det = ApogeeDetector()
    for k in range(60):                       # 60 of 150 pad readings
        det.update(k * 0.02, pad_pressure())
    assert not det.ready
    assert 'only 60 of 150' in det.check_launch(60 * 0.02)
    ok = ApogeeDetector()
    for k in range(150):
        ok.update(k * 0.02, pad_pressure())
    assert ok.ready and ok.check_launch(150 * 0.02) == '' and ok.state == 'pad'
