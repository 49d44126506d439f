"""
The batch command ``flight`` on a two-stage vehicle, run as a real process.

Per-stage summary, JSON (one entry per stage with the single-stage keys), CSV (one file per stage)
and KML (one folder per stage), all parsed back and checked against the flight itself.
"""
import csv
import json
import math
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


def test_two_stage_flight_bag_records_every_body(tmp_path):
    # `flight --bag` (as a process) of the two-stage example with fast sensors, to T+30 s:
    # the sustainer (avionics) on truth/pose, the booster on truth/booster/* from the
    # separation on, every event with its body; read back with rosbags
    import yaml
    from rosbags.highlevel import AnyReader
    data = yaml.safe_load(YAML.read_text())
    data['sensors'] = {'imu': {'rate': 100.0}, 'baro': {'rate': 20.0}, 'gnss': {'rate': 5.0},
                       'mag': {'rate': 10.0}}
    cfg = tmp_path / 'two.yaml'
    cfg.write_text(yaml.safe_dump(data))
    bag = tmp_path / 'bag'
    res = subprocess.run([sys.executable, '-m', 'forrocket_ros.cli.batch', str(cfg), '--bag',
                          str(bag), '--end-time', '30', '--seed', '4'], capture_output=True,
                         text=True, timeout=300, cwd=str(REPO))
    assert res.returncode == 0, res.stderr
    with AnyReader([bag]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert {'/truth/booster/pose', '/truth/booster/odom', '/truth/booster/iip'} <= set(conns)
        evs, booster, sustainer = [], [], []
        for conn, ns, raw in reader.messages(connections=[
                conns['/events'], conns['/truth/booster/odom'], conns['/truth/odom']]):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == '/events':
                evs.append(json.loads(msg.data))
            elif conn.topic == '/truth/odom':
                sustainer.append(msg)
            else:
                booster.append((ns, msg))
    sep = next(e for e in evs if e['event'] == 'separation')
    assert sep['body'] == 'booster' and sep['detail'] == 'burnout'
    assert {e['body'] for e in evs} == {'booster', 'sustainer'}
    assert ('sustainer', 'apogee') not in [(e['body'], e['event']) for e in evs]   # T+40 s
    assert ('booster', 'apogee') in [(e['body'], e['event']) for e in evs]
    # the booster's truth starts at the separation (50 Hz schedule), with its own child frame
    assert booster[0][0] >= sep['stamp'] * 1e9 - 1 and booster[0][0] <= (sep['stamp'] + 0.02) * 1e9
    assert booster[0][1].child_frame_id == 'booster/base_link'
    assert sustainer[0].child_frame_id == 'base_link'
    # on the first common stamp after the separation both bodies have flown < 20 ms apart

    def ns(m):
        return m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
    same = next(m for m in sustainer if ns(m) == ns(booster[0][1]))
    a, b = booster[0][1].pose.pose.position, same.pose.pose.position
    assert math.dist((a.x, a.y, a.z), (b.x, b.y, b.z)) < 0.5   # 20 ms x a few m/s^2 apart
    last = booster[-1][1].pose.pose.position
    assert sustainer[-1].pose.pose.position.z - last.z > 1000.0
