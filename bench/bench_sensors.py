"""
Benchmark the sensor models: samples per second of each sensor and of the whole suite.

Truth values are built beforehand (``sensors.kinematics.kinematic_truth`` on a climbing,
rolling trajectory) so only the sensor models are timed. Also times the noise source: one
numpy call per sample versus rows of a block drawn at once (``noise.NormalBlocks``).
Run: ``.venv/bin/python bench/bench_sensors.py`` (prints one line per figure).
"""
import dataclasses
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from forrocket_ros.core.frames import euler321_to_dcm  # noqa: E402  (run from a source checkout)
from forrocket_ros.sensors import SensorsConfig, SensorSuite  # noqa: E402
from forrocket_ros.sensors.baro import Barometer  # noqa: E402
from forrocket_ros.sensors.gnss import Gnss  # noqa: E402
from forrocket_ros.sensors.imu import Imu  # noqa: E402
from forrocket_ros.sensors.kinematics import kinematic_truth  # noqa: E402
from forrocket_ros.sensors.mag import Magnetometer  # noqa: E402
from forrocket_ros.sensors.noise import NormalBlocks  # noqa: E402
import numpy as np  # noqa: E402

LAT = math.radians(40.242)
LON = math.radians(140.01)


def truths(n, rate):
    """Return n Truth values at k / rate of a climbing, rolling vehicle."""
    base = kinematic_truth(0.0, LAT, LON, 1000.0, v_ned=(5.0, 2.0, -300.0),
                           dcm_bn=euler321_to_dcm(0.2, math.radians(80.0), 0.3),
                           omega_b=(3.0, 0.1, -0.2), omega_dot_b=(1.0, 0.0, 0.0))
    return [dataclasses.replace(base, t=k / rate) for k in range(n)]


def best_of(fn, repeat=3):
    """Return the shortest wall time [s] of ``repeat`` calls of fn()."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_model(name, make, call, rate, n):
    """Print samples/s of one sensor model fed n truths."""
    data = truths(n, rate)

    def run():
        model = make()
        f = getattr(model, call)
        for tr in data:
            f(tr)
    dt = best_of(run)
    print(f'{name:<34s} {n / dt:12,.0f} samples/s  {dt / n * 1e6:7.2f} us/sample')


def bench_suite(config, label, seconds=10.0):
    """Print the suite's samples/s and real-time factor over ``seconds`` of simulated time."""
    probe = SensorSuite(config, np.random.default_rng(0))
    base = truths(1, 1.0)[0]
    data = {}
    t = probe.next_time()
    while t <= seconds:
        data[t] = dataclasses.replace(base, t=t)
        probe.sample(data[t])
        t = probe.next_time()
    count = [0]

    def run():
        suite = SensorSuite(config, np.random.default_rng(0))
        n = 0
        t = suite.next_time()
        while t <= seconds:
            n += len(suite.sample(data[t]))
            t = suite.next_time()
        count[0] = n
    dt = best_of(run)
    print(f'{label:<34s} {count[0] / dt:12,.0f} samples/s  {seconds / dt:7.1f} x real time '
          f'({count[0]} samples in {seconds:.0f} s simulated)')


def bench_noise(n=200000):
    """
    Print the cost of 18 normal deviates per sample, as Python floats.

    One numpy call per sample (``standard_normal(18).tolist()``) versus a row of a block
    drawn at once (``NormalBlocks``).
    """
    rng = np.random.default_rng(0)

    def per_call():
        draw = rng.standard_normal
        for _ in range(n):
            draw(18).tolist()

    def block_rows():
        row = NormalBlocks(rng, 18).row
        for _ in range(n):
            row()
    for label, fn in (('noise: numpy call per sample', per_call),
                      ('noise: NormalBlocks row', block_rows)):
        print(f'{label:<34s} {best_of(fn) / n * 1e6:7.2f} us/sample')


def main():
    """Run every benchmark and print the figures."""
    cfg = SensorsConfig()
    lever = SensorsConfig.from_mapping({'imu': {'lever_arm': [0.3, 0.02, -0.01]},
                                        'gnss': {'lever_arm': [0.5, 0.0, 0.05]},
                                        'baro': {'lever_arm': [0.2, 0.0, 0.0]}}, 'bench')
    bench_noise()
    bench_model('IMU (defaults, 1 kHz)',
                lambda: Imu(cfg.imu, np.random.default_rng(1)), 'sample', 1000.0, 100000)
    bench_model('IMU (lever arm)',
                lambda: Imu(lever.imu, np.random.default_rng(1)), 'sample', 1000.0, 100000)
    bench_model('barometer (50 Hz)',
                lambda: Barometer(cfg.baro, np.random.default_rng(1)), 'sample', 50.0, 20000)
    bench_model('GNSS measure (10 Hz)',
                lambda: Gnss(lever.gnss, np.random.default_rng(1)), 'measure', 10.0, 20000)
    bench_model('magnetometer (100 Hz)',
                lambda: Magnetometer(cfg.mag, np.random.default_rng(1)), 'sample', 100.0,
                20000)
    bench_suite(cfg, 'suite (defaults)')
    bench_suite(lever, 'suite (lever arms)')


if __name__ == '__main__':
    main()
