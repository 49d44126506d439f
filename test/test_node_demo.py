"""
The README's demo end to end: ``python -m forrocket_ros.ros.demo`` without colcon.

The demo starts the sim and the avionics as separate processes; the avionics recovers the
rocket from the barometer alone. A short flight (the bundled rocket with thrust x 0.3 and
command-only parachutes: apogee ~550 m, 255 m above the main's altitude) at real-time factor 8
(this 2-core machine keeps x1.2-2 of it with the 1 kHz IMU: 30-70 s). The main has a tenth of
its CdS: ~18 m/s instead of ~8 m/s from 300 m to the ground, nothing is decided under it (the
landing at T+44 s instead of T+86 s with thrust x 0.35, 855 m, and the whole main). The demo
must exit 0 after the landing, having printed the status line and the events; the drogue must
be the avionics' command, after the true apogee and within 1.5 s of it (barometer confirmation
+ port lag, see test_avionics_logic.py, plus DDS delivery at 8x), and the main within 30 m of
the configured 300 m above the pad (~24 m/s descent under the drogue, 5 confirming samples,
delivery and ejection delay).
"""
import re
import subprocess
import sys

import pytest
from test_node_common import REPO, small_rocket_yaml
import yaml

pytestmark = pytest.mark.e2e


def demo_rocket(tmp_path):
    """Write the small rocket (apogee ~550 m) with a tenth of the main's CdS; return it."""
    rocket = small_rocket_yaml(tmp_path, thrust_scale=0.3)
    data = yaml.safe_load(rocket.read_text())
    data['recovery']['canopies'][1]['cd_s'] *= 0.1      # ~18 m/s under the main
    rocket.write_text(yaml.safe_dump(data))
    return rocket


def test_demo_flies_and_the_avionics_recovers(tmp_path):
    rocket = demo_rocket(tmp_path)
    result = subprocess.run(
        [sys.executable, '-m', 'forrocket_ros.ros.demo', '--rtf', '8', '--launch-delay', '1',
         '--config', str(rocket), '--timeout', '200', '--status-period', '1'],
        cwd=REPO, capture_output=True, text=True, timeout=230)   # (x0.5 on a loaded machine)
    out = result.stdout
    assert result.returncode == 0, out + result.stderr
    assert re.search(r'T\+[\d.]+ s +(pad|rail|powered|coast|descent) +height', out), out
    assert "[avionics] commanding 'drogue'" in out, out
    assert "[avionics] commanding 'main'" in out, out
    events = {m.group(2) + (m.group(3) or ''): float(m.group(1)) for m in re.finditer(
        r'>> +T\+([\d.]+) s  (\w+)( \w+)?', out)}
    assert {'apogee', 'deploy drogue', 'deploy main', 'landing'} <= set(events), events
    assert 0.0 <= events['deploy drogue'] - events['apogee'] <= 1.5, events
    main_height = float(re.search(r'main deployed at T\+[\d.]+ s, ([\d.]+) m above ground',
                                  out).group(1))
    assert main_height == pytest.approx(300.0, abs=30.0), out
    assert 'flight summary' in out and 'Traceback' not in out + result.stderr
