"""
A recorded flight says what was done to it: the fault plan's events in a batch bag.

``flight --bag`` (flight_bag.write_flight_bag) runs the full Simulation; the bag is read back
with rosbags and decoded with rclpy (test_recording_flight's reader): the ``/events`` topic
holds the ``fault`` and ``fault_cleared`` records at their times, and the barometer messages
inside the stuck window repeat one pressure exactly.
"""
import json

from forrocket_ros.ros.flight_bag import write_flight_bag
from test_faults import config_of, rocket
from test_recording_flight import ns_of, read_bag

NS = 1_000_000_000


def test_fault_events_and_effect_are_in_the_bag(tmp_path):
    cfg = config_of(rocket(faults=[{'id': 'frozen', 'target': 'baro', 'kind': 'stuck',
                                    'trigger': {'time': 1.0}, 'duration': 0.5}]))
    write_flight_bag(cfg, tmp_path / 'bag', seed=2, end_time=2.0)
    rows, _ = read_bag(tmp_path / 'bag')
    events = [json.loads(m.data) for topic, _, m in rows if topic == '/events']
    faults = [(e['event'], e['t']) for e in events if e['event'].startswith('fault')]
    assert [name for name, _ in faults] == ['fault', 'fault_cleared']
    assert abs(faults[0][1] - 1.0) < 1e-6 and abs(faults[1][1] - 1.5) < 1e-6
    assert all('frozen' in e['detail'] for e in events if e['event'].startswith('fault'))
    held = [m.fluid_pressure for topic, _, m in rows if topic == '/baro/pressure'
            and 1.0 * NS - 1000 <= ns_of(m.header.stamp) < 1.5 * NS - 1000]
    assert len(held) == 25 and len(set(held)) == 1
