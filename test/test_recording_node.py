"""
Live recording helpers (flight_bag.record_publishers) with a real rclpy node and DDS.

A real node publishes through the wrapped publishers while a real subscriber listens; the bag
must hold exactly the CDR bytes the subscriber received, stamped with the injected clock.
"""
import time

from forrocket_ros.errors import ConfigError
from forrocket_ros.ros.flight_bag import record_publishers, RecordingPublisher, stamp_ns
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, qos_profile_sensor_data, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import Imu
from std_msgs.msg import String


@pytest.fixture
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.shutdown(context=ctx)


@pytest.mark.parametrize('storage', ('mcap', 'sqlite3'))
def test_wrapped_publishers_publish_and_record_the_same_bytes(tmp_path, context, storage):
    node = rclpy.create_node('recording_probe', context=context)
    latched = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pubs = {'imu': node.create_publisher(Imu, 'imu/data_raw', qos_profile_sensor_data),
            'events': node.create_publisher(String, 'events', latched)}
    sim_time = [0.0]
    recorder = record_publishers(pubs, {'record_path': str(tmp_path / 'bag'),
                                        'record_storage': storage}, lambda: sim_time[0])
    assert all(isinstance(p, RecordingPublisher) for p in pubs.values())
    received = []
    node.create_subscription(Imu, 'imu/data_raw', received.append,
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT),
                             raw=True)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    deadline = time.monotonic() + 5.0
    while node.count_subscribers('imu/data_raw') < 1 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    for i in range(20):
        sim_time[0] = 1.5 + i * 0.001
        msg = Imu()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns(sim_time[0]), 10**9)
        msg.linear_acceleration.z = float(i)
        pubs['imu'].publish(msg)
        executor.spin_once(timeout_sec=0.01)
    pubs['events'].publish(String(data='{"event": "apogee"}'))
    deadline = time.monotonic() + 2.0
    while len(received) < 20 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    recorder.close()
    node.destroy_node()
    with AnyReader([tmp_path / 'bag']) as reader:
        rows = [(c.topic, t, raw) for c, t, raw in reader.messages()]
        qos = {c.topic: c.ext.offered_qos_profiles[0] for c in reader.connections}
    imu_rows = [r for r in rows if r[0] == '/imu/data_raw']
    assert len(imu_rows) == 20
    assert [r[1] for r in imu_rows] == [stamp_ns(1.5 + i * 0.001) for i in range(20)]
    for _, t, raw in imu_rows:
        m = deserialize_message(raw, Imu)
        assert m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == t
    # what went over DDS is what went into the bag (best effort on one host: expect all,
    # allow a loss of 2 of 20)
    assert len(received) >= 18
    assert {bytes(r) for r in received} <= {bytes(r[2]) for r in imu_rows}
    assert [r[0] for r in rows if r[0] == '/events'] == ['/events']
    assert qos['/imu/data_raw'].reliability.name == 'BEST_EFFORT'
    assert qos['/events'].durability.name == 'TRANSIENT_LOCAL'


def test_recording_off_and_refusals(tmp_path, context):
    node = rclpy.create_node('recording_probe2', context=context)
    pubs = {'imu': node.create_publisher(Imu, 'imu/data_raw', qos_profile_sensor_data)}
    assert record_publishers(pubs, {'record_path': ''}, lambda: 0.0) is None
    assert not isinstance(pubs['imu'], RecordingPublisher)
    with pytest.raises(ConfigError, match="record_storage = 'rosbag'"):
        record_publishers(pubs, {'record_path': str(tmp_path / 'b'),
                                 'record_storage': 'rosbag'}, lambda: 0.0)
    (tmp_path / 'old').mkdir()
    (tmp_path / 'old' / 'metadata.yaml').write_text('keep')
    with pytest.raises(ConfigError, match=r'record_path = .*old.*exists already'):
        record_publishers(pubs, {'record_path': str(tmp_path / 'old')}, lambda: 0.0)
    assert (tmp_path / 'old' / 'metadata.yaml').read_text() == 'keep'
    node.destroy_node()
