"""
The canonical-CDR shortcut: padding-free types skip the re-encode, with identical bytes.

Oracle: rosbags' own re-encode (``canonical_cdr``) and, for padding-free types, rclpy's
bytes themselves. Exact equality (these are byte strings).
"""
import random

from builtin_interfaces.msg import Time
from forrocket_ros.recording.bag_writer import _verbatim_size, canonical_cdr, canonical_cdr_fast
import pytest
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu


@pytest.mark.parametrize('type_name, verbatim', [
    ('rosgraph_msgs/msg/Clock', True),        # Time: int32 + uint32, no padding
    ('builtin_interfaces/msg/Time', True),
    ('std_msgs/msg/Header', False),           # a string
    ('sensor_msgs/msg/Imu', False),           # float64 after a string: padding
    ('geometry_msgs/msg/Vector3', False),     # floats: re-encoding may change NaN payloads
    ('std_msgs/msg/Bool', False),             # bool: re-encoded as 0/1
])
def test_padding_free_types_are_recognised_from_their_layout(type_name, verbatim):
    assert (_verbatim_size(type_name) is not None) is verbatim


def test_fast_path_equals_the_re_encode_for_clock():
    rng = random.Random(5)
    for _ in range(2000):
        msg = Clock(clock=Time(sec=rng.randint(-2**31, 2**31 - 1),
                               nanosec=rng.randint(0, 2**32 - 1)))
        data = serialize_message(msg)
        fast = canonical_cdr_fast(data, 'rosgraph_msgs/msg/Clock')
        assert fast == canonical_cdr(data, 'rosgraph_msgs/msg/Clock') == bytes(data)


def test_padded_types_still_go_through_the_re_encode():
    msg = Imu()
    msg.header.frame_id = 'imu_link'
    msg.linear_acceleration.z = 9.81
    data = serialize_message(msg)
    assert canonical_cdr_fast(data, 'sensor_msgs/msg/Imu') == canonical_cdr(
        data, 'sensor_msgs/msg/Imu')
