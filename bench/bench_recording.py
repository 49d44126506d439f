"""
Benchmark: the batch bag writer (flight_bag.write_flight_bag) for a whole flight.

Flies the bundled rocket (or the config given as argument) from the pad to landing with the
default sensor rates, into an MCAP and a sqlite3 bag in a temporary directory, and prints
messages per second written, MB written and wall time; then the same messages' share of
the cost that is the recorder itself (BagRecorder.write incl. canonical CDR) measured by
replaying the IMU message stream into a fresh bag.

    .venv/bin/python bench/bench_recording.py [CONFIG] [--storage mcap|sqlite3|both]
"""
import argparse
from pathlib import Path
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from forrocket_ros.config.loader import default_config_path, load_config  # noqa: E402
from forrocket_ros.recording.bag_writer import BagRecorder, SENSOR_DATA_QOS  # noqa: E402
from forrocket_ros.ros.flight_bag import format_summary, write_flight_bag  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402


def recorder_only(directory, storage, n=100_000):
    """Return messages/s of BagRecorder.write alone (canonical on and off) for Imu messages."""
    msg = Imu()
    msg.header.frame_id = 'imu_link'
    data = serialize_message(msg)
    rates = {}
    for canonical in (False, True):
        path = Path(directory) / f'rec_{storage}_{canonical}'
        t0 = time.perf_counter()
        with BagRecorder(path, storage, canonical=canonical) as rec:
            for i in range(n):
                rec.write('/imu/data_raw', 'sensor_msgs/msg/Imu', data, i * 1_000_000,
                          SENSOR_DATA_QOS)
        rates[canonical] = n / (time.perf_counter() - t0)
    return rates


def main():
    """Run the benchmark and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('config', nargs='?', default=None)
    parser.add_argument('--storage', choices=('mcap', 'sqlite3', 'both'), default='both')
    args = parser.parse_args()
    config = load_config(args.config or default_config_path())
    storages = ('mcap', 'sqlite3') if args.storage == 'both' else (args.storage,)
    with tempfile.TemporaryDirectory() as tmp:
        for storage in storages:
            s = write_flight_bag(config, Path(tmp) / f'flight_{storage}', seed=1,
                                 storage=storage)
            print(format_summary(s))
            print(f'  => {s.messages / s.wall_time:.0f} messages/s, '
                  f'{s.size_bytes / 1e6:.1f} MB, {s.wall_time:.1f} s wall, '
                  f'{s.sim_time / s.wall_time:.1f}x real time')
        for storage in storages:
            rates = recorder_only(tmp, storage)
            print(f'recorder alone ({storage}, Imu 1 kHz stream): '
                  f'{rates[False]:.0f} msg/s raw, {rates[True]:.0f} msg/s canonical CDR')


if __name__ == '__main__':
    main()
