"""
recording.BagRecorder: real bags written, read back with rosbags, decoded with rclpy.

Oracles: rclpy's own CDR (de)serialiser for the payloads, the type hashes of the installed
Jazzy interface packages (``share/<pkg>/msg/<Name>.json``) and of rclpy's discovery, the QoS
that rclpy's discovery reports for a real publisher (what ``ros2 bag record`` writes).
"""
import importlib
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import textwrap
import threading
import time

from builtin_interfaces.msg import Time
from forrocket_ros.errors import ConfigError
from forrocket_ros.recording.bag_writer import (BagExistsError, BagRecorder, canonical_cdr,
                                                LATCHED_QOS, RecordingError, RELIABLE_QOS,
                                                repair_mcap, ros_type_name, SENSOR_DATA_QOS,
                                                topic_qos, TopicQos)
import pytest
import rclpy
from rclpy.qos import (
    DurabilityPolicy, qos_profile_sensor_data, QoSProfile, ReliabilityPolicy)
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability, QosHistory, QosReliability
from rosbags.rosbag2.storage_mcap import McapReader
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import FluidPressure, Imu, NavSatFix
from std_msgs.msg import String
import yaml

STORAGES = ('mcap', 'sqlite3')
NS = 1_000_000_000


def stamp(ns):
    return Time(sec=ns // NS, nanosec=ns % NS)


def imu(ns, i):
    m = Imu()
    m.header.stamp = stamp(ns)
    m.header.frame_id = 'imu_link'
    m.linear_acceleration.z = 9.80665 + i * 1e-3
    m.angular_velocity.x = -0.25 * i
    m.orientation_covariance[0] = -1.0
    return m


def baro(ns, i):
    m = FluidPressure()
    m.header.stamp = stamp(ns)
    m.header.frame_id = 'baro_link'
    m.fluid_pressure = 101325.0 - 12.5 * i
    m.variance = 1.0
    return m


def fix(ns, i):
    m = NavSatFix()
    m.header.stamp = stamp(ns)
    m.latitude = 35.0 + i * 1e-6
    m.longitude = float('nan') if i % 7 == 0 else 139.0   # NaN position = no fix
    m.altitude = 12.0
    return m


def clock(ns, i):
    return Clock(clock=stamp(ns))


def event(ns, i):
    return String(data=json.dumps({'event': 'apogee', 'stamp': ns / NS, 'i': i}))


# topic, message builder, offered QoS, period [ns]: interleaved streams like the node's
STREAMS = (
    ('/imu/data_raw', imu, SENSOR_DATA_QOS, 4_000_000),
    ('baro/pressure', baro, SENSOR_DATA_QOS, 20_000_000),
    ('/gnss/fix', fix, SENSOR_DATA_QOS, 100_000_000),
    ('/clock', clock, RELIABLE_QOS, 4_000_000),
    ('/events', event, LATCHED_QOS, 500_000_000),
)


def flight_messages(duration_ns=2 * NS):
    """(topic, message, qos, stamp_ns) for every stream, merged in time order."""
    out = []
    for topic, build, qos, period in STREAMS:
        for i, ns in enumerate(range(0, duration_ns, period)):
            out.append((ns, len(out), topic, build(ns, i), qos))
    out.sort(key=lambda x: (x[0], x[1]))
    return [(topic, msg, qos, ns) for ns, _, topic, msg, qos in out]


def write_bag(path, messages, storage, **kw):
    with BagRecorder(path, storage, **kw) as rec:
        for topic, msg, qos, ns in messages:
            assert rec.write(topic, ros_type_name(msg), serialize_message(msg), ns, qos)
    return rec


def message_class(type_name):
    pkg, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def read_bag(path):
    """[(topic, type, bag timestamp ns, rclpy message)] in bag order, and the connections."""
    with AnyReader([Path(path)]) as reader:
        conns = {c.topic: c for c in reader.connections}
        out = [(c.topic, c.msgtype, t, deserialize_message(raw, message_class(c.msgtype)))
               for c, t, raw in reader.messages()]
    return out, conns


def installed_hash(type_name):
    """Return the RIHS01 hash the Jazzy interface package installed (rosidl's type description)."""
    pkg, kind, name = type_name.split('/')
    desc = json.loads((Path(sys.prefix) / 'share' / pkg / kind / f'{name}.json').read_text())
    return next(h['hash_string'] for h in desc['type_hashes'] if h['type_name'] == type_name)


@pytest.mark.parametrize('storage', STORAGES)
def test_round_trip_every_message_and_stamp(tmp_path, storage):
    messages = flight_messages()
    rec = write_bag(tmp_path / 'bag', messages, storage)
    assert rec.closed and rec.message_count == len(messages)
    got, conns = read_bag(tmp_path / 'bag')
    # Same messages, same order (stamps are distinct or in write order within a stamp).
    assert len(got) == len(messages)
    for (topic, msg, _, ns), (g_topic, g_type, g_ns, g_msg) in zip(messages, got):
        assert g_topic == ('/' + topic).replace('//', '/')
        assert g_type == ros_type_name(msg)
        assert g_ns == ns
        if isinstance(msg, NavSatFix):   # NaN != NaN: compare the (canonical) CDR instead
            assert canonical_cdr(serialize_message(g_msg), g_type) == \
                canonical_cdr(serialize_message(msg), g_type)
        else:
            assert g_msg == msg
    assert sorted(conns) == sorted(('/' + s[0]).replace('//', '/') for s in STREAMS)
    for c in conns.values():
        assert c.ext.serialization_format == 'cdr'
        assert c.digest == installed_hash(c.msgtype)


@pytest.mark.parametrize('storage', STORAGES)
def test_metadata_is_rosbag2_jazzy_v9(tmp_path, storage):
    write_bag(tmp_path / 'bag', flight_messages(NS // 2), storage)
    info = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())
    info = info['rosbag2_bagfile_information']
    assert info['version'] == 9
    assert info['storage_identifier'] == storage
    files = info['relative_file_paths']
    assert files == ['bag.mcap' if storage == 'mcap' else 'bag.db3']
    assert (tmp_path / 'bag' / files[0]).is_file()
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert sum(t['message_count'] for t in topics.values()) == info['message_count']
    imu_meta = topics['/imu/data_raw']['topic_metadata']
    assert imu_meta['serialization_format'] == 'cdr'
    assert imu_meta['type_description_hash'] == installed_hash('sensor_msgs/msg/Imu')
    (qos,) = imu_meta['offered_qos_profiles']   # v9: a YAML list, policies by name
    assert qos['reliability'] == 'best_effort' and qos['durability'] == 'volatile'
    assert qos['history'] == 'unknown' and qos['depth'] == 0
    assert qos['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
    (qos,) = topics['/events']['topic_metadata']['offered_qos_profiles']
    assert qos['durability'] == 'transient_local' and qos['reliability'] == 'reliable'
    assert info['starting_time']['nanoseconds_since_epoch'] == 0
    assert info['duration']['nanoseconds'] == max(m[3] for m in flight_messages(NS // 2))


def test_mcap_channels_carry_type_hash(tmp_path):
    """rosbag2's MCAP plugin reads a channel's type hash from metadata 'topic_type_hash'."""
    write_bag(tmp_path / 'bag', flight_messages(NS // 2), 'mcap')
    reader = McapReader(tmp_path / 'bag' / 'bag.mcap')
    reader.open()
    try:
        for conn in reader.connections:
            meta = reader.channels[conn.id].metadata
            assert b'offered_qos_profiles' in meta
            assert b'topic_type_hash' + len(installed_hash(conn.msgtype)).to_bytes(4, 'little') \
                + installed_hash(conn.msgtype).encode() in meta
        assert {s.encoding for s in reader.schemas.values()} == {'ros2msg'}
    finally:
        reader.close()


def test_hash_and_qos_are_what_rclpy_discovery_reports():
    """ros2 bag record writes the hash and QoS it discovers: compare with a real publisher."""
    profiles = {'/imu/data_raw': (Imu, qos_profile_sensor_data, SENSOR_DATA_QOS),
                '/events': (String, QoSProfile(depth=100,
                                               durability=DurabilityPolicy.TRANSIENT_LOCAL),
                            LATCHED_QOS),
                '/clock': (Clock, QoSProfile(depth=10), RELIABLE_QOS)}
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node('recording_qos_probe', context=context)
        for topic, (cls, profile, _) in profiles.items():
            node.create_publisher(cls, topic, profile)
        for topic, (cls, profile, ours) in profiles.items():
            (info,) = node.get_publishers_info_by_topic(topic)
            assert str(info.topic_type_hash) == installed_hash(ros_type_name(cls))
            assert str(info.topic_type_hash) == \
                __import__('forrocket_ros.recording.bag_writer', fromlist=['x']).type_hash(
                    ros_type_name(cls))
            discovered = topic_qos(info.qos_profile)
            assert discovered == ours.discovered(), topic
            assert topic_qos(profile).discovered() == discovered, topic
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_topic_qos_from_rclpy_profiles():
    q = topic_qos(qos_profile_sensor_data)
    assert (q.reliability, q.durability, q.history, q.depth) == \
        ('best_effort', 'volatile', 'keep_last', 5)
    q = topic_qos(QoSProfile(depth=3, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL))
    assert (q.reliability, q.durability, q.depth) == ('reliable', 'transient_local', 3)
    assert q.deadline == (9223372036, 854775807)
    r = q.to_rosbags()
    assert r.reliability == QosReliability.RELIABLE
    assert r.durability == QosDurability.TRANSIENT_LOCAL
    assert q.discovered().to_rosbags().history == QosHistory.UNKNOWN
    with pytest.raises(ConfigError, match='reliability'):
        topic_qos(TopicQos(reliability='sometimes'))
    with pytest.raises(ConfigError, match='profile'):
        topic_qos('best_effort')


@pytest.mark.parametrize('storage', STORAGES)
def test_never_overwrites_without_being_asked(tmp_path, storage):
    path = tmp_path / 'flight'
    write_bag(path, flight_messages(NS // 4), storage)
    before = {p.name: p.read_bytes() for p in path.iterdir()}
    with pytest.raises(BagExistsError, match=str(path)):
        BagRecorder(path, storage)
    with pytest.raises(FileExistsError):       # also a FileExistsError for generic callers
        BagRecorder(path, storage, overwrite=False)
    assert {p.name: p.read_bytes() for p in path.iterdir()} == before
    # Asked: the old bag is replaced.
    write_bag(path, flight_messages(NS // 8), storage, overwrite=True)
    got, _ = read_bag(path)
    assert len(got) == len(flight_messages(NS // 8))


def test_overwrite_refuses_what_is_not_a_bag(tmp_path):
    other = tmp_path / 'results'
    other.mkdir()
    (other / 'notes.txt').write_text('keep me')
    with pytest.raises(RecordingError, match='not a rosbag2 bag'):
        BagRecorder(other, overwrite=True)
    assert (other / 'notes.txt').read_text() == 'keep me'
    a_file = tmp_path / 'file.mcap'
    a_file.write_bytes(b'x')
    with pytest.raises(RecordingError, match='not a rosbag2 bag'):
        BagRecorder(a_file, overwrite=True)
    assert a_file.read_bytes() == b'x'


def test_bad_arguments_are_named(tmp_path):
    with pytest.raises(ConfigError, match=r"storage = 'bag'"):
        BagRecorder(tmp_path / 'b', storage='bag')
    assert not (tmp_path / 'b').exists()
    with pytest.raises(ConfigError, match='flush_period'):
        BagRecorder(tmp_path / 'b', flush_period=float('nan'))
    with BagRecorder(tmp_path / 'c') as rec:
        rec.add_topic('imu/data_raw', 'sensor_msgs/msg/Imu', SENSOR_DATA_QOS)
        with pytest.raises(RecordingError, match='sensor_msgs/msg/Imu'):
            rec.add_topic('/imu/data_raw', 'std_msgs/msg/String')
        with pytest.raises(RecordingError, match='not in the ROS 2 Jazzy'):
            rec.add_topic('/x', 'no_such_msgs/msg/Thing')
        with pytest.raises(RecordingError, match='negative'):
            rec.write('/imu/data_raw', 'sensor_msgs/msg/Imu', serialize_message(Imu()), -1)
    with pytest.raises(RecordingError, match='not a generated ROS message'):
        ros_type_name(object())


@pytest.mark.parametrize('storage', STORAGES)
def test_same_messages_give_byte_identical_bags(tmp_path, storage):
    messages = flight_messages()
    for run in ('a', 'b'):
        (tmp_path / run).mkdir()
        write_bag(tmp_path / run / 'bag', messages, storage, flush_period=0.25, canonical=True)
    files = sorted(p.name for p in (tmp_path / 'a' / 'bag').iterdir())
    assert files == sorted(p.name for p in (tmp_path / 'b' / 'bag').iterdir())
    for name in files:
        assert (tmp_path / 'a' / 'bag' / name).read_bytes() == \
            (tmp_path / 'b' / 'bag' / name).read_bytes(), name


def test_canonical_cdr_keeps_the_message_and_zeroes_padding():
    """Canonical CDR: rclpy leaves padding uninitialised, the canonical form zeroes it."""
    msg = imu(123_456_789, 3)
    raw = serialize_message(msg)
    canon = canonical_cdr(raw, 'sensor_msgs/msg/Imu')
    assert len(canon) == len(raw)
    assert deserialize_message(canon, Imu) == msg
    # Header: 4 encapsulation + 8 stamp + 4 length + 'imu_link\0' (9) = 25 bytes, then
    # 7 bytes of padding before the first float64 (orientation.x at offset 32).
    assert canon[25:32] == bytes(7)
    assert all(canonical_cdr(serialize_message(msg), 'sensor_msgs/msg/Imu') == canon
               for _ in range(50))


def test_writes_after_close_are_dropped_and_counted(tmp_path):
    rec = BagRecorder(tmp_path / 'b')
    data = serialize_message(Imu())
    assert rec.write('/imu/data_raw', 'sensor_msgs/msg/Imu', data, 10)
    rec.close()
    rec.close()   # idempotent
    assert not rec.write('/imu/data_raw', 'sensor_msgs/msg/Imu', data, 20)
    assert rec.dropped_after_close == 1
    got, _ = read_bag(tmp_path / 'b')
    assert [g[2] for g in got] == [10]


@pytest.mark.parametrize('storage', STORAGES)
def test_opened_in_one_thread_written_in_another(tmp_path, storage):
    """The node opens the bag in its main thread and publishes from its stepping thread."""
    rec = BagRecorder(tmp_path / 'b', storage, flush_period=0.001)
    data = serialize_message(Imu())
    errors = []

    def publish():
        try:
            for i in range(50):
                rec.write('/imu/data_raw', 'sensor_msgs/msg/Imu', data, i * 1_000_000)
            rec.flush()
        except Exception as exc:   # noqa: BLE001: reported below
            errors.append(exc)

    thread = threading.Thread(target=publish)
    thread.start()
    thread.join(10.0)
    rec.close()
    assert errors == []
    got, _ = read_bag(tmp_path / 'b')
    assert len(got) == 50


def test_close_while_another_thread_writes(tmp_path):
    """A shutdown handler closing the bag races the publishing thread: no error, bag valid."""
    rec = BagRecorder(tmp_path / 'b', flush_period=0.01)
    data = serialize_message(Imu())
    written = []

    def publish():
        ns = 0
        while rec.write('/imu/data_raw', 'sensor_msgs/msg/Imu', data, ns):
            written.append(ns)
            ns += 1_000_000

    thread = threading.Thread(target=publish)
    thread.start()
    time.sleep(0.3)
    rec.close()
    thread.join(5.0)
    assert not thread.is_alive()
    got, _ = read_bag(tmp_path / 'b')
    assert [g[2] for g in got] == written and len(written) > 10


KILLED_WRITER = textwrap.dedent("""
    import os, signal, sys
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu
    from forrocket_ros.recording.bag_writer import BagRecorder, SENSOR_DATA_QOS
    rec = BagRecorder(sys.argv[1], sys.argv[2], flush_period=0.5)
    msg = Imu()
    for i in range(3200):          # 1 kHz for 3.2 s of bag time
        ns = i * 1_000_000
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        rec.write('/imu/data_raw', 'sensor_msgs/msg/Imu', serialize_message(msg), ns,
                  SENSOR_DATA_QOS)
    os.kill(os.getpid(), signal.SIGKILL)
""")


@pytest.mark.parametrize('storage', STORAGES)
def test_sigkill_loses_at_most_one_flush_period(tmp_path, storage):
    """SIGKILL: no close. Flushed every 0.5 s of bag time, so at most 0.5 s is lost."""
    path = tmp_path / 'killed'
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(Path(__file__).resolve().parent.parent), os.environ.get('PYTHONPATH', '')]))
    proc = subprocess.run([sys.executable, '-c', KILLED_WRITER, str(path), storage],
                          env=env, timeout=60, capture_output=True, text=True)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    if storage == 'mcap':
        with pytest.raises(Exception):     # no footer yet: readers refuse it ...
            read_bag(path)
        kept = repair_mcap(path)           # ... until it is finished
        assert repair_mcap(path) == kept   # idempotent on a finished file
    got, conns = read_bag(path)
    stamps = [g[2] for g in got]
    # Flush points at bag times 0.5, 1.0, ... 3.0 s; everything up to 3.0 s survives.
    assert stamps == [i * 1_000_000 for i in range(len(stamps))]
    assert 3001 <= len(stamps) <= 3200
    assert conns['/imu/data_raw'].ext.offered_qos_profiles[0].reliability == \
        QosReliability.BEST_EFFORT
    for _, _, ns, msg in got:
        assert msg.header.stamp.sec * NS + msg.header.stamp.nanosec == ns
