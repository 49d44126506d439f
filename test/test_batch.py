"""
The batch command ``flight``: summary, JSON/CSV/KML files (parsed back), exit codes.

One test runs it as a real separate process (``python -m forrocket_ros.cli.batch``) to check the
exit status and that a bad config prints the ConfigError and no traceback.
"""
import csv
import json
import math
from pathlib import Path
import subprocess
import sys
import xml.etree.ElementTree as ET

from conftest import SAMPLE
from forrocket_ros.cli import batch
import pytest

REPO = Path(__file__).resolve().parent.parent
KML = '{http://www.opengis.net/kml/2.2}'


def test_sample_to_landing_writes_valid_json_csv_kml(tmp_path, capsys):
    js, cs, km = tmp_path / 's.json', tmp_path / 's.csv', tmp_path / 's.kml'
    rc = batch.main([str(SAMPLE), '--json', str(js), '--csv', str(cs), '--kml', str(km),
                     '--end-time', '1000'])
    assert rc == 0
    text = capsys.readouterr().out
    for words in ('rail clear', 'burnout', 'max Mach', 'max dynamic pressure',
                  'max acceleration', 'apogee', 'landing'):
        assert words in text
    s = json.loads(js.read_text())
    assert s['end']['reason'] == 'landing'
    assert s['burnout']['cause'] == 'propellant'
    assert s['apogee']['height_ellipsoid'] - s['apogee']['height_agl'] == pytest.approx(20.0)
    assert s['max_mach']['value'] > 2.0 and s['max_mach']['time'] == s['burnout']['time']
    assert s['max_dynamic_pressure']['value'] > 1e5
    assert s['landing']['time'] == pytest.approx(135.4, abs=1.0)
    assert -90 < s['landing']['lat_deg'] < 90 and s['landing']['downrange'] > 3000.0
    # CSV: header with units, one row per 0.1 s plus one per event, all numeric but phase
    with open(cs) as f:
        rows = list(csv.reader(f))
    header = rows[0]
    assert header[0] == 't [s]' and 'height [m]' in header and 'mach [-]' in header
    data = rows[1:]
    n_events = len(s['events'])
    assert len(data) == pytest.approx(s['landing']['time'] / 0.1 + n_events + 1, abs=3)
    times = [float(r[0]) for r in data]
    assert times == sorted(times)
    for r in data:
        assert len(r) == len(header)
        [float(v) for i, v in enumerate(r) if i != 1]
    # KML: a LineString with absolute altitudes, one coordinate per CSV row
    root = ET.parse(km).getroot()
    line = root.find(f'.//{KML}LineString')
    assert line.find(f'{KML}altitudeMode').text == 'absolute'
    coords = line.find(f'{KML}coordinates').text.split()
    assert len(coords) == len(data)
    lon, lat, alt = map(float, coords[0].split(','))
    assert (lat, lon, alt) == pytest.approx((40.242865, 140.01045, 20.0), abs=1e-6)
    assert len(root.findall(f'.//{KML}Placemark')) == 1 + n_events


def test_sample_as_given_stops_at_the_cap(capsys):
    assert batch.main([str(SAMPLE)]) == 0
    assert 'end_time cap' in capsys.readouterr().out


def test_default_rocket_lands_under_the_main(tmp_path):
    js = tmp_path / 'd.json'
    assert batch.main(['--json', str(js), '--quiet']) == 0
    s = json.loads(js.read_text())
    assert s['max_mach']['value'] > 1.0                     # the transonic baro error shows
    assert 2000.0 < s['apogee']['height_agl'] < 8000.0
    assert 5.0 <= s['landing']['speed'] <= 7.0
    events = [(p['canopy'], p['event']) for p in s['parachutes']]
    assert events == [('drogue', 'deploy'), ('drogue', 'open'), ('main', 'deploy'),
                      ('main', 'open')]
    main_deploy = [p for p in s['parachutes'] if p['canopy'] == 'main'][0]
    assert main_deploy['height_agl'] == pytest.approx(300.0, abs=1e-3)


def test_interval_option(tmp_path):
    cs = tmp_path / 'i.csv'
    assert batch.main(['--csv', str(cs), '--interval', '1.0', '--quiet']) == 0
    times = [float(r[0]) for r in list(csv.reader(open(cs)))[1:]]
    whole = [t for t in times if abs(t - round(t)) < 1e-9]
    assert len(whole) >= 0.9 * len(times) - 12     # 1 s samples plus the events
    assert math.isclose(whole[1] - whole[0], 1.0)


def test_bad_config_exit_2_without_traceback(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text((REPO / 'config' / 'default_rocket.yaml').read_text().replace(
        'rail_length: 5.0', 'rail_length: 75.0'))
    env_path = str(REPO)
    res = subprocess.run([sys.executable, '-m', 'forrocket_ros.cli.batch', str(bad)],
                         capture_output=True, text=True, timeout=60, cwd=env_path,
                         env={'PYTHONPATH': env_path, 'PATH': '/usr/bin:/bin'})
    assert res.returncode == 2
    assert 'launch.rail_length' in res.stderr and '75.0' in res.stderr
    assert str(bad) in res.stderr
    assert 'Traceback' not in res.stderr and res.stdout == ''


def test_missing_file_exit_2(capsys):
    assert batch.main(['/nonexistent/rocket.yaml']) == 2
    err = capsys.readouterr().err
    assert 'rocket.yaml' in err and 'no such file' in err
