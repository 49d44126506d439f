"""
The batch command ``flight`` on a two-stage vehicle, run as a real process.

Per-stage summary, JSON (one entry per stage with the single-stage keys), CSV (one file per stage)
and KML (one folder per stage), all parsed back and checked against the flight itself.
"""
import csv
import json
from pathlib import Path
import subprocess
import sys
import xml.etree.ElementTree as ET

from forrocket_ros.cli import batch
from forrocket_ros.config.loader import load_config
import pytest

REPO = Path(__file__).resolve().parent.parent
YAML = REPO / 'config' / 'two_stage_rocket.yaml'
SINGLE = REPO / 'config' / 'default_rocket.yaml'
KML = '{http://www.opengis.net/kml/2.2}'


def test_two_stage_batch_outputs_per_stage(tmp_path):
    js, cs, km = tmp_path / 'o.json', tmp_path / 'o.csv', tmp_path / 'o.kml'
    res = subprocess.run([sys.executable, '-m', 'forrocket_ros.cli.batch', str(YAML), '--json',
                          str(js), '--csv', str(cs), '--kml', str(km)],
                         capture_output=True, text=True, timeout=120, cwd=str(REPO),
                         env={'PYTHONPATH': str(REPO), 'PATH': '/usr/bin:/bin'})
    assert res.returncode == 0, res.stderr
    assert 'Flight of stage booster' in res.stdout and 'Flight of stage sustainer' in res.stdout
    s = json.loads(js.read_text())
    single = batch.fly(load_config(SINGLE)).summary
    assert s['avionics_stage'] == 'sustainer'
    assert [e['stage'] for e in s['stages']] == ['booster', 'sustainer']
    for e in s['stages']:
        assert set(e) == set(single) | {'stage'}          # the single-stage keys, per stage
        assert e['end']['reason'] == 'landing' and e['apogee']['height_agl'] > 1000.0
    booster, sustainer = s['stages']
    assert sustainer['apogee']['height_agl'] > 2.0 * booster['apogee']['height_agl']
    names = [ev['name'] for ev in booster['events']]
    assert 'separation' in names and names[-1] == 'landing'
    assert sustainer['ignition_time'] == pytest.approx(
        next(ev['time'] for ev in booster['events'] if ev['name'] == 'separation') + 1.5)
    # CSV: one file per stage, each from its own start to its own landing
    for e in s['stages']:
        with open(tmp_path / f"o.{e['stage']}.csv") as f:
            rows = list(csv.reader(f))
        assert rows[0][0] == 't [s]'
        times = [float(r[0]) for r in rows[1:]]
        assert times == sorted(times)
        assert times[-1] == pytest.approx(e['landing']['time'], abs=1e-6)
        assert float(rows[-1][4]) == pytest.approx(20.0, abs=1e-3)     # landed height
    sep_t = next(ev['time'] for ev in booster['events'] if ev['name'] == 'separation')
    with open(tmp_path / 'o.sustainer.csv') as f:
        first = list(csv.reader(f))[1]
    assert float(first[0]) == pytest.approx(sep_t, abs=1e-6)     # (9 digits in the CSV)
    # KML: a folder per stage, each with its track
    root = ET.parse(km).getroot()
    folders = root.findall(f'.//{KML}Folder')
    assert [f.find(f'{KML}name').text for f in folders] == ['booster', 'sustainer']
    for f in folders:
        assert len(f.find(f'.//{KML}LineString/{KML}coordinates').text.split()) > 100
