"""
Batch flight bags (flight_bag.write_flight_bag): read back with rosbags, decoded with rclpy.

Counts are checked against the sensor rates of the config (schedules ``k / rate`` from t = 0,
so a window [0, T] holds floor(T * rate) + 1 samples; GNSS messages leave ``latency`` later),
stamps against the sample times, and the bag against a second run with the same seed.
"""
import dataclasses
import json
from pathlib import Path

from conftest import SAMPLE
from forrocket_ros.config.loader import load_config
from forrocket_ros.errors import ConfigError
from forrocket_ros.recording.bag_writer import BagExistsError
from forrocket_ros.ros.flight_bag import main, stamp_ns, write_flight_bag
import pytest
from test_recording import read_bag as read_typed_bag

REPO = Path(__file__).resolve().parent.parent
NS = 1_000_000_000
WINDOW = 3.0   # [s] of flight written by the partial-flight tests


@pytest.fixture(scope='module')
def config():
    path = SAMPLE if SAMPLE.exists() else REPO / 'config' / 'default_rocket.yaml'
    return load_config(path)


def read_bag(path):
    """[(topic, bag ns, rclpy message)] in bag order, and {topic: connection}."""
    rows, conns = read_typed_bag(path)
    return [(topic, t, msg) for topic, _, t, msg in rows], conns


def ns_of(stamp):
    return stamp.sec * NS + stamp.nanosec


def expected(rate, window, offset=0.0):
    """Return how many samples of a k / rate schedule in [0, window] are out by ``window``."""
    return int((window - offset) * rate + 1e-9) + 1


@pytest.mark.parametrize('storage', ('mcap', 'sqlite3'))
def test_partial_flight_counts_rates_and_stamps(tmp_path, config, storage):
    summary = write_flight_bag(config, tmp_path / 'bag', seed=1, storage=storage,
                               end_time=WINDOW)
    rows, conns = read_bag(tmp_path / 'bag')
    assert summary.messages == len(rows)
    s = config.sensors
    counts = {}
    for topic, _, _ in rows:
        counts[topic] = counts.get(topic, 0) + 1
    # Exact for the fixed-rate schedules (no tolerance: the schedule is k / rate).
    assert counts['/imu/data_raw'] == expected(s.imu.rate, WINDOW)
    assert counts['/imu/mag'] == expected(s.mag.rate, WINDOW)
    assert counts['/baro/pressure'] == counts['/baro/temperature'] == \
        expected(s.baro.rate, WINDOW)
    assert counts['/gnss/fix'] == expected(s.gnss.rate, WINDOW, s.gnss.latency)
    assert counts['/truth/pose'] == counts['/truth/odom'] == expected(50.0, WINDOW)
    assert counts['/truth/iip'] == expected(2.0, WINDOW)
    # /clock once per simulation step; every sample time is a step.
    assert counts['/clock'] >= counts['/imu/data_raw']
    assert counts['/diagnostics'] == expected(1.0, WINDOW)
    events = [json.loads(m.data) for t, _, m in rows if t == '/events']
    assert [e['event'] for e in events][:1] == ['ignition']
    # Bag timestamps: non-decreasing, within the window.
    stamps = [ns for _, ns, _ in rows]
    assert stamps == sorted(stamps) and stamps[-1] <= stamp_ns(WINDOW)
    # header.stamp == bag timestamp == the sample time (k / rate), GNSS latency earlier.
    imu = [(ns, m) for t, ns, m in rows if t == '/imu/data_raw']
    assert [ns for ns, _ in imu] == [stamp_ns(k / s.imu.rate) for k in range(len(imu))]
    for topic, ns, msg in rows:
        if topic in ('/gnss/fix', '/gnss/vel'):
            assert ns_of(msg.header.stamp) == ns - stamp_ns(s.gnss.latency) or \
                abs(ns_of(msg.header.stamp) - (ns - s.gnss.latency * NS)) <= 1, topic
        elif topic == '/clock':
            assert ns_of(msg.clock) == ns
        elif hasattr(msg, 'header'):
            assert ns_of(msg.header.stamp) == ns, topic
    # QoS as the node offers them; Jazzy type hashes on every topic.
    qos = {t: c.ext.offered_qos_profiles[0] for t, c in conns.items()}
    assert qos['/imu/data_raw'].reliability.name == 'BEST_EFFORT'
    assert qos['/events'].durability.name == 'TRANSIENT_LOCAL'
    assert qos['/clock'].reliability.name == 'BEST_EFFORT'
    assert qos['/truth/odom'].reliability.name == 'RELIABLE'
    assert all(c.digest.startswith('RIHS01_') and len(c.digest) == 71
               for c in conns.values())


@pytest.mark.parametrize('storage', ('mcap', 'sqlite3'))
def test_seeded_flight_gives_the_same_bag(tmp_path, config, storage):
    for run, seed in (('a', 7), ('b', 7), ('c', 8)):
        (tmp_path / run).mkdir()
        write_flight_bag(config, tmp_path / run / 'bag', seed=seed, storage=storage,
                         end_time=1.0)
    a, b, c = (tmp_path / r / 'bag' for r in 'abc')
    names = sorted(p.name for p in a.iterdir())
    assert names == sorted(p.name for p in b.iterdir())
    for name in names:   # every file, metadata.yaml included: byte-identical
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    rows_a, _ = read_bag(a)
    rows_c, _ = read_bag(c)
    # Another seed: same topics, counts and stamps, different sensor noise.
    assert [(t, ns) for t, ns, _ in rows_a] == [(t, ns) for t, ns, _ in rows_c]
    imu_a = [m.linear_acceleration.x for t, _, m in rows_a if t == '/imu/data_raw']
    imu_c = [m.linear_acceleration.x for t, _, m in rows_c if t == '/imu/data_raw']
    assert imu_a != imu_c
    truth_a = [m.pose.position.z for t, _, m in rows_a if t == '/truth/pose']
    truth_c = [m.pose.position.z for t, _, m in rows_c if t == '/truth/pose']
    assert truth_a == truth_c   # the truth does not depend on the sensor seed


def test_refuses_an_existing_bag_and_bad_arguments(tmp_path, config, capsys):
    write_flight_bag(config, tmp_path / 'bag', seed=1, end_time=0.05)
    before = (tmp_path / 'bag' / 'metadata.yaml').read_bytes()
    with pytest.raises(BagExistsError, match=str(tmp_path / 'bag')):
        write_flight_bag(config, tmp_path / 'bag', seed=2, end_time=0.05)
    assert (tmp_path / 'bag' / 'metadata.yaml').read_bytes() == before
    write_flight_bag(config, tmp_path / 'bag', seed=2, end_time=0.05, overwrite=True)
    with pytest.raises(ConfigError, match="storage = 'rosbag'"):
        write_flight_bag(config, tmp_path / 'x', seed=1, storage='rosbag')
    with pytest.raises(ConfigError, match='seed'):
        write_flight_bag(config, tmp_path / 'x', seed=-1)
    assert not (tmp_path / 'x').exists()


def test_command_line(tmp_path, capsys):
    bag = tmp_path / 'cli'
    args = [str(SAMPLE), '--bag', str(bag), '--seed', '3', '--storage', 'sqlite3',
            '--end-time', '0.2']
    assert main(args) == 0
    out = capsys.readouterr().out
    assert str(bag) in out and 'sqlite3' in out and '/imu/data_raw' in out
    assert main(args) == 2
    assert 'exists already' in capsys.readouterr().err
    assert main(args + ['--overwrite']) == 0


def test_whole_flight_to_landing(tmp_path):
    """Pad to landing (bundled rocket); sensors at reduced rates so the test stays short."""
    config = load_config(REPO / 'config' / 'default_rocket.yaml')
    raw = dict(config.sensors_raw or {})
    for part, rate in (('imu', 50.0), ('mag', 10.0), ('baro', 10.0), ('gnss', 2.0)):
        raw[part] = dict(raw.get(part, {}), rate=rate)
    slow = dataclasses.replace(config, sensors_raw=raw)
    assert slow.sensors.imu.rate == 50.0
    summary = write_flight_bag(slow, tmp_path / 'bag', seed=1)
    rows, _ = read_bag(tmp_path / 'bag')
    events = [json.loads(m.data)['event'] for t, _, m in rows if t == '/events']
    assert events[0] == 'ignition' and events[-1] == 'landing'
    t_end = rows[-1][1] / NS
    assert abs(t_end - summary.sim_time) < 1e-6
    n_imu = sum(1 for t, _, _ in rows if t == '/imu/data_raw')
    assert n_imu == expected(50.0, summary.sim_time)
